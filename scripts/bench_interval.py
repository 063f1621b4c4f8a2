"""Benchmark (not a test): how honest is the calibrator's 95 % interval?

Seeded Monte Carlo over synthetic images (same design, independent noise) for the
three kappa rules, and a line-level Monte Carlo where the assumed kappa is wrong
by a factor. For each: coverage of the 95 % interval and the spread of
(f_hat - f) / sigma (1 for an honest sigma).

Usage::

    .venv/bin/python scripts/bench_interval.py [--images 200] [--lines 3000]

Writes ``benchmarks/interval.json`` and ``benchmarks/interval.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from focalgrid.study.stats import wilson

ROOT = Path(__file__).resolve().parents[1]

#: The synthetic image conditions (noise as a fraction of full scale, blur px).
CONDITIONS = ((0.03, 0.6), (0.01, 1.0))


def image_study(trials: int, seed: int = 1000) -> list[dict]:
    """Per condition and kappa rule: coverage and z spread over ``trials``."""
    from focalgrid.calib import CalibrationOptions, FocalOptions, calibrate
    from focalgrid.calib.camera.model import Camera
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth import synthetic as sy

    cam = Camera(35.0 / 36.0 * 800, 800, 450)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    rows = []
    for noise, blur in CONDITIONS:
        z = {"renormalization": [], "residual": [], "half-width": []}
        inside = {k: 0 for k in z}
        t0 = time.perf_counter()
        for k in range(trials):
            si = sy.render_design(
                design,
                noise=noise,
                blur_px=blur,
                rng=np.random.default_rng(seed + k),
            )
            default = calibrate(si.image)
            res = calibrate(
                si.image,
                CalibrationOptions(focal=FocalOptions(kappa_method="residual")),
            )
            err = default.focal_length_px - cam.focal_length_px
            lo, hi = default.ci95_px
            z["renormalization"].append(err / default.std_px)
            inside["renormalization"] += lo <= cam.focal_length_px <= hi
            for rule in ("residual", "half-width"):
                std = res.std_px * math.sqrt(res.kappa_estimates[rule] / res.kappa)
                z[rule].append(err / std)
                inside[rule] += abs(err) <= 1.96 * std
            print(
                f"\r{noise:.0%} noise, blur {blur}: {k + 1}/{trials}",
                end="",
                file=sys.stderr,
            )
        print(f"  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
        for rule, zs in z.items():
            rows.append(
                {
                    "condition": f"{noise:.0%} noise, {blur:g} px blur",
                    "rule": rule,
                    "trials": trials,
                    "coverage": inside[rule] / trials,
                    "coverage_ci": list(wilson(inside[rule], trials)),
                    "z_std": float(np.std(zs, ddof=1)),
                    "z_mean": float(np.mean(zs)),
                }
            )
    return rows


def line_study(trials: int, seed: int = 7) -> list[dict]:
    """Line-level: the assumed kappa off by a factor; the raw interval against the
    one rescaled by renormalization's noise level (Student t)."""
    from scipy.stats import t as student_t

    from focalgrid.calib.estimate import renormalized_std
    from focalgrid.calib.synth import optimal_grid_trials

    alpha = math.radians(66.42182152)
    n_lines = 11
    rows = []
    for factor in (0.25, 1.0, 4.0):
        est, cam = optimal_grid_trials(
            trials=trials, seed=seed, kappa_factor=factor, n_lines=n_lines
        )
        std, _, dof = renormalized_std(est, np.array([n_lines, n_lines]), alpha)
        err = est.focal_length_px - cam.focal_length_px
        k_raw = int(np.sum(np.abs(err) <= 1.96 * est.std_px))
        k_new = int(np.sum(np.abs(err) <= student_t.ppf(0.975, dof) * std))
        rows.append(
            {
                "kappa_factor": factor,
                "trials": trials,
                "lines_per_family": n_lines,
                "raw_coverage": k_raw / trials,
                "renormalized_coverage": k_new / trials,
                "renormalized_coverage_ci": list(wilson(k_new, trials)),
                "renormalized_z_std": float(np.std(err / std, ddof=1)),
                "median_dof": float(np.median(dof)),
            }
        )
    return rows


def _table(header: str, rows: list[str]) -> list[str]:
    """A markdown table: the header row, its rule and the rows."""
    n = header.count("|") - 1
    return [header, "|" + " --- |" * n, *rows]


def to_markdown(result: dict) -> str:
    L = [
        "# Interval benchmark (scripts/bench_interval.py)",
        "",
        f"Synthetic 800×450 images of the optimal grid (3 px strokes), "
        f"{result['images']} per condition, seeded; every image calibrated with "
        "the default rule and with the residual rule (the half-width rule's σ "
        "follows from its κ, same lines and weights).",
        "",
    ]
    L += _table(
        "| condition | κ rule | coverage of the 95 % interval [95 % CI] "
        "| std of (f̂ − f)/σ |",
        [
            f"| {r['condition']} | {r['rule']} | {100 * r['coverage']:.1f} % "
            f"[{100 * r['coverage_ci'][0]:.0f}-{100 * r['coverage_ci'][1]:.0f}] "
            f"| {r['z_std']:.2f} |"
            for r in result["image_rows"]
        ],
    )
    L += [
        "",
        f"Line-level ({result['lines']} trials, "
        f"{result['line_rows'][0]['lines_per_family']} lines per family, "
        "ε = 1 px): the assumed κ off by a factor (the renormalized interval "
        "does not depend on it).",
        "",
    ]
    L += _table(
        "| κ assumed / true | raw interval coverage | renormalized (t) coverage "
        "[95 % CI] | std of (f̂ − f)/σ | median dof |",
        [
            f"| {r['kappa_factor']:g} | {100 * r['raw_coverage']:.1f} % "
            f"| {100 * r['renormalized_coverage']:.1f} % "
            f"[{100 * r['renormalized_coverage_ci'][0]:.1f}-"
            f"{100 * r['renormalized_coverage_ci'][1]:.1f}] "
            f"| {r['renormalized_z_std']:.2f} | {r['median_dof']:.1f} |"
            for r in result["line_rows"]
        ],
    )
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=200, help="per condition")
    parser.add_argument("--lines", type=int, default=3000, help="line-level trials")
    parser.add_argument("--out", default=str(ROOT / "benchmarks"))
    args = parser.parse_args(argv)
    if args.images < 2 or args.lines < 2:
        parser.error("--images and --lines must be at least 2")
    result = {
        "images": args.images,
        "lines": args.lines,
        "image_rows": image_study(args.images),
        "line_rows": line_study(args.lines),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "interval.json").write_text(json.dumps(result, indent=2) + "\n")
    md = to_markdown(result)
    (out / "interval.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
