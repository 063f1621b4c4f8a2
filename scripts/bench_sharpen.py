"""Benchmark (not a test): a camera's unsharp mask on depth-of-field renders, the
calibrator with the mask undone (calib/grid/unsharp.py, the default) and without
(ImageOptions(undo_sharpening=False): the calibrator before issue 24), side by
side with the unsharpened image of the same seed. Writes benchmarks/sharpen.{json,md}.

Two sets of renders:

- the synthetic model of scripts/bench_defocus.py (35 mm, 1920x1080, N = 21,
  balanced focus; ``--rays`` path-tracer rays per pixel, 64 ≈ a 32-sample Cycles
  render), ``--seeds`` noise seeds per f-number;
- Cycles renders made by ``focalgrid verify --f-number N`` (``--cycles DIR...``:
  folders holding a verify ``result.json``), as many as given.

The unsharp mask is a camera's: on the 8-bit sRGB-encoded image,
out = img + a (img − G_σ * img), clipped and rounded. z = (f − f_true) / σ;
"paired" is the mean of z(sharpened) − z(unsharpened) of the same seed, ± its
standard error.

    .venv/bin/python scripts/bench_sharpen.py --seeds 20 --f-numbers 2,2.8,4 \\
        --cycles renders/dof/* --out benchmarks/sharpen.json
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

USMS = ((1.0, 0.5), (1.25, 0.75), (1.5, 1.0))


def sharpen8(img8: np.ndarray, sigma: float, amount: float) -> np.ndarray:
    import cv2

    v = img8.astype(np.float32) / 255.0
    b = cv2.GaussianBlur(v, (0, 0), sigma, sigma, borderType=cv2.BORDER_REFLECT)
    return np.clip(np.rint((v + amount * (v - b)) * 255.0), 0, 255).astype(np.uint8)


def _calibrate(img, alpha, pp, f_true, undo: bool) -> dict:
    from focalgrid.calib import CalibrationOptions, ImageOptions, calibrate
    from focalgrid.calib.core import FocalgridError

    t0 = time.process_time()
    try:
        c = calibrate(
            img,
            CalibrationOptions(
                angle_deg=alpha,
                principal_point=tuple(pp),
                image=ImageOptions(undo_sharpening=undo),
            ),
        )
    except FocalgridError as exc:
        return {"error": str(exc)}
    lo, hi = c.ci95_px
    return {
        "err": c.focal_length_px - f_true,
        "std": c.std_px,
        "z": (c.focal_length_px - f_true) / c.std_px,
        "inside": lo <= f_true <= hi,
        "mask": c.unsharp_mask,
        "cpu_s": time.process_time() - t0,
    }


def _one(img, alpha, pp, f_true) -> dict:
    """The unsharpened image and every mask, with and without the undo."""
    rec = {"none": _calibrate(img, alpha, pp, f_true, True)}
    for s, a in USMS:
        q = sharpen8(img, s, a)
        rec[f"{s:g}:{a:g}"] = {
            "current": _calibrate(q, alpha, pp, f_true, False),
            "undone": _calibrate(q, alpha, pp, f_true, True),
        }
    return rec


def run_model(args) -> list[dict]:
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import (
        DesignParams,
        OpticsParams,
        design_pattern,
        optics_report,
    )
    from focalgrid.calib.synth import path_traced, render_design_defocus

    cam = blender_intrinsics(35.0, 36.0, 1920, 1080).camera()
    d = design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))
    out = []
    t0 = time.perf_counter()
    for n in args.f_numbers:
        mean, second = render_design_defocus(
            d, optics_report(d, OpticsParams(f_number=n))
        )
        for seed in range(args.seeds):
            rng = np.random.default_rng([int(n * 10), d.lines_per_family, seed])
            img = path_traced(mean, second, samples=args.rays, rng=rng)
            rec = _one(img, d.alpha_deg, cam.principal_point_px, cam.focal_length_px)
            out.append(
                {"set": f"model, {args.rays} rays", "f_number": n, "seed": seed, **rec}
            )
            print(
                f"model f/{n:g} seed {seed} ({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


def run_cycles(args) -> list[dict]:
    import cv2

    out = []
    for folder in args.cycles:
        res = json.loads((Path(folder) / "result.json").read_text())
        img = cv2.imread(str(Path(folder) / "render.png"), cv2.IMREAD_GRAYSCALE)
        n = (res.get("optics") or {}).get("f_number")
        w, h = res["resolution_px"]
        rec = _one(
            img,
            res["alpha_deg"],
            res["principal_point_px"],
            res["true_focal_length_px"],
        )
        out.append(
            {
                "set": f"Cycles {w}x{h}, {res['samples']} samples",
                "f_number": n,
                "seed": res["seed"],
                "folder": str(folder),
                **rec,
            }
        )
        print(f"cycles {folder}", file=sys.stderr, flush=True)
    return out


def _stats(zs, inside=None) -> dict:
    z = np.asarray([v for v in zs if v is not None and math.isfinite(v)])
    n = len(z)
    if n == 0:
        return {"n": 0}
    out = {
        "n": n,
        "mean": float(z.mean()),
        "se": float(z.std(ddof=1) / math.sqrt(n)) if n > 1 else None,
        "max_abs": float(np.abs(z).max()),
    }
    if inside is not None:
        out["coverage"] = float(np.mean(inside))
    return out


def table(report: dict) -> list[str]:
    from scipy.stats import norm

    L = [
        "# An unsharp mask on depth-of-field renders (scripts/bench_sharpen.py)",
        "",
        "The mask on the 8-bit sRGB image (σ px : amount). unsharpened: the same "
        "seed without it. current: the calibrator before issue 24 "
        "(undo_sharpening=False). undone: the default (the mask found on the "
        "strokes and undone before the defocus correction). mean z ± its standard "
        "error; paired: mean of z(sharpened) − z(unsharpened), same seed. "
        "Goal: |mean z| ≤ 0.5, with the tolerance of the trial count "
        "(tests/mcstats.py mean_bound, false-alarm rate 1e-3): 'ok' when 0.5 + "
        "3.29 sd/√n holds it. mask: the median variance a σ² found (px²; the true "
        "one in the column's name).",
        "",
        "| renders | f-number | mask σ:a (a σ²) | n | unsharpened z | current z | "
        "undone z | paired current | paired undone | undone coverage | mask found "
        "(a σ², median) | goal: current / undone |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    recs = report["rows"]
    keys = sorted({(r["set"], r["f_number"]) for r in recs}, key=str)
    zq = float(norm.isf(1e-3 / 2))
    summary = []
    for key in keys:
        rs = [r for r in recs if (r["set"], r["f_number"]) == key]
        none = [r["none"].get("z") for r in rs]
        for s, a in USMS:
            k = f"{s:g}:{a:g}"
            cur = [r[k]["current"].get("z") for r in rs]
            und = [r[k]["undone"].get("z") for r in rs]
            ins = [r[k]["undone"].get("inside") for r in rs if "z" in r[k]["undone"]]
            pc = [
                c - b
                for c, b in zip(cur, none, strict=True)
                if c is not None and b is not None
            ]
            pu = [
                u - b
                for u, b in zip(und, none, strict=True)
                if u is not None and b is not None
            ]
            sn, sc, su = _stats(none), _stats(cur), _stats(und, ins)
            spc, spu = _stats(pc), _stats(pu)
            found = [
                (r[k]["undone"].get("mask") or {}).get("variance_px2", 0.0)
                for r in rs
                if "z" in r[k]["undone"]
            ]

            def goal(x):
                sd = (x.get("se") or 0.0) * math.sqrt(max(x["n"], 1))
                return bool(x["n"]) and abs(x["mean"]) <= 0.5 + zq * sd / math.sqrt(
                    x["n"]
                )

            ok, ok_current = goal(su), goal(sc)
            summary.append(
                {
                    "set": key[0],
                    "f_number": key[1],
                    "usm": [s, a],
                    "unsharpened": sn,
                    "current": sc,
                    "undone": su,
                    "paired_current": spc,
                    "paired_undone": spu,
                    "found_variance_median": float(np.median(found)) if found else None,
                    "ok": bool(ok),
                }
            )

            def cell(x):
                if not x.get("n"):
                    return "–"
                se = f" ± {x['se']:.2f}" if x.get("se") is not None else ""
                return f"{x['mean']:+.2f}{se}"

            L.append(
                f"| {key[0]} | f/{key[1]:g} | {s:g}:{a:g} ({a * s * s:.2f}) | "
                f"{su['n']} | {cell(sn)} | {cell(sc)} | {cell(su)} | {cell(spc)} | "
                f"{cell(spu)} | {su.get('coverage', math.nan):.2f} | "
                f"{np.median(found) if found else math.nan:.2f} | "
                f"{'ok' if ok_current else 'NO'} / {'ok' if ok else 'NO'} |"
            )
    report["summary"] = summary
    none_found = [
        (r["none"].get("mask") or {}).get("variance_px2")
        for r in recs
        if r["none"].get("mask")
    ]
    L.append(
        f"\nUnsharpened images with a mask found (and undone): {len(none_found)} of "
        f"{len(recs)}."
    )
    L.append(f"\n{report['seconds']:.0f} s in all.")
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--f-numbers", default="2,2.8,4")
    p.add_argument("--rays", type=int, default=64)
    p.add_argument("--cycles", nargs="*", default=[], help="verify output folders")
    p.add_argument("--out", type=Path, default=Path("benchmarks/sharpen.json"))
    args = p.parse_args(argv)
    args.f_numbers = [float(v) for v in args.f_numbers.split(",")]
    t0 = time.perf_counter()
    rows = (run_model(args) if args.seeds else []) + run_cycles(args)
    report = {
        "schema": "focalgrid.bench_sharpen/1",
        "rays": args.rays,
        "usms": USMS,
        "rows": rows,
    }
    report["seconds"] = time.perf_counter() - t0
    md = table(report)
    benchlib.write_report(args.out, report, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
