"""Benchmark (not a test): the pattern as made (issue 23) on renders of mis-made
prints of the default design (35 mm on a 36 mm sensor at 1920x1080, the plate
at beta* = 49.1 deg, 185 mm reference square).

Each print is drawn at random from ``--seed``: each machine axis's scale within
+-0.3 % (so x and y up to 0.6 % apart), its axes' skew within +-0.2 deg, the
plate's x along the machine's x or y (as the docs instruct; ``--turned`` also
reports prints turned on the bed at any angle). Each print is rendered (the
product's analytic edge model, sensor noise 0.03, blur 0.8 px) at tilts of 35,
49.1 and 60 deg and calibrated, side by side on the same image:

- ``nominal``: the design's angle, the print taken as exact (what a user got
  before: the error the print makes);
- ``rounded``: the four readings, the printed lengths rounded to 0.1 mm, with
  ``--as-built-sigma 0.05``;
- ``noisy``: the same with a reading error N(0, 0.05 mm) before rounding;
- ``default``: nothing measured, the print process's default tolerance;
- the three tilts of each print jointly: with the default tolerance shared
  (its prior), and with ``--angle estimate`` (no prior).

Reported: the f error's distribution, the fraction within 0.1 % (0.3 % for the
joint), the 95 % interval's coverage with its Wilson 95 % range, the pattern's
part of sigma (% of f), and for --angle estimate the angle's coverage.

Usage::

    .venv/bin/python scripts/bench_asbuilt.py [--prints 40] [--seed 2323] [--turned 10]

Writes ``benchmarks/asbuilt.json`` and ``benchmarks/asbuilt.md`` (``--out``).
About 2 s an image and mode on 2 cores: 40 prints take about half an hour.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TILTS = (35.0, None, 60.0)  # None: the design's beta*
SQUARE_MM = 185.0
SIGMA_MM = 0.05
RESOLUTION_MM = 0.1


def _design():
    from focalgrid.calib.pattern import DesignParams, default_camera, design_pattern

    cam, lens, sensor = default_camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )


def _print(rng, turned: bool):
    from focalgrid.calib.synth.synthetic import printer_affine

    ex, ey = rng.uniform(-0.003, 0.003, 2)
    skew = rng.uniform(-0.2, 0.2)
    phi = rng.uniform(0, 180) if turned else float(rng.choice([0.0, 90.0]))
    A = printer_affine(1 + ex, 1 + ey, skew, bed_angle_deg=phi)
    return A, {"eps_x": ex, "eps_y": ey, "skew_deg": skew, "bed_angle_deg": phi}


def _readings(A, rng, noise_mm: float) -> str:
    from focalgrid.calib.pattern import readings_from_metric

    L = readings_from_metric(A.T @ A, (SQUARE_MM, SQUARE_MM))
    if noise_mm:
        L = L + rng.normal(0, noise_mm, 4)
    L = np.round(L / RESOLUTION_MM) * RESOLUTION_MM
    return ",".join(f"{v:.1f}" for v in L) + f"@{SQUARE_MM:g}"


def _modes(A, rng) -> dict:
    from focalgrid.calib import PatternOptions

    return {
        "nominal": PatternOptions.exact(),
        "rounded": PatternOptions.from_readings(_readings(A, rng, 0.0), SIGMA_MM),
        "noisy": PatternOptions.from_readings(_readings(A, rng, SIGMA_MM), SIGMA_MM),
        "default": PatternOptions.process_default("print"),
    }


def _record(cal, f_true: float) -> dict:
    lo, hi = cal.ci95_px
    return {
        "error_pct": 100 * (cal.focal_length_px / f_true - 1),
        "z": (cal.focal_length_px - f_true) / cal.std_px,
        "inside": bool(lo <= f_true <= hi),
        "std_pct": 100 * cal.std_px / f_true,
        "pattern_pct": 100 * cal.std_pattern_px / f_true,
        "lines_pct": 100 * cal.std_lines_px / f_true,
    }


def run_print(design, A, rng, seed: int) -> dict:
    """One print at the three tilts, every mode; the joint estimates."""
    from focalgrid.calib import CalibrationOptions, calibrate
    from focalgrid.calib.core import FocalgridError
    from focalgrid.calib.estimate import ViewObservation, fuse_views
    from focalgrid.calib.pattern import pose_matrix
    from focalgrid.calib.synth.synthetic import render_design

    cam = design.camera
    f_true = cam.focal_length_px
    modes = _modes(A, rng)
    out = {"tilts": {}, "truth_angle_deg": None}
    views, true_views = [], []
    for k, tilt in enumerate(TILTS):
        beta = design.beta_deg if tilt is None else tilt
        d = replace(
            design, T_cam_plate=pose_matrix(math.radians(beta), design.distance_mm)
        )
        si = render_design(
            d,
            print_affine=A,
            noise=0.03,
            blur_px=0.8,
            rng=np.random.default_rng([seed, k]),
        )
        out["truth_angle_deg"] = si.angle_deg
        row = {}
        for name, pattern in [*modes.items(), ("true_angle", None)]:
            # true_angle: the print's own angle given, exact (the lines' part alone)
            opts = CalibrationOptions(
                angle_deg=design.alpha_deg if pattern is not None else si.angle_deg,
                principal_point=cam.principal_point_px,
                pattern=pattern if pattern is not None else modes["nominal"],
            )
            try:
                cal = calibrate(si.image, opts)
            except FocalgridError as exc:
                row[name] = {"error": str(exc)}
                continue
            row[name] = _record(cal, f_true)
            if name == "default":
                views.append(ViewObservation.from_calibration(cal, f"{beta:.1f}"))
            if name == "true_angle":
                true_views.append(ViewObservation.from_calibration(cal, f"{beta:.1f}"))
        out["tilts"][f"{beta:.1f}"] = row
    out["joint"] = {}
    for name, estimate, vs in (
        ("joint_default", False, views),
        ("angle_estimate", True, views),
        ("joint_true_angle", False, true_views),
    ):
        try:
            j = fuse_views(vs, estimate_angle=estimate)
        except FocalgridError as exc:
            out["joint"][name] = {"error": str(exc)}
            continue
        lo, hi = j.ci95_px
        alo, ahi = j.angle_ci95_deg
        out["joint"][name] = {
            "error_pct": 100 * (j.focal_length_px / f_true - 1),
            "inside": bool(lo <= f_true <= hi),
            "std_pct": 100 * j.std_px / f_true,
            "pattern_pct": 100 * j.std_pattern_px / f_true,
            "angle_deg": j.pattern.angle_deg,
            "angle_std_deg": j.pattern.angle_std_deg,
            "angle_inside": bool(alo <= out["truth_angle_deg"] <= ahi),
            "angle_error_deg": j.pattern.angle_deg - out["truth_angle_deg"],
        }
    return out


def _wilson(k: int, n: int) -> list[float]:
    from focalgrid.study.stats import wilson

    lo, hi = wilson(k, n)
    return [float(lo), float(hi)]


def _summary(rows: list[dict], keys: list[str]) -> dict:
    """Per key (a tilt's mode, or a joint), the error's statistics, the 0.1 %
    (0.3 %) fraction, the coverage and the pattern part."""
    out = {}
    for key in keys:
        recs = [_get(r, key) for r in rows]
        ok = [x for x in recs if x is not None and "error" not in x]
        failed = len(recs) - len(ok)
        if not ok:
            out[key] = {"n": 0, "failed": failed}
            continue
        e = np.abs([x["error_pct"] for x in ok])
        k_in = sum(x["inside"] for x in ok)
        z = np.array([x["error_pct"] / x["std_pct"] for x in ok])
        rec = {
            "n": len(ok),
            "failed": failed,
            "z_mean": float(z.mean()),
            "z_sd": float(z.std(ddof=1)) if len(z) > 1 else math.nan,
            "max_abs_error_pct": float(e.max()),
            "median_abs_error_pct": float(np.median(e)),
            "within_0.1pct": float(np.mean(e <= 0.1)),
            "within_0.3pct": float(np.mean(e <= 0.3)),
            "coverage95": k_in / len(ok),
            "coverage95_wilson": _wilson(k_in, len(ok)),
            "pattern_pct_mean": float(np.mean([x["pattern_pct"] for x in ok])),
            "pattern_pct_max": float(np.max([x["pattern_pct"] for x in ok])),
        }
        if "angle_inside" in ok[0]:
            ka = sum(x["angle_inside"] for x in ok)
            rec["angle_coverage95"] = ka / len(ok)
            rec["angle_coverage95_wilson"] = _wilson(ka, len(ok))
            rec["angle_std_deg_median"] = float(
                np.median([x["angle_std_deg"] for x in ok])
            )
        out[key] = rec
    return out


def _get(row: dict, key: str):
    where, name = key.split("/")
    return (row["joint"] if where == "joint" else row["tilts"][where]).get(name)


def _keys(rows) -> list[str]:
    tilts = list(rows[0]["tilts"])
    modes = ("nominal", "rounded", "noisy", "default", "true_angle")
    keys = [f"{t}/{m}" for t in tilts for m in modes]
    joints = ("joint_default", "angle_estimate", "joint_true_angle")
    return [*keys, *(f"joint/{j}" for j in joints)]


def _markdown(result: dict) -> str:
    lines = [
        "# The pattern as made: renders of mis-made prints",
        "",
        f"`scripts/bench_asbuilt.py --prints {result['prints']} --seed "
        f"{result['seed']} --turned {result['turned']}` at {result['commit']} "
        f"({result['seconds']:.0f} s). The default design (1920x1080, 35 mm), "
        "each print's axes within +-0.3 % in scale and +-0.2 deg in skew, the "
        "plate along the machine's axes; readings of the 185 mm square to 0.1 mm "
        "with --as-built-sigma 0.05 (noisy: N(0, 0.05 mm) added before rounding). "
        "Coverage is of the 95 % interval, with its Wilson 95 % range.",
        "",
    ]
    for title, summ in (("Plate along the machine's axes", result["summary"]),) + (
        (("Plate turned on the bed at any angle", result["summary_turned"]),)
        if result.get("summary_turned")
        else ()
    ):
        lines += [f"## {title}", ""]
        lines += [
            "| tilt | mode | n | median abs error | max abs error | within 0.1 % | "
            "coverage (Wilson) | z mean / sd | pattern part of sigma (mean / max, % "
            "of f) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for key, s in summ.items():
            where, name = key.split("/")
            if where == "joint":
                continue
            if not s["n"]:
                lines.append(
                    f"| {where} | {name} | 0 ({s['failed']} failed) | | | | | |"
                )
                continue
            lo, hi = s["coverage95_wilson"]
            lines.append(
                f"| {where} | {name} | {s['n']} | {s['median_abs_error_pct']:.3f} % | "
                f"{s['max_abs_error_pct']:.3f} % | {100 * s['within_0.1pct']:.0f} % | "
                f"{100 * s['coverage95']:.1f} % ({100 * lo:.0f}-{100 * hi:.0f}) | "
                f"{s['z_mean']:+.2f} / {s['z_sd']:.2f} | "
                f"{s['pattern_pct_mean']:.3f} / {s['pattern_pct_max']:.3f} |"
            )
        lines += [
            "",
            "| three tilts jointly | n | median abs error | max abs error | "
            "within 0.3 % | f coverage (Wilson) | f's z mean / sd | angle coverage "
            "(Wilson) | angle sigma (median) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for key in (
            "joint/joint_default",
            "joint/angle_estimate",
            "joint/joint_true_angle",
        ):
            s = summ.get(key)
            if s is None:
                continue
            if not s["n"]:
                lines.append(f"| {key[6:]} | 0 ({s['failed']} failed) | | | | | | |")
                continue
            lo, hi = s["coverage95_wilson"]
            alo, ahi = s["angle_coverage95_wilson"]
            angle = (
                f"{100 * s['angle_coverage95']:.1f} % ({100 * alo:.0f}-{100 * ahi:.0f})"
                f" | {s['angle_std_deg_median']:.4f} deg"
                if s["angle_std_deg_median"] > 0
                else "(given) | 0"
            )
            lines.append(
                f"| {key[6:]} | {s['n']} | {s['median_abs_error_pct']:.4f} % | "
                f"{s['max_abs_error_pct']:.4f} % | {100 * s['within_0.3pct']:.0f} % | "
                f"{100 * s['coverage95']:.1f} % ({100 * lo:.0f}-{100 * hi:.0f}) | "
                f"{s['z_mean']:+.2f} / {s['z_sd']:.2f} | {angle} |"
            )
        lines.append("")
    if result.get("photos"):
        lines += _photos_markdown(result["photos"])
    lines += [
        "**Reading the table.** `nominal` is the error a print makes when the design's "
        "angle is taken as exact. At 35 deg a reading's resolution alone (0.1 mm on "
        "185 mm) is (0.1/185)/sin^2(35 deg) = 0.16 % of f at worst: 0.1 % is not "
        "reachable there with a steel rule, only the interval's honesty is "
        "(docs/as-built.md).",
        "",
    ]
    return "\n".join(lines)


PHOTOS = ROOT.parent / "shared/data/opencv-left"
TILTED = ("left02", "left05", "left06", "left08", "left09", "left11", "left13")


def real_photos(folder: Path) -> dict:
    """OpenCV's seven tilted sample photos of a printed 9x6 board (reference
    distortion and principal point, as docs/real-photos.md), each view with the
    board taken as exact and with the print process's default tolerance, and the
    seven fused; against the 12-view reference f = 536.45 px (itself an
    estimate: jackknife sigma 2.23 px)."""
    from focalgrid.calib import (
        CalibrationOptions,
        DetectionOptions,
        LensOptions,
        PatternOptions,
        calibrate,
    )
    from focalgrid.calib.camera import Distortion
    from focalgrid.calib.estimate import ViewObservation, fuse_views

    f_ref, pp = 536.45, (342.05, 235.98)
    dist = Distortion(-0.2659, -0.0414, 0.0020, -0.0003, 0.2419)
    out = {"views": {}, "joint": {}}
    for mode, pattern in (
        ("exact", PatternOptions.exact()),
        ("default", PatternOptions.process_default("print")),
    ):
        obs = []
        for name in TILTED:
            cal = calibrate(
                folder / f"{name}.jpg",
                CalibrationOptions(
                    angle_deg=90.0,
                    principal_point=pp,
                    detection=DetectionOptions(board=(9, 6)),
                    lens=LensOptions(distortion=dist),
                    pattern=pattern,
                ),
            )
            lo, hi = cal.ci95_px
            out["views"].setdefault(name, {})[mode] = {
                "f_px": cal.focal_length_px,
                "std_px": cal.std_px,
                "pattern_px": cal.std_pattern_px,
                "inside": bool(lo <= f_ref <= hi),
                "z": (cal.focal_length_px - f_ref) / cal.std_px,
            }
            obs.append(ViewObservation.from_calibration(cal, name))
        j = fuse_views(obs)
        lo, hi = j.ci95_px
        both = math.hypot(j.std_px, 2.23)
        out["joint"][mode] = {
            "f_px": j.focal_length_px,
            "std_px": j.std_px,
            "pattern_px": j.std_pattern_px,
            "ci95_px": [lo, hi],
            "z_against_reference": (j.focal_length_px - f_ref) / both,
            "chi2": j.chi2,
            "chi2_dof": j.chi2_dof,
            "cell": j.pattern.to_dict(0.95).get("cell"),
        }
    return out


def _photos_markdown(ph: dict) -> list[str]:
    lines = [
        "## OpenCV's sample photos (a printed 9x6 board)",
        "",
        "The seven tilted views with the reference distortion and principal point; "
        "the board taken as exact (as `scripts/real_photos.py`), and with the print "
        "process's default tolerance (the command line's default). The reference "
        "f = 536.45 px is itself an estimate (jackknife sigma 2.23 px).",
        "",
        "| view | exact: f +- sigma (z) | default: f +- sigma (z) | pattern part |",
        "| --- | --- | --- | --- |",
    ]
    for name, r in ph["views"].items():
        e, d = r["exact"], r["default"]
        lines.append(
            f"| {name} | {e['f_px']:.2f} +- {e['std_px']:.2f} ({e['z']:+.2f}"
            f"{'' if e['inside'] else ', outside'}) | {d['f_px']:.2f} +- "
            f"{d['std_px']:.2f} ({d['z']:+.2f}{'' if d['inside'] else ', outside'}) "
            f"| {d['pattern_px']:.2f} px |"
        )
    for mode, j in ph["joint"].items():
        cell = j.get("cell") or {}
        extra = (
            f"; the cells' mismatch {100 * cell['mismatch']:+.3f} +- "
            f"{100 * cell['mismatch_std']:.3f} %, skew {cell['skew_deg']:+.3f} +- "
            f"{cell['skew_std_deg']:.3f} deg"
            if cell
            else ""
        )
        lines.append(
            f"\n**Seven fused, {mode}:** {j['f_px']:.2f} +- {j['std_px']:.2f} px "
            f"(pattern part {j['pattern_px']:.2f} px), z against the reference "
            f"{j['z_against_reference']:+.2f} (both sigmas), chi2 {j['chi2']:.1f} on "
            f"{j['chi2_dof']}{extra}."
        )
    return [*lines, ""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prints", type=int, default=40)
    ap.add_argument("--turned", type=int, default=10, help="prints turned on the bed")
    ap.add_argument("--seed", type=int, default=2323)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks")
    ap.add_argument("--photos", type=Path, default=PHOTOS, help="OpenCV's samples")
    ap.add_argument(
        "--photos-only",
        action="store_true",
        help="only the sample photos, added to an existing asbuilt.json",
    )
    args = ap.parse_args(argv)
    if args.photos_only:
        path = args.out / "asbuilt.json"
        result = json.loads(path.read_text())
        result["photos"] = real_photos(args.photos)
        path.write_text(json.dumps(result, indent=1))
        (args.out / "asbuilt.md").write_text(_markdown(result))
        print(_markdown(result))
        return 0
    t0 = time.time()
    design = _design()
    rng = np.random.default_rng(args.seed)
    sets = {}
    for label, n, turned in (
        ("aligned", args.prints, False),
        ("turned", args.turned, True),
    ):
        rows = []
        for i in range(n):
            A, params = _print(rng, turned)
            row = run_print(
                design, A, rng, args.seed * 1000 + i + (500 if turned else 0)
            )
            row["print"] = params
            rows.append(row)
            j = row["joint"].get("angle_estimate", {})
            print(
                f"{label} print {i + 1}/{n}: "
                + ", ".join(
                    f"{t} {r['rounded'].get('error_pct', float('nan')):+.3f}%"
                    for t, r in row["tilts"].items()
                )
                + f"; --angle estimate {j.get('error_pct', float('nan')):+.4f}%",
                file=sys.stderr,
                flush=True,
            )
        sets[label] = rows
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    ).stdout.strip()
    result = {
        "prints": args.prints,
        "turned": args.turned,
        "seed": args.seed,
        "commit": commit,
        "seconds": time.time() - t0,
        "summary": _summary(sets["aligned"], _keys(sets["aligned"])),
        "summary_turned": _summary(sets["turned"], _keys(sets["turned"]))
        if sets["turned"]
        else None,
        "rows": sets,
    }
    if (args.photos / "left02.jpg").is_file():
        result["photos"] = real_photos(args.photos)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "asbuilt.json").write_text(json.dumps(result, indent=1))
    (args.out / "asbuilt.md").write_text(_markdown(result))
    print(_markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
