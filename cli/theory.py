"""``focalgrid theory``: the optimal pattern of Theorems 1-2 and the square grid."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "print the paper's optimal grid (Theorems 1-2) and the square-grid comparison"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``focalgrid theory``."""
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot",
        metavar="DIR",
        type=Path,
        help="write figures 8a (V(α)) and 8b (1/V(θ, θ', α*)) as PNG and SVG to DIR",
    )


def run(args: argparse.Namespace) -> int:
    """Print the summary; optionally write the figures."""
    from ..calib.estimate import optimal_grid_summary

    s = optimal_grid_summary()
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print("Optimal grid pattern (Kanatani & Maruyama 1995, Theorem 2)")
        print(f"  angle between the families  α* = {s['alpha_deg']:.8f}°")
        print(f"  angle to the optical axis   θ* = {s['theta_deg']:.8f}°")
        print(f"  plate inclination           β* = {s['beta_deg']:.7f}°")
        print(f"  image angle of the families γ  = {s['gamma_deg']:.6f}°")
        print("Square grid (α = 90°) at its own optimum (Theorem 1)")
        print(f"  θ = {s['square_theta_deg']:.4f}°   β = {s['square_beta_deg']:.4f}°")
        print(
            f"Variance of f, optimal / square: {s['min_variance_ratio']:.8f} "
            f"(standard deviation ratio {s['std_ratio']:.4f})"
        )
    if args.plot is not None:
        from ..calib.pattern import theory_figure_files
        from .common import commit_outputs

        # drawn in memory, then written as one step: a failure leaves no file
        # and no folder it made
        files = [(args.plot / name, data) for name, data in theory_figure_files()]
        paths = commit_outputs(files, make_parents=True)
        if not args.json:
            for path in paths:
                print(f"wrote {path}")
    return 0
