"""Benchmark (not a test): is the 95 % interval honest on small Cycles renders?

Issue 15's proof renders the rig through a shifted portrait camera. At 270x480 one
seed missed by 3.3 sigma; this asks whether that is luck or an interval too narrow
at small frames. For each frame size, ``--seeds`` Cycles renders (seeds 0..n-1,
the same design and camera, lens shift (0.04, -0.03)) go through ``focalgrid
verify``'s pipeline; reported: the coverage of the 95 % interval (Wilson 95 %
bounds), the spread of the errors against the predicted sigma (with its chi-square
95 % range), the mean error (with its standard error) and the largest |z|.

Usage::

    .venv/bin/python scripts/bench_render_interval.py [--seeds 80] \
        [--sizes 270x480,540x960]

Writes ``benchmarks/render_interval.json`` and ``benchmarks/render_interval.md``.
Each size takes about 4-8 s per seed on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHIFT = (0.04, -0.03)


def run_size(size: tuple[int, int], seeds: int, samples: int) -> dict:
    from focalgrid.addon.verify import VerifyParams, run_verification

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seeds):
            r = run_verification(
                VerifyParams(
                    lens_mm=35.0,
                    resolution=size,
                    shift_x=SHIFT[0],
                    shift_y=SHIFT[1],
                    samples=samples,
                    seed=seed,
                    out_dir=Path(tmp),
                )
            )
            lo, hi = r["ci95_px"]
            rows.append(
                {
                    "seed": seed,
                    "error_px": r["error_px"],
                    "std_px": r["std_px"],
                    "half_width_px": (hi - lo) / 2,
                    "inside": bool(r["inside"]),
                }
            )
            print(
                f"  {size[0]}x{size[1]} seed {seed + 1}/{seeds}: error "
                f"{r['error_px']:+.4f} px, sigma {r['std_px']:.4f}",
                file=sys.stderr,
            )
    return summarise(size, rows)


def summarise(size, rows) -> dict:
    from focalgrid.study.stats import wilson

    n = len(rows)
    e = np.array([r["error_px"] for r in rows])
    s = np.array([r["std_px"] for r in rows])
    k = sum(r["inside"] for r in rows)
    ratio = float(e.std(ddof=1) / np.sqrt(np.mean(s**2)))
    # chi-square 95 % range of a sample sd ratio, by the normal approximation of
    # the sd's sampling distribution (n large): 1 +- 1.96 / sqrt(2 (n - 1))
    half = 1.96 / np.sqrt(2 * (n - 1))
    z = e / s
    return {
        "size": f"{size[0]}x{size[1]}",
        "n": n,
        "inside": int(k),
        "coverage": k / n,
        "coverage_wilson95": list(wilson(k, n)),
        "sd_ratio": ratio,
        "sd_ratio_range95": [1 - half, 1 + half],
        "mean_error_px": float(e.mean()),
        "mean_error_se_px": float(e.std(ddof=1) / np.sqrt(n)),
        "max_abs_z": float(np.abs(z).max()),
        "rows": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=80)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--sizes", default="270x480,540x960")
    a = ap.parse_args()
    from focalgrid.calib.core import parse_pair

    t0 = time.perf_counter()
    results = [
        run_size(parse_pair(s, int, f"--sizes: {s!r} is not WxH"), a.seeds, a.samples)
        for s in a.sizes.split(",")
    ]
    out = {
        "samples": a.samples,
        "shift": SHIFT,
        "seconds": time.perf_counter() - t0,
        "sizes": results,
    }
    (ROOT / "benchmarks" / "render_interval.json").write_text(json.dumps(out, indent=1))
    lines = [
        "# The interval on small Cycles renders (scripts/bench_render_interval.py)",
        "",
        f"35 mm on 36 mm, portrait, lens shift {SHIFT}, {a.samples} samples, seeds "
        f"0..{a.seeds - 1} per size; {out['seconds']:.0f} s in all.",
        "",
        "| frame | renders | truth inside | Wilson 95 % | sd(error) / sigma "
        "| 95 % range | mean error (px) | max abs z |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        lo, hi = r["coverage_wilson95"]
        a_, b_ = r["sd_ratio_range95"]
        lines.append(
            f"| {r['size']} | {r['n']} | {r['inside']} "
            f"({100 * r['coverage']:.1f} %) | {100 * lo:.1f}-{100 * hi:.1f} % "
            f"| {r['sd_ratio']:.2f} | {a_:.2f}-{b_:.2f} "
            f"| {r['mean_error_px']:+.4f} ± {r['mean_error_se_px']:.4f} "
            f"| {r['max_abs_z']:.2f} |"
        )
    (ROOT / "benchmarks" / "render_interval.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
