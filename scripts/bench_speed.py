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
Each image is decoded once and handed to ``calibrate`` as its 8-bit array (as a
video's frames are), so the time includes the conversion to grey, not the PNG
decoding. Every time is measured twice: wall clock (time.perf_counter) and the
worker's CPU time (time.process_time); on a shared machine the wall time grows
with the load, the CPU time much less, so the two side by side show the load.

With ``--colour`` the stills are colour photos instead (a camera pipeline of
calib/synth/camera.py: lateral CA, a Bayer mosaic and its demosaic, noise; PNG
and JPEG; and the same scene as a grey image written as RGB), no videos, and the
result goes to benchmarks/colour_speed.{json,md}: "before" calibrates a colour
photo on its luma (today's colour still), "after" on green with the other
planes measured on its lines (issue 24's budget: at most 20 % slower).

Usage: .venv/bin/python scripts/bench_speed.py [--rounds N] [--frames N]
    [--still WxH=PATH ...] [--out DIR] [--colour]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import benchlib

ROOT = benchlib.ROOT
SIZES = benchlib.SIZES


def _worker():
    """The job handler of a worker process (``benchlib.serve``), the package to time
    first on ``sys.path``: a job is a still, or a video in one mode, run once; the
    answer its times and f. Two workers (before, after) are driven alternately."""
    import cv2

    cv2.setNumThreads(1)
    if os.environ.get("BENCH_AS_CLI"):
        # as the focalgrid command runs (cli.main): the allocator keeps freed memory
        from focalgrid.cli.common import keep_freed_memory

        assert keep_freed_memory()
    from focalgrid.calib import CalibrationOptions, calibrate, video

    # as a video hands frames over: the decoded 8-bit array (BGR or grey)
    img = benchlib.ImageCache()

    def handle(job: dict):
        o = CalibrationOptions(angle_deg=job["angle"])
        if "still" in job:
            im = img(job["still"])
            t, c = time.perf_counter(), time.process_time()
            cal = calibrate(im, o)
            dt, dc = time.perf_counter() - t, time.process_time() - c
            return {"s": dt, "cpu": dc, "f": cal.focal_length_px, "std": cal.std_px}
        if job["stream"] and not hasattr(video, "streamable"):
            return None
        frames = [(k, None, img(p)) for k, p in enumerate(job["frames"])]
        kw = {"stream": True} if job["stream"] else {}
        marks = []

        def done(k, r):
            marks.append(time.process_time())

        t, c = time.perf_counter(), time.process_time()
        res = video.calibrate_frames(frames, o, progress=done, **kw)
        dt, dc = time.perf_counter() - t, time.process_time() - c
        # the frames after the first (a stream's steady state): CPU per frame
        rest = (marks[-1] - marks[0]) / max(len(marks) - 1, 1)
        return {
            "s": dt / len(frames),
            "cpu": dc / len(frames),
            "cpu_rest": rest,
            "f": [r.calibration.focal_length_px for r in res],
            "std": [r.calibration.std_px for r in res],
        }

    return handle


def _new_worker(pythonpath: str, *, as_cli: bool = False) -> benchlib.Worker:
    return benchlib.Worker(
        __file__, pythonpath, env={"BENCH_AS_CLI": "1" if as_cli else None}
    )


def _frames(tmp: Path, n: int) -> tuple[dict, dict, float]:
    stills, videos, alpha = {}, {}, None
    for w, h in SIZES:
        paths, alpha = benchlib.sharp_frames(tmp, (w, h), n)
        stills[f"{w}x{h} synthetic"] = paths[0]
        videos[f"{w}x{h}"] = paths
    return stills, videos, alpha


def _colour_stills(tmp: Path) -> tuple[dict, float]:
    """Colour photos of the optimal design at 1920x1080 and 3840x2160 through a
    camera pipeline (lateral CA, an RGGB mosaic demosaiced edge-aware, 20 000 e-
    full well; PNG, and a JPEG 90 file with VNG), and the first as a grey image
    written as RGB (equal channels: the grey path)."""
    from dataclasses import replace

    import cv2
    import numpy as np

    from focalgrid.calib.camera.model import Camera
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth import (
        CameraPipeline,
        camera_image,
        design_radiance,
        jpeg_bytes,
    )

    stills, alpha = {}, None
    for w, h in SIZES[1:]:
        cam = Camera(35 / 36 * w, w, h)
        d = design_pattern(DesignParams(camera=cam))
        alpha = d.alpha_deg
        rgb = design_radiance(
            d, ca_red=0.0012, ca_blue=-0.001, roll_deg=1.0, supersample=2
        )
        for name, kw in (
            ("PNG, edge-aware", {"demosaic": "ea"}),
            ("JPEG 90, VNG", {"demosaic": "vng", "jpeg_quality": 90}),
        ):
            p = CameraPipeline(
                bayer="RGGB", full_well_e=20000.0, read_noise_e=3.0, **kw
            )
            # (a JPEG camera's still is its JPEG file: the same pixels a decode
            # of it gives, and the header that says how its chroma was stored)
            bgr = camera_image(
                rgb,
                replace(p, jpeg_quality=None),
                np.random.default_rng(0),
                pp=cam.principal_point_px,
            )
            if p.jpeg_quality is None:
                path = tmp / f"colour_{w}x{h}_{kw['demosaic']}.png"
                cv2.imwrite(str(path), bgr)
            else:
                path = tmp / f"colour_{w}x{h}_{kw['demosaic']}.jpg"
                path.write_bytes(jpeg_bytes(bgr, p))
            stills[f"{w}x{h} colour, {name}"] = str(path)
            if kw["demosaic"] == "ea":
                grey = cv2.cvtColor(
                    cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR
                )
                gp = tmp / f"grey_rgb_{w}x{h}.png"
                cv2.imwrite(str(gp), grey)
                stills[f"{w}x{h} grey written as RGB"] = str(gp)
    return stills, alpha


def _colour_table(res: dict, stills: dict) -> list[str]:
    """The colour stills' rows: CPU before (luma) and after (green and the other
    planes), their ratio, f and how far green's f is from luma's."""
    lines = [
        "## One colour still: calibrate() before (luma) and after (green first)",
        "",
        "| image | CPU before (ms) | CPU after (ms) | after / before | wall before "
        "(ms) | wall after (ms) | f before (px) | f after (px) | sigma after (px) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in stills:
        b, a = res["before"][name], res["after"][name]
        ratio = _med(a["cpu"]) / _med(b["cpu"])
        res["rows"].append(
            {
                "image": name,
                "cpu_ratio": ratio,
                "cpu_before_s": _med(b["cpu"]),
                "cpu_after_s": _med(a["cpu"]),
            }
        )
        lines.append(
            f"| {name} | {_ms(b, 'cpu')} | {_ms(a, 'cpu')} | {ratio:.3f} | {_ms(b)} | "
            f"{_ms(a)} | {b['f']:.4f} | {a['f']:.4f} | {a['std']:.4f} |"
        )
    return lines


def _med(v) -> float:
    return statistics.median(v)


def _ms(slot: dict, key: str = "s") -> str:
    return f"{1e3 * _med(slot[key]):.0f}"


def _cli_column(res: dict, lines: list[str], header: str) -> dict | None:
    """The third worker's results, if it ran, with its column added to the
    table's header (lines 2 and 3)."""
    cli = res.get("cli")
    if cli:
        lines[2] += f" {header} |"
        lines[3] += " --- |"
    return cli


def _still_table(res: dict, stills: dict) -> list[str]:
    """The stills' rows: wall and CPU time before/after, f and its change in sigma."""
    lines = [
        "## One still: calibrate() time against resolution",
        "",
        "| image | wall before (ms) | wall after (ms) | CPU before (ms) | "
        "CPU after (ms) | f before (px) | f after (px) | sigma (px) | "
        "(f after - f before) / sigma |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    cli = _cli_column(res, lines, "CPU after, as the command line (ms)")
    for name in stills:
        b, a = res["before"][name], res["after"][name]
        lines.append(
            f"| {name} | {_ms(b)} | {_ms(a)} | {_ms(b, 'cpu')} | {_ms(a, 'cpu')} | "
            f"{b['f']:.6f} | {a['f']:.6f} | {b['std']:.4f} | "
            f"{(a['f'] - b['f']) / b['std']:+.2f} |"
            + (f" {_ms(cli[name], 'cpu')} |" if cli else "")
        )
    return lines


def _video_table(res: dict, videos: dict, n_frames: int) -> list[str]:
    """The videos' rows: single-image before/after and streamed, wall and CPU."""
    lines = [
        f"## Video: {n_frames} frames, lens 35 -> {35 + 0.2 * (n_frames - 1):.1f} mm",
        "",
        "| size | single-image before (ms/frame) | single-image after (ms/frame) | "
        "CPU before / after (ms/frame) | fps | streamed (ms/frame) | "
        "streamed CPU (ms/frame) | fps | max abs(f_stream - f_single) / sigma | "
        "streamed before: CPU (ms/frame), max abs(f_stream - f_single) / sigma |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    cli = _cli_column(res, lines, "streamed as the command line: CPU (ms/frame), fps")
    for name in videos:
        b = res["before"][name + ":single"]
        s = res["after"][name + ":single"]
        st = res["after"][name + ":stream"]
        ts, tt = _med(s["s"]), _med(st["s"])
        dev = _max_dev(st, s)
        # the code before streams too (it has had streaming since issue 16 began)
        sb = res["before"].get(name + ":stream")
        before_stream = (
            "–" if sb is None else f"{_ms(sb, 'cpu')}, {_max_dev(sb, b):.2f}"
        )
        res["rows"].append(
            {
                "size": name,
                "single_before_s": _med(b["s"]),
                "single_s": ts,
                "stream_s": tt,
                "single_before_cpu_s": _med(b["cpu"]),
                "single_cpu_s": _med(s["cpu"]),
                "stream_cpu_s": _med(st["cpu"]),
                "max_dev_sigma": dev,
                "stream_before_cpu_s": None if sb is None else _med(sb["cpu"]),
                "max_dev_sigma_before": None if sb is None else _max_dev(sb, b),
            }
        )
        sc = cli[name + ":stream"] if cli else None
        if sc:
            res["rows"][-1]["stream_cli_cpu_s"] = _med(sc["cpu"])
            res["rows"][-1]["stream_cli_s"] = _med(sc["s"])
        lines.append(
            f"| {name} | {_ms(b)} | {_ms(s)} | {_ms(b, 'cpu')} / {_ms(s, 'cpu')} | "
            f"{1 / ts:.1f} | {_ms(st)} | {_ms(st, 'cpu')} | {1 / tt:.1f} | {dev:.2f} | "
            f"{before_stream} |"
            + (f" {_ms(sc, 'cpu')}, {1 / _med(sc['s']):.1f} |" if sc else "")
        )
    return lines


def _steady_table(res: dict, videos: dict) -> list[str]:
    """Streamed frames after the first (a long video's steady state: the first
    frame is a full detection): CPU per frame, median and best of the rounds."""
    sides = [w for w in ("before", "after", "cli") if w in res]
    names = {"before": "before", "after": "after", "cli": "after, as the command line"}
    head = " | ".join(f"{names[w]}: CPU median / best (ms), fps" for w in sides)
    lines = [
        "## Streamed: the frames after the first (steady state)",
        "",
        f"| size | {head} |",
        "| --- |" + " --- |" * len(sides),
    ]
    for name in videos:
        cells = []
        for w in sides:
            v = res[w].get(name + ":stream", {}).get("cpu_rest") or []
            if not v:
                cells.append("–")
                continue
            med = _med(v)
            cells.append(f"{1e3 * med:.1f} / {1e3 * min(v):.1f}, {1 / med:.1f}")
            for row in res["rows"]:
                if row["size"] == name:
                    row[f"steady_{w}_cpu_s"] = med
                    row[f"steady_{w}_best_cpu_s"] = min(v)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _max_dev(stream: dict, single: dict) -> float:
    """The largest |f_stream - f_single| / sigma_single over a video's frames."""
    return max(
        abs(a - c) / sd
        for a, c, sd in zip(stream["f"], single["f"], single["std"], strict=True)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument(
        "--rounds", type=int, default=5, help="timed runs per job and side (5)"
    )
    ap.add_argument(
        "--frames", type=int, default=8, help="frames per synthetic video (8)"
    )
    ap.add_argument(
        "--still",
        action="append",
        default=[],
        help="NAME=PATH of a Blender render to time as a still (angle: the design's)",
    )
    ap.add_argument(
        "--out",
        default=str(ROOT / "benchmarks"),
        help="folder for speed.json and speed.md (default benchmarks/)",
    )
    ap.add_argument(
        "--as-cli",
        action="store_true",
        help="also time this tree as the focalgrid command runs it (its allocator "
        "keeps freed memory: cli.common.keep_freed_memory), in a third worker",
    )
    ap.add_argument(
        "--before",
        default=None,
        help="the commit to time as 'before' (default: git merge-base HEAD main)",
    )
    ap.add_argument(
        "--colour",
        action="store_true",
        help="colour stills only (luma before, green after): colour_speed.{json,md}",
    )
    args = ap.parse_args()
    if args.rounds < 1 or args.frames < 1:
        ap.error("--rounds and --frames must be at least 1")
    for spec in args.still:
        if "=" not in spec or not Path(spec.split("=", 1)[1]).is_file():
            ap.error(f"--still wants NAME=PATH of an existing image, got {spec!r}")
    base = (
        benchlib.git("rev-parse", args.before)
        if args.before
        else benchlib.git("merge-base", "HEAD", "main")
    )
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = benchlib.export_tree(base, tmp)
        new_path = benchlib.this_tree(tmp)
        if args.colour:
            (stills, alpha), videos = _colour_stills(tmp), {}
        else:
            stills, videos, alpha = _frames(tmp, args.frames)
        for spec in args.still:
            name, path = spec.split("=", 1)
            stills[name] = path
        jobs = {name: {"still": p} for name, p in stills.items()}
        for name, paths in videos.items():
            jobs[name + ":single"] = {"frames": paths, "stream": False}
            jobs[name + ":stream"] = {"frames": paths, "stream": True}
        workers = {"before": _new_worker(str(old)), "after": _new_worker(str(new_path))}
        if args.as_cli:
            workers["cli"] = _new_worker(str(new_path), as_cli=True)
        res: dict = {"before_commit": base, "rows": []}
        for which in workers:
            res[which] = {}
        try:
            for w in workers.values():  # warm-up: imports, image cache
                for job in jobs.values():
                    w({**job, "angle": alpha})
            # rounds; in each, every job once on each side, the order alternating
            for r in range(args.rounds):
                print(f"round {r + 1}/{args.rounds}", file=sys.stderr, flush=True)
                for name, job in jobs.items():
                    order = (
                        list(workers)[r % len(workers) :]
                        + list(workers)[: r % len(workers)]
                    )
                    for which in order:
                        ans = workers[which]({**job, "angle": alpha})
                        if ans is None:
                            continue
                        slot = res[which].setdefault(
                            name, {**ans, "s": [], "cpu": [], "cpu_rest": []}
                        )
                        for key in ("s", "cpu", "cpu_rest"):
                            if key in ans:
                                slot[key].append(ans[key])
        finally:
            for w in workers.values():
                w.close()
    load = os.getloadavg()[0]
    res["load_average_1min"] = load
    how_before = (
        f"--before {args.before}" if args.before else "git merge-base HEAD main"
    )
    lines = [
        "# speed benchmark (scripts/bench_speed.py)",
        "",
        "One core (cv2.setNumThreads(1), OMP/OPENBLAS/MKL threads 1), "
        f"{os.cpu_count()} CPUs shared with other jobs, load average {load:.1f} "
        "at the end; medians "
        f"of {args.rounds} runs, before and after alternating job by job (a "
        "worker process each, the order rotated every round) in one run. "
        f"before = {base[:10]} ({how_before}), after = this "
        f"tree. Python {platform.python_version()}. Wall = time.perf_counter, "
        "CPU = the worker's time.process_time: on the shared machine the wall time "
        "grows with the load, the CPU time much less."
        + (
            " 'As the command line': this tree in a third worker that first "
            "calls cli.common.keep_freed_memory(), as every focalgrid command does "
            "(glibc keeps freed memory for reuse; the other two workers run with "
            "the allocator's defaults, as calib does inside any host)."
            if args.as_cli
            else ""
        ),
        "",
    ]
    if args.colour:
        lines[0] = "# colour still speed (scripts/bench_speed.py --colour)"
        lines += _colour_table(res, stills)
    else:
        lines += [
            *_still_table(res, stills),
            "",
            *_video_table(res, videos, args.frames),
            "",
            *_steady_table(res, videos),
        ]
    out = Path(args.out)
    stem = "colour_speed" if args.colour else "speed"
    (out / f"{stem}.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    if benchlib.is_worker():
        benchlib.serve(_worker)
    else:
        main()
