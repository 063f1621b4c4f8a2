"""Benchmark (not a test): the flat field (ImageOptions.flat_field) on colour
photos from a camera's pipeline, before and after on the same photos in one run.
Writes benchmarks/flatfield.{json,md}.

Every photo is made exactly as scripts/bench_camera_pipeline.py makes it (its
conditions, seeded per lens, seed and condition; its random cameras, seed 2412,
so the first N trials are that benchmark's first N) and calibrated twice on
green: without the flat field (the calibrator before) and with it. The time the
flat field itself takes on each still is measured apart (CPU time), as is each
calibration's.

    .venv/bin/python scripts/bench_flatfield.py --seeds 8 --accept 72 \\
        --out benchmarks/flatfield.json
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import benchlib
import numpy as np

_spec = importlib.util.spec_from_file_location(
    "bench_camera_pipeline", Path(__file__).with_name("bench_camera_pipeline.py")
)
bcp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bcp)

METHODS = {
    "green, no flat field": {"flat_field": False},
    "green, flat field": {"flat_field": True},
}
DEFAULT_CONDITIONS = [
    "noise alone",
    "lateral CA (+0.15 %, +0.10 %)",
    "vignetting cos^4",
    "vignetting poly -0.3",
    "CA + JPEG 90 (4:2:0)",
]


def _flat_cpu(bgr) -> float:
    """CPU seconds of the flat field alone on the still's green plane."""
    from focalgrid.calib.core import to_grey
    from focalgrid.calib.grid.flatfield import flat_field

    g = to_grey(np.ascontiguousarray(bgr[..., 1]))
    t0 = time.process_time()
    flat_field(g)
    return time.process_time() - t0


