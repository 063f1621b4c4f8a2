"""Depth of field on Cycles renders: the calibrator through a real lens, and the
design's predicted defocus blur against the blur measured on the render.

For each f-number and Cycles seed the default design (or ``--lens/--resolution``) is
rendered with the camera's depth of field at the balanced focus
(``focalgrid verify --f-number N``), then calibrated; a pinhole render of the same
scene gives the strokes' sharp profiles, and the blur is measured at the midpoints
between crossings of every stroke (:func:`calib.optics.measure_defocus_px`).

    .venv/bin/python scripts/bench_dof.py --resolution 960x540 \\
        --f-numbers 2.8,5.6,11 --seeds 4 --out benchmarks/dof.json

Every render is calibrated twice, without and with the defocus correction
(``CalibrationOptions.defocus_correction``, calib/grid/defocus.py): before and
after side by side. ``--reuse`` takes the renders already in ``--work`` (same
settings) and only calibrates and measures again.

Writes the JSON and a Markdown table beside it (``.md``), and a figure (``.png``):
predicted against measured blur.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import benchlib
import numpy as np


def _grey(path: str) -> np.ndarray:
    import cv2

    from focalgrid.calib.core import srgb_to_linear

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise SystemExit(f"cannot read {path}")
    return srgb_to_linear(img)


def _median(v: np.ndarray) -> float | None:
    return float(np.median(v)) if len(v) else None


def _verified(params, reuse: bool) -> dict:
    """The verification result of ``params`` (rendered, or read back from its
    ``out_dir`` with ``reuse``)."""
    from focalgrid.addon.verify import run_verification

    done = Path(params.out_dir) / "result.json"
    if reuse and done.is_file():
        return json.loads(done.read_text())
    return run_verification(params)


def _calibrated(r: dict) -> dict:
    """f error, σ and whether the interval holds the truth, without ("before")
    and with ("after") the defocus correction."""
    from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate

    f = r["true_focal_length_px"]
    out = {}
    for key, on in (("before", False), ("after", True)):
        cal = calibrate(
            r["render"],
            CalibrationOptions(
                angle_deg=r["alpha_deg"],
                principal_point=tuple(r["principal_point_px"]),
                confidence=r["confidence"],
                detection=DetectionOptions(defocus_correction=on),
            ),
        )
        lo, hi = cal.ci_px
        out[key] = {
            "f_px": cal.focal_length_px,
            "std_px": cal.std_px,
            "rel_error": cal.focal_length_px / f - 1,
            "inside": bool(lo <= f <= hi),
        }
    return out


def run(args) -> dict:
    from focalgrid.addon.verify import VerifyParams
    from focalgrid.calib.pattern import (
        Design,
        OpticsParams,
        measure_defocus_px,
        optics_report,
    )
    from focalgrid.cli.common import parse_resolution

    res = parse_resolution(args.resolution)
    out = Path(args.work)
    base = dict(
        lens_mm=args.lens, sensor_width_mm=36.0, resolution=res, samples=args.samples
    )
    t0 = time.perf_counter()
    sharp = _verified(VerifyParams(**base, out_dir=out / "sharp"), args.reuse)
    design = Design.load(sharp["design"])
    sharp_img = _grey(sharp["render"])
    rows = []
    f_numbers = [float(v) for v in args.f_numbers.split(",")]
    total = len(f_numbers) * args.seeds
    for i, n in enumerate(f_numbers):
        rep = optics_report(design, OpticsParams(f_number=n))
        for seed in range(args.seeds):
            done = i * args.seeds + seed
            print(f"[{done + 1}/{total}] f/{n:g} seed {seed}", file=sys.stderr)
            r = _verified(
                VerifyParams(
                    **base,
                    seed=seed,
                    f_number=n,
                    out_dir=out / f"f{n:g}_seed{seed}",
                ),
                args.reuse,
            )
            cal = _calibrated(r)
            pts = measure_defocus_px(_grey(r["render"]), sharp_img, design, report=rep)
            pred = np.array([p["predicted_px"] for p in pts])
            meas = np.array([p["measured_px"] for p in pts])
            ok = np.array([p["contained"] for p in pts])
            # where the blur is above the pixel's own spread, and measurable
            big = (pred >= 2.0) & ok
            depth = np.array([p["depth_mm"] for p in pts])
            near = depth <= np.percentile(depth, 10)
            far = depth >= np.percentile(depth, 90)
            rows.append(
                {
                    "f_number": n,
                    "seed": seed,
                    "true_f_px": r["true_focal_length_px"],
                    **cal,
                    "predicted_blur_px_near": float(np.median(pred[near])),
                    "predicted_blur_px_far": float(np.median(pred[far])),
                    "measured_blur_px_near": _median(meas[near & ok]),
                    "measured_blur_px_far": _median(meas[far & ok]),
                    "measurable_near": f"{int((near & ok).sum())}/{int(near.sum())}",
                    "measurable_far": f"{int((far & ok).sum())}/{int(far.sum())}",
                    "cycles_fstop": r["optics"]["cycles_fstop"],
                    "measured_over_predicted": float(np.median(meas[big] / pred[big]))
                    if big.any()
                    else None,
                    "points": pts,
                }
            )
    sharp_cal = _calibrated(sharp)
    return {
        "schema": "focalgrid.bench_dof/2",
        "sharp": sharp_cal,
        "resolution": list(res),
        "lens_mm": args.lens,
        "samples": args.samples,
        "renders_reused": bool(args.reuse),
        "seconds": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.1f}"


def write_outputs(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # the sampled points stay beside the renders; the committed file has the rows
    slim = {
        **report,
        "rows": [
            {
                **{k: v for k, v in r.items() if k != "points"},
                "n_points": len(r["points"]),
            }
            for r in report["rows"]
        ],
    }
    path.write_text(json.dumps(slim, indent=1) + "\n")
    w, h = report["resolution"]
    lines = [
        f"# Depth of field on Cycles renders ({report['lens_mm']:g} mm, {w}×{h}, "
        f"{report['samples']} samples)",
        "",
        "Made by `scripts/bench_dof.py`. Defocus blur diameters in px, predicted "
        "(thin lens) and measured (stroke profiles in linear light against a "
        "pinhole render) at the midpoints between crossings; near and far: the "
        "nearest and farthest tenth of those points (median); measured/predicted: "
        "the median ratio where the prediction is >= 2 px. Only profiles that fit "
        "in their window (between the neighbouring strokes) are measured: "
        "(k/n) is how many of the nearest or farthest points could be. Cycles "
        "renders no diffraction. before / after: calibrated without / with the "
        "defocus correction (calib/grid/defocus.py), the same render.",
        "",
        "| f-number | seed | f error before | f error after | σ after (px) "
        "| inside before / after | blur near pred/meas | blur far pred/meas "
        "| measured / predicted |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    s0 = report["sharp"]
    lines.insert(
        -2,
        f"The pinhole (sharp) render: f error {100 * s0['before']['rel_error']:+.4f}"
        f" % / {100 * s0['after']['rel_error']:+.4f} % (before / after).\n",
    )
    yes = {True: "yes", False: "no"}
    for r in report["rows"]:
        b, a = r["before"], r["after"]
        ratio = r["measured_over_predicted"]
        lines.append(
            f"| f/{r['f_number']:g} | {r['seed']} | {100 * b['rel_error']:+.4f} % | "
            f"{100 * a['rel_error']:+.4f} % | {a['std_px']:.3f} | "
            f"{yes[b['inside']]} / {yes[a['inside']]} | "
            f"{r['predicted_blur_px_near']:.1f} / "
            f"{_num(r['measured_blur_px_near'])} ({r['measurable_near']}) | "
            f"{r['predicted_blur_px_far']:.1f} / "
            f"{_num(r['measured_blur_px_far'])} ({r['measurable_far']}) | "
            f"{'–' if ratio is None else f'{ratio:.2f}'} |"
        )
    again = " (calibration and measurement of renders made before)"
    lines.append(
        f"\n{report['seconds']:.0f} s in all"
        + (again if report.get("renders_reused") else "")
        + "."
    )
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4), dpi=100)
    for n in sorted({r["f_number"] for r in report["rows"]}):
        pts = [p for r in report["rows"] if r["f_number"] == n for p in r["points"]]
        ax.scatter(
            [p["predicted_px"] for p in pts],
            [p["measured_px"] for p in pts],
            s=6,
            label=f"f/{n:g}",
        )
    top = max(p["predicted_px"] for r in report["rows"] for p in r["points"])
    ax.plot([0, top], [0, top], "k--", lw=0.8, label="measured = predicted")
    ax.set_xlabel("predicted defocus blur (px)")
    ax.set_ylabel("measured on the render (px)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path.with_suffix(".png"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lens", type=float, default=35.0)
    p.add_argument("--resolution", default="960x540")
    p.add_argument("--f-numbers", default="2.8,5.6,11")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--samples", type=int, default=32)
    p.add_argument("--work", default="/tmp/focalgrid-bench-dof")
    p.add_argument("--out", type=Path, default=Path("benchmarks/dof.json"))
    p.add_argument(
        "--reuse",
        action="store_true",
        help="take the renders already in --work; only calibrate and measure",
    )
    return benchlib.run_and_report(p.parse_args(argv), run, write_outputs)


if __name__ == "__main__":
    sys.exit(main())
