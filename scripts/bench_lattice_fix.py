"""The effect of the lattice fix in ``refine_lines`` (issue 22): before, every pass
after the first sampled on a lattice anchored at the first two centroid offsets
instead of the image centre. Only the passes after the first see it: frames of at
most 1000 px and lines refined again after undistortion (the default for photos,
k1 estimated), so that is what this measures.

Seeded synthetic views (calib.synth, the optimal grid for a 35 mm lens on 36 mm,
rolled, noise and blur; the principal point is the image centre) at 640x480 and
960x540, each calibrated by two ``focalgrid`` commands, the old tree's and this
one's, alternately, as ``focalgrid calibrate IMAGE --json`` (the command-line
default: k1 estimated). Writes ``benchmarks/lattice_fix.json`` and ``.md``::

    python scripts/bench_lattice_fix.py --before OLD/.venv/bin/focalgrid \\
        --after .venv/bin/focalgrid [--seeds 40]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = ((640, 480), (960, 540))


def render(size: tuple[int, int], seed: int):
    """One view: (image uint8, true f)."""
    from focalgrid.calib.camera import Camera
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth.synthetic import render_design

    w, h = size
    f = 35.0 / 36.0 * w
    cam = Camera(f, w, h)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    rng = np.random.default_rng([seed, w])
    img = render_design(
        design,
        roll_deg=float(rng.uniform(-30.0, 30.0)),
        noise=0.02,
        blur_px=0.6,
        rng=rng,
    ).image
    img = np.asarray(img, float) * (255.0 if img.max() <= 1 else 1.0)
    return np.clip(img, 0, 255).astype(np.uint8), f


def calibrate(cli: str, path: Path) -> dict | None:
    p = subprocess.run([cli, "calibrate", str(path), "--json"], capture_output=True)
    return json.loads(p.stdout) if p.returncode == 0 else None


def summary(rows: list[dict], side: str) -> dict:
    z = np.array([r[side]["z"] for r in rows if r[side]])
    inside = np.array([r[side]["inside"] for r in rows if r[side]])
    err = np.array([r[side]["error_pct"] for r in rows if r[side]])
    return {
        "views": len(z),
        "mean_z": float(z.mean()),
        "se_mean_z": float(z.std(ddof=1) / math.sqrt(len(z))),
        "sd_z": float(z.std(ddof=1)),
        "inside": int(inside.sum()),
        "rms_error_pct": float(np.sqrt(np.mean(err**2))),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="the old tree's focalgrid")
    ap.add_argument("--after", required=True, help="this tree's focalgrid")
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks")
    args = ap.parse_args(argv)
    out: dict = {"seeds": args.seeds, "sizes": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for size in SIZES:
            rows = []
            for seed in range(args.seeds):
                img, f = render(size, seed)
                path = Path(tmp) / f"view_{size[0]}_{seed}.png"
                cv2.imwrite(str(path), img)
                row = {"seed": seed, "f_true": f}
                for side, cli in (("before", args.before), ("after", args.after)):
                    j = calibrate(cli, path)
                    row[side] = None
                    if j is not None:
                        lo, hi = j["ci95_px"]
                        row[side] = {
                            "f": j["focal_length_px"],
                            "std": j["std_px"],
                            "z": (j["focal_length_px"] - f) / j["std_px"],
                            "inside": bool(lo <= f <= hi),
                            "error_pct": 100 * (j["focal_length_px"] / f - 1),
                        }
                rows.append(row)
                print(f"{size} seed {seed}", file=sys.stderr, flush=True)
            key = f"{size[0]}x{size[1]}"
            out["sizes"][key] = {
                "rows": rows,
                "before": summary(rows, "before"),
                "after": summary(rows, "after"),
                "max_abs_change_sigma": max(
                    abs(r["after"]["f"] - r["before"]["f"]) / r["before"]["std"]
                    for r in rows
                    if r["after"] and r["before"]
                ),
            }
    (args.out / "lattice_fix.json").write_text(json.dumps(out, indent=1) + "\n")
    lines = [
        "# The lattice fix in refine_lines (scripts/bench_lattice_fix.py)",
        "",
        f"Seeded synthetic views ({args.seeds} per size; 35 mm on 36 mm, rolled "
        "±30°, noise 2 %, blur 0.6 px, principal point at the centre), each "
        "calibrated by the old tree's and this tree's `focalgrid calibrate IMAGE "
        "--json` (the default for photos: k1 estimated), alternately. z = (f − f "
        "true)/σ; inside: the 95 % interval holds the true f.",
        "",
        "| frame | side | views | mean z ± se | sd z | inside | rms error | "
        "max \\|f after − f before\\| / σ |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, s in out["sizes"].items():
        for side in ("before", "after"):
            t = s[side]
            lines.append(
                f"| {key} | {side} | {t['views']} | {t['mean_z']:+.2f} ± "
                f"{t['se_mean_z']:.2f} | {t['sd_z']:.2f} | {t['inside']}/{t['views']} "
                f"| {t['rms_error_pct']:.4f} % | "
                + (f"{s['max_abs_change_sigma']:.2f} |" if side == "after" else "|")
            )
    (args.out / "lattice_fix.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