def run_conditions(args, w, h) -> list[dict]:
    out = []
    t0 = time.perf_counter()
    names = [n for n, _ in bcp.CONDITIONS]
    for lens in args.lenses:
        for seed in range(args.seeds):
            for name in args.conditions:
                k = names.index(name)
                d, _cam, bgr = bcp._photo(lens, w, h, seed, bcp.CONDITIONS[k][1], k)
                rec = {
                    "condition": name,
                    "lens": lens,
                    "seed": seed,
                    "flat_cpu_s": _flat_cpu(bgr),
                }
                for m, image in METHODS.items():
                    rec[m] = bcp._calibrate(bgr, d, image)
                out.append(rec)
            print(
                f"conditions: {lens:g} mm seed {seed} "
                f"({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


def run_acceptance(args, w, h) -> list[dict]:
    """bench_camera_pipeline's random cameras, drawn the same way (seed 2412)."""
    from focalgrid.calib.synth import CameraRanges, camera_image, random_camera

    rng0 = np.random.default_rng(2412)
    out = []
    t0 = time.perf_counter()
    for k in range(args.accept):
        lens = float(rng0.choice(args.lenses))
        band = bcp.BANDS[k % len(bcp.BANDS)]
        seed = int(rng0.integers(1 << 30))
        rng = np.random.default_rng([seed, k])
        cam = random_camera(rng, CameraRanges(full_well_e=band))
        d = bcp._design(lens, w, h)
        roll = float(rng.uniform(-2, 2))
        rgb = bcp._radiance(lens, w, h, cam.ca_red, cam.ca_blue, roll)
        bgr = camera_image(
            rgb,
            replace(cam, ca_red=0.0, ca_blue=0.0),
            rng,
            pp=d.camera.principal_point_px,
            f_px=d.camera.focal_length_px,
        )
        rec = {
            "trial": k,
            "lens": lens,
            "band": list(band),
            "camera": cam.to_dict(),
            "flat_cpu_s": _flat_cpu(bgr),
        }
        for m, image in METHODS.items():
            rec[m] = bcp._calibrate(bgr, d, image)
        out.append(rec)
        if k % 12 == 11:
            print(
                f"acceptance {k + 1}/{args.accept} ({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


def _row(label: str, recs: list[dict]) -> list[str]:
    L = []
    for m in METHODS:
        s = bcp.stats([r[m] for r in recs])
        cpu = [r[m]["cpu_s"] for r in recs if "cpu_s" in r[m]]
        L.append(
            f"| {label} | {m} | {s.get('n', 0)} | {bcp._cell(s)} | "
            f"{np.median(cpu) if cpu else math.nan:.2f} |"
        )
    return L


def tables(report: dict) -> list[str]:
    head = (
        "| rows | method | n | bias (1e-5) | mean z | max abs z | coverage | "
        "median CPU s a still |"
    )
    rule = "| --- | --- | --- | --- | --- | --- | --- | --- |"
    L = [
        "# The flat field on colour photos (scripts/bench_flatfield.py)",
        "",
        f"{report['resolution']}, lenses "
        f"{', '.join(f'{v:g}' for v in report['lenses'])}"
        f" mm; the same photos calibrated on green without and with "
        "ImageOptions(flat_field=True), in one run. Bias in 1e-5 of f (truth: "
        "green's f); mean z ± its standard error; coverage of the 95 % interval "
        "[Clopper-Pearson 95 %]. Photos made as in scripts/bench_camera_pipeline.py.",
        "",
    ]
    recs = report["conditions"]
    if recs:
        L += [f"## Each condition ({report['seeds']} seeds per lens)", "", head, rule]
        for name in report["condition_names"]:
            rs = [r for r in recs if r["condition"] == name]
            L += _row(f"{name}, lenses pooled", rs)
            for lens in report["lenses"]:
                L += _row(f"{name}, {lens:g} mm", [r for r in rs if r["lens"] == lens])
    acc = report["acceptance"]
    if acc:
        L += [
            "",
            f"## Random cameras (seed 2412, the first {len(acc)} trials of "
            "bench_camera_pipeline's acceptance draw)",
            "",
            "Goal: coverage ≥ 0.90, |mean z| ≤ 0.7, no |z| > 4. "
            + bcp._tolerance(len(acc)),
            "",
            head,
            rule,
        ]
        groups = [("all", acc)]
        groups += [
            (f"{lens:g} mm", [r for r in acc if r["lens"] == lens])
            for lens in report["lenses"]
        ]
        groups += [
            (f"{v} vignetting", [r for r in acc if r["camera"].get("vignetting") == v])
            for v in ("cos4", "poly")
        ]
        groups += [
            (f"full well {lo:g}-{hi:g}", [r for r in acc if r["band"] == [lo, hi]])
            for lo, hi in bcp.BANDS
        ]
        for label, rs in groups:
            L += _row(label, rs)
    flat = [r["flat_cpu_s"] for r in recs + acc]
    if flat:
        L += [
            "",
            f"The flat field alone: median {1e3 * np.median(flat):.1f} ms CPU a "
            f"still (max {1e3 * max(flat):.1f} ms), {len(flat)} stills.",
        ]
    L.append(f"\n{report['seconds']:.0f} s in all.")
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lenses", default="18,35,85")
    p.add_argument("--resolution", default="1280x720")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--accept", type=int, default=72)
    p.add_argument(
        "--conditions",
        default=";".join(DEFAULT_CONDITIONS),
        help="conditions (names as in bench_camera_pipeline, ';' between)",
    )
    p.add_argument("--out", type=Path, default=Path("benchmarks/flatfield.json"))
    p.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="write --out from these runs' JSON instead of running",
    )
    args = p.parse_args(argv)
    if args.merge:
        runs = [json.loads(q.read_text()) for q in args.merge]
        report = dict(runs[0])
        for key in ("conditions", "acceptance"):
            report[key] = [x for r in runs for x in r[key]]
        report["condition_names"] = next(
            (r["condition_names"] for r in runs if r["conditions"]), []
        )
        report["seeds"] = max(r["seeds"] for r in runs)
        report["seconds"] = max(r["seconds"] for r in runs)
        report["merged_from"] = [str(q.name) for q in args.merge]
    else:
        args.lenses = [float(v) for v in args.lenses.split(",")]
        args.conditions = [c.strip() for c in args.conditions.split(";") if c.strip()]
        names = [n for n, _ in bcp.CONDITIONS]
        bad = [c for c in args.conditions if c not in names]
        if bad:
            p.error(f"unknown condition(s): {bad}")
        w, h = (int(v) for v in args.resolution.split("x"))
        t0 = time.perf_counter()
        report = {
            "schema": "focalgrid.bench_flatfield/1",
            "resolution": args.resolution,
            "lenses": args.lenses,
            "seeds": args.seeds,
            "condition_names": args.conditions,
        }
        report["conditions"] = run_conditions(args, w, h) if args.seeds else []
        report["acceptance"] = run_acceptance(args, w, h) if args.accept else []
        report["seconds"] = time.perf_counter() - t0
    md = tables(report)
    benchlib.write_report(args.out, report, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
