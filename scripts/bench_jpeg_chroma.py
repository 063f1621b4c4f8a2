"""Benchmark (not a test): how far a JPEG's subsampled chroma moves green's f,
per unit of lateral CA, by JPEG quality; the numbers behind
focalgrid.calib.colour.chroma_allowance's two constants. Writes
benchmarks/jpeg_chroma.{json,md}.

Renders as bench_camera_pipeline.py's (exact scenes, each channel through its own
camera, truth green's f; the noise of a 20 000 e- full well and 3 e- of read
noise), written as a JPEG file by OpenCV (4:2:0) at each quality and calibrated
from the file, so that the allowance applies; four CA pairs of both signs, three
lenses, a few seeds. Per quality: the largest and the mean |f error| per unit of
|a_r| + |a_b| (what the allowance bounds), the allowance's own value per unit,
and z without the allowance and with it.

    .venv/bin/python scripts/bench_jpeg_chroma.py --seeds 3
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import bench_camera_pipeline as cp
import benchlib
import numpy as np

QUALITIES = (75, 80, 85, 90, 95, 97)
CA_PAIRS = ((0.0015, 0.0010), (-0.0015, 0.0015), (0.0, 0.0020), (0.0020, 0.0))


def trial(lens, seed, q, ca, tmp: Path) -> dict:
    from focalgrid.calib.synth import CameraPipeline, jpeg_bytes

    d = cp._design(lens, 1280, 720)
    rng = np.random.default_rng([int(lens), seed, q, CA_PAIRS.index(tuple(ca))])
    cam = CameraPipeline(**cp.BASE, ca_red=ca[0], ca_blue=ca[1], jpeg_quality=q)
    roll = float(rng.uniform(-2, 2))
    rgb = cp._radiance(lens, 1280, 720, ca[0], ca[1], roll)
    bgr = cp.sensor_image(rgb, cam, rng, d, written=True)
    path = tmp / "photo.jpg"
    path.write_bytes(jpeg_bytes(bgr, cam))
    rec = cp._calibrate(str(path), d, {})
    if "error" in rec:
        return rec
    f = d.camera.focal_length_px
    total = abs(ca[0]) + abs(ca[1])
    s_all = rec["std"] / f
    s_lines = float(np.sqrt(max(s_all**2 - (rec["chroma_std"]) ** 2, 0.0)))
    from focalgrid.calib.core import jpeg_chroma

    rec.update(
        jpeg_scale=jpeg_chroma(path.read_bytes()).chroma_scale,
        ca_measured=sum(abs(v[0]) for v in rec["ca"].values() if v is not None),
        quality=q,
        lens=lens,
        ca_true=list(ca),
        per_ca=abs(rec["rel"]) / total,
        allowance_per_ca=rec["chroma_std"] / total,
        z_without=rec["rel"] / s_lines,
    )
    return rec


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--first-seed", type=int, default=2, help="0-1 fitted the constants")
    p.add_argument("--lenses", default="18,35,85")
    p.add_argument("--out", type=Path, default=Path("benchmarks/jpeg_chroma.json"))
    a = p.parse_args(argv)
    lenses = [float(v) for v in a.lenses.split(",")]
    t0 = time.perf_counter()
    recs = []
    with tempfile.TemporaryDirectory() as tmp:
        for q in QUALITIES:
            for ca in CA_PAIRS:
                for lens in lenses:
                    for seed in range(a.first_seed, a.first_seed + a.seeds):
                        recs.append(trial(lens, seed, q, ca, Path(tmp)))
            print(f"quality {q} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    md = [
        "# A JPEG's subsampled chroma and green's f (scripts/bench_jpeg_chroma.py)",
        "",
        f"1280x720, lenses {a.lenses} mm, {a.seeds} seeds, CA pairs (a_r, a_b) "
        f"{', '.join(f'({r:+.4f}, {b:+.4f})' for r, b in CA_PAIRS)}; OpenCV's JPEG "
        "4:2:0, calibrated from the file. |error| per CA: |f - f_true| / f over "
        "|a_r| + |a_b| (true). The allowance (calib.colour.chroma_allowance) is one "
        "σ: (0.005 + 0.08 s) (|a_r| + |a_b|), the CA as measured, s the chroma "
        "table's scale; its constants were fitted on seeds 0-1, these are seeds "
        f"{a.first_seed}-{a.first_seed + a.seeds - 1}. RMS per measured CA: the RMS "
        "of the error less the lines' own σ, per unit of the measured "
        "|a_r| + |a_b| (what the allowance is).",
        "",
        "| quality | s | trials | max abs error per CA | RMS per measured CA "
        "| allowance per measured CA | mean z, max abs z without "
        "| mean z, max abs z with | coverage with |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for q in QUALITIES:
        rs = [r for r in recs if r.get("quality") == q]
        if not rs:
            continue
        per = np.array([r["per_ca"] for r in rs])
        zw = np.array([r["z_without"] for r in rs])
        z = np.array([r["z"] for r in rs])
        s = float(np.median([r["jpeg_scale"] for r in rs]))
        meas = np.array([r["ca_measured"] for r in rs])
        rel = np.array([r["rel"] for r in rs])
        lines = rel / np.where(zw == 0, np.inf, zw)
        rms = np.sqrt(max(np.mean(rel**2 - lines**2), 0.0) / np.mean(meas**2))
        allow = np.mean([r["chroma_std"] for r in rs]) / np.mean(meas)
        md.append(
            f"| {q} | {s:.3f} | {len(rs)} | {per.max():.4f} | {rms:.4f} | "
            f"{allow:.4f} | "
            f"{zw.mean():+.2f}, {abs(zw).max():.1f} | {z.mean():+.2f}, "
            f"{abs(z).max():.1f} | {np.mean([r['inside'] for r in rs]):.2f} |"
        )
    errors = [r for r in recs if "error" in r]
    md += ["", f"Errors: {len(errors)}. {time.perf_counter() - t0:.0f} s."]
    report = {"qualities": QUALITIES, "ca_pairs": CA_PAIRS, "trials": recs}
    benchlib.write_report(a.out, report, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
