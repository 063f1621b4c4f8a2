"""Benchmark (not a test): the calibrator under depth of field, on a calibrated
synthetic model of the Cycles renders, many seeds per f-number, with and without
the defocus correction (calib/grid/defocus.py), side by side in one run.

The model (:func:`calib.synthetic.render_design_defocus`): the design's exact
projection in linear light seen from every point of the aperture (what a ray
tracer computes for a plane), the thin-lens blur of the balanced focus, a path
tracer's per-pixel noise for ``--rays`` rays (the variance of the light each pixel
sees over the aperture divided by the rays) and 8-bit sRGB. On the default design
it reproduces the Cycles renders of ``scripts/bench_dof.py``: the fitted lines
turn by the same 0.15-0.2 mrad at f/2.8 and f comes out as low; ``--rays 64``
gives about the σ_f of a 32-sample Cycles render (stratified sampling).

For each f-number: bias of f (mean error ± its standard error), mean z, the
spread of the errors against the mean σ (the renormalization's κ against the
trials), the 95 % interval's coverage, lines found, and the design's gap/spread
ratio at the worst edge.

    .venv/bin/python scripts/bench_defocus.py --seeds 24 \\
        --f-numbers 1.4,2,2.8,4,5.6,8,11,16 --out benchmarks/defocus.json

Writes the JSON and a Markdown table beside it (``.md``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import benchlib
import numpy as np


def _design(args, lines: int | None):
    from focalgrid.calib.camera.model import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.cli.common import parse_resolution

    w, h = parse_resolution(args.resolution)
    cam = blender_intrinsics(args.lens, 36.0, w, h).camera()
    return design_pattern(
        DesignParams(
            camera=cam,
            lens_mm=args.lens,
            sensor_width_mm=36.0,
            lines_per_family=lines,
            stroke_width_px=args.stroke_width_px,
        )
    )


def _trials(design, image_of, seeds: int) -> list[dict]:
    from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate
    from focalgrid.calib.core import FocalgridError

    f = design.camera.focal_length_px
    full = sum(
        float(np.linalg.norm(seg[1] - seg[0]))
        for fam in design.image_segments_px()
        for seg in fam
    )
    out = []
    for seed in range(seeds):
        img = image_of(seed)
        row = {"seed": seed}
        for key, on in (("before", False), ("after", True)):
            opts = CalibrationOptions(
                angle_deg=design.alpha_deg,
                principal_point=design.camera.principal_point_px,
                detection=DetectionOptions(defocus_correction=on),
            )
            try:
                cal = calibrate(img, opts)
            except FocalgridError as exc:
                row[key] = {"error": str(exc)}
                continue
            lo, hi = cal.ci_px
            row[key] = {
                "err_px": cal.focal_length_px - f,
                "std_px": cal.std_px,
                "inside": bool(lo <= f <= hi),
                "n_lines": list(cal.n_lines),
                "used_length": sum(
                    float(np.linalg.norm(seg[1] - seg[0]))
                    for fam in cal.segments
                    for seg in fam
                )
                / full,
            }
        out.append(row)
    return out


def summarise(trials: list[dict], key: str, lines: int, f_px: float) -> dict:
    ok = [t[key] for t in trials if "err_px" in t[key]]
    if not ok:
        return {"found": 0}
    err = np.array([t["err_px"] for t in ok])
    std = np.array([t["std_px"] for t in ok])
    n = len(ok)
    return {
        "found": n,
        "all_lines": sum(min(t["n_lines"]) == lines for t in ok),
        "bias_px": float(err.mean()),
        "bias_se_px": float(err.std(ddof=1) / math.sqrt(n)) if n > 1 else None,
        "mean_z": float((err / std).mean()),
        "spread_px": float(err.std(ddof=1)) if n > 1 else None,
        "mean_std_px": float(std.mean()),
        "spread_over_std": float(err.std(ddof=1) / std.mean()) if n > 1 else None,
        "coverage": float(np.mean([t["inside"] for t in ok])),
        "used_length": float(np.median([t["used_length"] for t in ok])),
        "max_abs_rel_error": float(np.abs(err).max() / f_px),
    }


def run(args) -> dict:
    from focalgrid.calib.pattern import OpticsParams, optics_report
    from focalgrid.calib.synth import path_traced, render_design_defocus

    rows = []
    t0 = time.perf_counter()
    for lines in [None if v == "auto" else int(v) for v in args.lines.split(",")]:
        design = _design(args, lines)
        n_lines = design.lines_per_family
        f_px = design.camera.focal_length_px
        for n in [float(v) for v in args.f_numbers.split(",")]:
            t1 = time.perf_counter()
            rep = optics_report(design, OpticsParams(f_number=n))
            mean, second = render_design_defocus(design, rep)
            t_render = time.perf_counter() - t1

            def image_of(seed, mean=mean, second=second, n=n, lines=n_lines):
                rng = np.random.default_rng([int(n * 10), lines, seed])
                return path_traced(mean, second, samples=args.rays, rng=rng)

            trials = _trials(design, image_of, args.seeds)
            row = {
                "lines": n_lines,
                "f_number": n,
                "spread_px": rep.spread_px,
                "clear_gap_px": rep.clear_gap_px,
                "gap_over_spread": rep.clear_gap_px / rep.spread_px,
                "true_f_px": design.camera.focal_length_px,
                "render_seconds": round(t_render, 1),
                "before": summarise(trials, "before", n_lines, f_px),
                "after": summarise(trials, "after", n_lines, f_px),
                "trials": trials,
            }
            rows.append(row)
            b, a = row["before"], row["after"]
            print(
                f"N={n_lines} f/{n:g} gap/spread {row['gap_over_spread']:.2f}: "
                f"bias {b.get('bias_px', math.nan):+.3f} -> "
                f"{a.get('bias_px', math.nan):+.3f} px, coverage "
                f"{b.get('coverage', math.nan):.2f} -> "
                f"{a.get('coverage', math.nan):.2f} "
                f"({time.perf_counter() - t1:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return {
        "schema": "focalgrid.bench_defocus/1",
        "resolution": args.resolution,
        "lens_mm": args.lens,
        "stroke_width_px": args.stroke_width_px,
        "rays": args.rays,
        "seeds": args.seeds,
        "seconds": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }


def _cell(s: dict, fmt: str, key: str) -> str:
    v = s.get(key)
    return "–" if v is None else format(v, fmt)


def write_outputs(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1) + "\n")
    lines = [
        f"# The calibrator under depth of field: synthetic model, "
        f"{report['seeds']} seeds per row ({report['lens_mm']:g} mm, "
        f"{report['resolution']}, {report['rays']} rays per pixel)",
        "",
        "Made by `scripts/bench_defocus.py` (its docstring describes the model). "
        "before / after: without / with the defocus correction "
        "(calib/grid/defocus.py). "
        "bias: mean f error ± its standard error; spread/σ: the errors' standard "
        "deviation over the mean σ the calibrator reports (1 for an honest σ); "
        "coverage: of the 95 % interval; lines: seeds on which every line of both "
        "families was used; used: the length of the fitted parts over the strokes' "
        "length in the image (median over seeds); gap/spread: the design's clear "
        "gap over the combined spread at the worst edge.",
        "",
        "| N | f-number | gap/spread | lines | used | bias before (px) "
        "| bias after (px) "
        "| mean z before / after | σ (px) | spread/σ before / after "
        "| coverage before / after |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in report["rows"]:
        b, a = r["before"], r["after"]
        if not a.get("found"):
            lines.append(
                f"| {r['lines']} | f/{r['f_number']:g} | "
                f"{r['gap_over_spread']:.2f} | 0/{report['seeds']} | – | not found "
                "| | | | | |"
            )
            continue
        lines.append(
            f"| {r['lines']} | f/{r['f_number']:g} | {r['gap_over_spread']:.2f} | "
            f"{a['all_lines']}/{report['seeds']} | {a['used_length']:.2f} | "
            f"{_cell(b, '+.3f', 'bias_px')} ± {_cell(b, '.3f', 'bias_se_px')} | "
            f"{_cell(a, '+.3f', 'bias_px')} ± {_cell(a, '.3f', 'bias_se_px')} | "
            f"{_cell(b, '+.2f', 'mean_z')} / {_cell(a, '+.2f', 'mean_z')} | "
            f"{_cell(a, '.3f', 'mean_std_px')} | "
            f"{_cell(b, '.2f', 'spread_over_std')} / "
            f"{_cell(a, '.2f', 'spread_over_std')} | "
            f"{_cell(b, '.2f', 'coverage')} / {_cell(a, '.2f', 'coverage')} |"
        )
    lines.append(f"\n{report['seconds']:.0f} s in all.")
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lens", type=float, default=35.0, help="lens mm (36 mm sensor)")
    p.add_argument("--resolution", default="1920x1080", help="frame WxH")
    p.add_argument("--stroke-width-px", type=float, default=4.0, help="stroke px")
    p.add_argument(
        "--lines", default="auto", help="lines per family, comma-separated or auto"
    )
    p.add_argument("--f-numbers", default="2.8,5.6,11", help="comma-separated")
    p.add_argument("--seeds", type=int, default=24, help="noise seeds per row")
    p.add_argument("--rays", type=int, default=64, help="path-tracer rays per pixel")
    p.add_argument("--out", type=Path, default=Path("benchmarks/defocus.json"))
    return benchlib.run_and_report(p.parse_args(argv), run, write_outputs)


if __name__ == "__main__":
    sys.exit(main())
