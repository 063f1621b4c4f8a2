"""Benchmark (not a test): time against resolution for one still (``calibrate``) and
for video frames, single-image and streamed (``calibrate_frames(stream=True)``),
side by side in one run, single thread; write benchmarks/speed.{json,md}.

"before" is the code at ``git merge-base HEAD main``, exported with ``git archive``
and timed in a subprocess of its own; "after" is this tree, also in a subprocess.
The subprocesses alternate round by round, so the shared machine's load changes
hit both alike. Every measurement runs with cv2.setNumThreads(1) and
OMP/OPENBLAS/MKL threads 1. The frames are synthetic renders of the optimal design
(noise 0.02, blur 0.5 px) through a lens ramping by 0.2 mm per frame; the stills
are the first frame of each sequence, plus the Blender renders given with --still.

Usage: .venv/bin/python scripts/bench_speed.py [--repeats N] [--frames N]
    [--still WxH=PATH ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIZES = ((960, 540), (1920, 1080), (3840, 2160))
THREADS = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}

#: Run inside a subprocess with the package to time first on sys.path.
WORKER = r"""
import json, sys, time
import cv2
cv2.setNumThreads(1)
import numpy as np
from focalgrid.calib.imageio import load_image
from focalgrid.calib.pipeline import CalibrationOptions, calibrate
from focalgrid.calib import video
job = json.loads(sys.argv[1])
o = CalibrationOptions(angle_deg=job["angle"])
out = {}
for name, path in job["stills"].items():
    img = load_image(path)
    calibrate(img, o)
    ts = []
    for _ in range(job["repeats"]):
        t = time.perf_counter()
        cal = calibrate(img, o)
        ts.append(time.perf_counter() - t)
    out[name] = {"s": ts, "f": cal.focal_length_px, "std": cal.std_px}
for name, paths in job["videos"].items():
    frames = [(k, None, load_image(p)) for k, p in enumerate(paths)]
    modes = [False] + ([True] if hasattr(video, "streamable") else [])
    for stream in modes:
        kw = {"stream": True} if stream else {}
        video.calibrate_frames(frames[:2], o, **kw)
        ts = []
        for _ in range(job["repeats"]):
            t = time.perf_counter(); res = video.calibrate_frames(frames, o, **kw)
            ts.append(time.perf_counter() - t)
        out[name + (":stream" if stream else ":single")] = {
            "s_per_frame": [x / len(frames) for x in ts],
            "f": [r.calibration.focal_length_px for r in res],
            "std": [r.calibration.std_px for r in res],
        }
print(json.dumps(out))
"""


def _frames(tmp: Path, n: int) -> tuple[dict, dict, float]:
    import cv2
    import numpy as np

    from focalgrid.calib import synthetic as sy
    from focalgrid.calib.camera import Camera
    from focalgrid.calib.design import DesignParams, design_pattern

    stills, videos, alpha = {}, {}, None
    for w, h in SIZES:
        d = design_pattern(DesignParams(camera=Camera(35 / 36 * w, w, h)))
        alpha = d.alpha_deg
        paths = []
        for k in range(n):
            cam = Camera((35 + 0.2 * k) / 36 * w, w, h)
            si = sy.render_design(
                d, camera=cam, noise=0.02, blur_px=0.5, rng=np.random.default_rng(k)
            )
            p = tmp / f"{w}x{h}_{k:03d}.png"
            cv2.imwrite(str(p), si.image)
            paths.append(str(p))
        stills[f"{w}x{h} synthetic"] = paths[0]
        videos[f"{w}x{h}"] = paths
    return stills, videos, alpha


def _run(pythonpath: str, job: dict) -> dict:
    env = {**os.environ, **THREADS, "PYTHONPATH": pythonpath}
    out = subprocess.run(
        [sys.executable, "-c", WORKER, json.dumps(job)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _med(v) -> float:
    return statistics.median(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument(
        "--still",
        action="append",
        default=[],
        help="NAME=PATH of a Blender render to time as a still (angle: the design's)",
    )
    ap.add_argument("--out", default=str(ROOT / "benchmarks"))
    args = ap.parse_args()
    base = subprocess.run(
        ["git", "merge-base", "HEAD", "main"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "before" / "focalgrid"
        old.mkdir(parents=True)
        archive = subprocess.run(
            ["git", "archive", base], cwd=ROOT, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        new_path = tmp / "after"
        new_path.mkdir()
        (new_path / "focalgrid").symlink_to(ROOT)
        stills, videos, alpha = _frames(tmp, args.frames)
        for spec in args.still:
            name, path = spec.split("=", 1)
            stills[name] = path
        job = {"angle": alpha, "stills": stills, "videos": videos}
        job["repeats"] = args.repeats
        runs: dict[str, list[dict]] = {"before": [], "after": []}
        for _ in range(args.rounds):
            runs["before"].append(_run(str(old.parent), job))
            runs["after"].append(_run(str(new_path), job))
    load = os.getloadavg()[0]
    res: dict = {"before_commit": base, "load_average_1min": load, "rows": []}
    for which, rs in runs.items():
        merged: dict = {}
        for r in rs:
            for k, v in r.items():
                key = "s" if "s" in v else "s_per_frame"
                merged.setdefault(k, {**v, key: []})[key] += v[key]
        res[which] = merged
    lines = [
        "# speed benchmark (scripts/bench_speed.py)",
        "",
        "One core (cv2.setNumThreads(1), OMP/OPENBLAS/MKL threads 1), "
        f"{os.cpu_count()} CPUs shared with other jobs, load average {load:.1f} "
        "at the end; medians "
        f"of {args.rounds} x {args.repeats} runs, before and after alternating in "
        f"one run. before = {base[:10]} (git merge-base HEAD main), after = this "
        f"tree. Python {platform.python_version()}.",
        "",
        "## One still: calibrate() time against resolution",
        "",
        "| image | before (ms) | after (ms) | f before (px) | f after (px) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in stills:
        b, a = res["before"][name], res["after"][name]
        lines.append(
            f"| {name} | {1e3 * _med(b['s']):.0f} | {1e3 * _med(a['s']):.0f} | "
            f"{b['f']:.6f} | {a['f']:.6f} |"
        )
    lines += [
        "",
        f"## Video: {args.frames} frames, lens 35 -> "
        f"{35 + 0.2 * (args.frames - 1):.1f} mm",
        "",
        "| size | single-image (ms/frame) | fps | streamed (ms/frame) | fps | "
        "max abs(f_stream - f_single) / sigma |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in videos:
        s = res["after"][name + ":single"]
        st = res["after"][name + ":stream"]
        ts, tt = _med(s["s_per_frame"]), _med(st["s_per_frame"])
        dev = max(
            abs(a - b) / sd for a, b, sd in zip(st["f"], s["f"], s["std"], strict=True)
        )
        res["rows"].append(
            {"size": name, "single_s": ts, "stream_s": tt, "max_dev_sigma": dev}
        )
        lines.append(
            f"| {name} | {1e3 * ts:.0f} | {1 / ts:.1f} | {1e3 * tt:.0f} | "
            f"{1 / tt:.1f} | {dev:.2f} |"
        )
    out = Path(args.out)
    (out / "speed.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / "speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
