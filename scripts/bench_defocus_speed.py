"""Benchmark (not a test): what the defocus correction (calib/grid/defocus.py) costs and
what it gives, before and after a change, side by side in one run; writes
benchmarks/defocus_speed.{json,md}.

"before" is the code at ``--before`` (a git ref, exported with ``git archive``),
"after" this tree; each runs in a worker process of its own (single thread:
cv2.setNumThreads(1), OMP/OPENBLAS/MKL threads 1), and the two are driven
alternately, the order swapped every round, so the shared machine's load hits
both alike.

Cost: the sharp synthetic stills of scripts/bench_speed.py (the optimal design,
noise 0.02, blur 0.5 px, 35 mm on a 36 mm sensor) at 960x540, 1920x1080 and
3840x2160, calibrated with ``defocus_correction`` off and on in turn: the time
added is the difference of the medians (wall clock and CPU); and the same for a
streamed video of ``--frames`` frames (``calibrate_frames(stream=True)``).

Results: f with the correction on, before and after, on the Cycles depth-of-field
renders of scripts/bench_dof.py (``--dof-work``, when they are on disk), on the
synthetic aperture model of scripts/bench_defocus.py (21 and 31 lines, 1920x1080,
``--f-numbers``, ``--seeds``) and on the sharp stills (which must not move).

Usage: .venv/bin/python scripts/bench_defocus_speed.py --before REF [--rounds N]
    [--frames N] [--seeds N] [--f-numbers LIST] [--dof-work DIR] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import benchlib
import numpy as np

ROOT = benchlib.ROOT
SIZES = benchlib.SIZES


def _worker():
    """The job handler of a worker process (``benchlib.serve``): a still or a
    streamed video, calibrated once with the correction as asked (or, with
    ``reps``, the correction's own time on the still's detection)."""
    import cv2

    cv2.setNumThreads(1)
    from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate, video

    load = benchlib.ImageCache()

    def handle(job: dict):
        pp = tuple(job["pp"]) if job.get("pp") else None
        o = CalibrationOptions(
            angle_deg=job["angle"],
            principal_point=pp,
            detection=DetectionOptions(defocus_correction=job["on"]),
        )
        t0, c0 = time.perf_counter(), time.process_time()
        if "reps" in job:  # the correction's own time, on the detection
            from focalgrid.calib.core import load_image
            from focalgrid.calib.grid import correct_detection, detect_grid_lines

            grey = load_image(load(job["image"]))
            det = detect_grid_lines(grey)
            ts = []
            for _ in range(job["reps"]):
                t = time.perf_counter()
                correct_detection(grey, det)
                ts.append(time.perf_counter() - t)
            return {"min": min(ts), "median": sorted(ts)[len(ts) // 2]}
        if "frames" in job:
            frames = [(k, None, load(p)) for k, p in enumerate(job["frames"])]
            res = video.calibrate_frames(frames, o, stream=True)
            f = [r.calibration.focal_length_px for r in res]
            n = len(frames)
        else:
            try:
                f, n = calibrate(load(job["image"]), o).focal_length_px, 1
            except Exception as exc:  # a failed detection is a result too
                f, n = repr(exc), 1
        s, c = time.perf_counter() - t0, time.process_time() - c0
        return {"s": s / n, "cpu": c / n, "f": f}

    return handle


def _sharp(tmp: Path, frames: int) -> tuple[dict, dict]:
    """The sharp stills and the 1920x1080 video (PNG paths), as bench_speed's."""
    stills, video = {}, {}
    for w, h in SIZES:
        n = frames if (w, h) == (1920, 1080) else 1
        paths, alpha = benchlib.sharp_frames(tmp, (w, h), n, prefix="sharp_")
        stills[f"{w}x{h} sharp"] = {"image": paths[0], "angle": alpha}
        if len(paths) > 1:
            video = {"frames": paths, "angle": alpha}
    return stills, video


def _dof(work: Path) -> dict:
    """The Cycles renders of bench_dof.py found in ``work``."""
    out = {}
    for res in sorted(work.glob("*/result.json")):
        r = json.loads(res.read_text())
        out[f"Cycles {res.parent.name}"] = {
            "image": r["render"],
            "angle": r["alpha_deg"],
            "pp": list(r["principal_point_px"]),
            "truth": r["true_focal_length_px"],
        }
    return out


def _model(tmp: Path, f_numbers, seeds: int) -> dict:
    """The synthetic aperture model's images (bench_defocus.py's), as .npy."""
    from focalgrid.calib.camera.model import blender_intrinsics
    from focalgrid.calib.pattern import (
        DesignParams,
        OpticsParams,
        design_pattern,
        optics_report,
    )
    from focalgrid.calib.synth import path_traced, render_design_defocus

    cam = blender_intrinsics(35.0, 36.0, 1920, 1080).camera()
    out = {}
    for lines in (None, 31):
        d = design_pattern(
            DesignParams(
                camera=cam,
                lens_mm=35.0,
                sensor_width_mm=36.0,
                lines_per_family=lines,
                stroke_width_px=4.0,
            )
        )
        n_lines = d.lines_per_family
        for n in f_numbers:
            mean, second = render_design_defocus(
                d, optics_report(d, OpticsParams(f_number=n))
            )
            for seed in range(seeds):
                rng = np.random.default_rng([int(n * 10), n_lines, seed])
                path = tmp / f"model_{n_lines}_{n:g}_{seed}.npy"
                np.save(path, path_traced(mean, second, samples=64, rng=rng))
                out[f"model {n_lines} lines f/{n:g} seed {seed}"] = {
                    "image": str(path),
                    "angle": d.alpha_deg,
                    "pp": list(d.camera.principal_point_px),
                    "truth": d.camera.focal_length_px,
                }
            print(f"model {n_lines} lines f/{n:g}: rendered", file=sys.stderr)
    return out


def _timed(workers: dict, jobs: dict, rounds: int) -> dict:
    """Every cost job with the correction off and on, on both sides, ``rounds``
    times (the first round a warm-up, not kept)."""
    out = {w: {name: {"off": [], "on": []} for name in jobs} for w in workers}
    for r in range(rounds + 1):
        for name, job in jobs.items():
            sides = list(workers) if r % 2 == 0 else list(workers)[::-1]
            for side in sides:
                for on in (False, True) if r % 2 == 0 else (True, False):
                    ans = workers[side]({**job, "on": on})
                    if r:
                        out[side][name]["on" if on else "off"].append(ans)
        print(f"round {r}/{rounds}", file=sys.stderr)
    return out


def _results(workers: dict, job: dict) -> dict:
    """f with the correction on both sides, and without it (after)."""
    out = {side: w({**job, "on": True})["f"] for side, w in workers.items()}
    off = workers["after"]({**job, "on": False})["f"]
    return {**out, "off": off, "truth": job["truth"]}


def _cost(samples: dict) -> dict:
    """Medians of the times off and on, and of the differences on − off paired
    round by round (the two ran back to back, so the load changes cancel)."""
    on, off = samples["on"], samples["off"]

    def med(key, runs):
        return 1e3 * statistics.median(a[key] for a in runs)

    def added(key):
        return 1e3 * statistics.median(
            a[key] - b[key] for a, b in zip(on, off, strict=True)
        )

    return {
        "off_ms": med("s", off),
        "on_ms": med("s", on),
        "added_ms": added("s"),
        "added_cpu_ms": added("cpu"),
        "f_on": on[0]["f"],
        "f_off": off[0]["f"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="main", help="git ref of the 'before' code")
    ap.add_argument("--rounds", type=int, default=5, help="timed rounds per job")
    ap.add_argument("--frames", type=int, default=8, help="streamed video frames")
    ap.add_argument("--seeds", type=int, default=2, help="model seeds per f-number")
    ap.add_argument(
        "--f-numbers", default="1.4,2,2.8,4,5.6,8,11,16", help="model f-numbers"
    )
    ap.add_argument(
        "--dof-work", default="/tmp/focalgrid-bench-dof", help="bench_dof renders"
    )
    ap.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "defocus_speed.json"
    )
    args = ap.parse_args()
    t_start = time.perf_counter()
    before = benchlib.git("rev-parse", args.before)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        after = benchlib.this_tree(tmp)
        stills, video = _sharp(tmp, args.frames)
        cost_jobs = {**stills, "1920x1080 streamed video": video}
        result_jobs = {
            **_dof(Path(args.dof_work)),
            **_model(tmp, [float(v) for v in args.f_numbers.split(",")], args.seeds),
        }
        workers = {
            "before": benchlib.Worker(__file__, benchlib.export_tree(before, tmp)),
            "after": benchlib.Worker(__file__, after),
        }
        try:
            timed = _timed(workers, cost_jobs, args.rounds)
            own = {
                name: {
                    side: w({**job, "on": True, "reps": 20})
                    for side, w in workers.items()
                }
                for name, job in stills.items()
            }
            results = {
                name: _results(workers, job) for name, job in result_jobs.items()
            }
        finally:
            for w in workers.values():
                w.close()
    report = {
        "before_commit": before,
        "rounds": args.rounds,
        "frames": args.frames,
        "load_average_1min": os.getloadavg()[0],
        "cost": {
            side: {name: _cost(v) for name, v in timed[side].items()} for side in timed
        },
        "correct_detection": own,
        "results": results,
        "seconds": time.perf_counter() - t_start,
    }
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    args.out.with_suffix(".md").write_text(_markdown(report))
    print(args.out.with_suffix(".md").read_text())


def _rel(f, truth: float) -> str:
    return f"{100 * (f / truth - 1):+.4f} %" if isinstance(f, float) else "failed"


def _markdown(rep: dict) -> str:
    b, a = rep["cost"]["before"], rep["cost"]["after"]
    lines = [
        "# The defocus correction's cost (scripts/bench_defocus_speed.py)",
        "",
        f"before = {rep['before_commit'][:10]}, after = this tree; one core "
        "(cv2.setNumThreads(1), OMP/OPENBLAS/MKL 1), two worker processes driven "
        f"alternately; medians of {rep['rounds']} rounds, each image calibrated "
        "with the correction off and on in turn (added: the median of those "
        "pairs' differences). Load average "
        f"{rep['load_average_1min']:.1f} at the end (2 CPUs shared with other "
        f"jobs). {rep['seconds']:.0f} s in all.",
        "",
        "## Cost on sharp images (the correction skipped): calibrate() ms",
        "",
        "| image | off | on, before | added before | on, after | added after | "
        "added CPU before / after | f on = f off (after) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in b:
        x, y = b[name], a[name]
        lines.append(
            f"| {name} | {y['off_ms']:.1f} | {x['on_ms']:.1f} | "
            f"{x['added_ms']:+.1f} | {y['on_ms']:.1f} | {y['added_ms']:+.1f} | "
            f"{x['added_cpu_ms']:+.1f} / {y['added_cpu_ms']:+.1f} | "
            f"{'yes' if y['f_on'] == y['f_off'] else 'NO'} |"
        )
    lines += [
        "",
        "`correct_detection` alone on the same sharp images' detections (20 "
        "calls in a row, ms): before min / median → after min / median: "
        + "; ".join(
            f"{name}: {1e3 * c['before']['min']:.1f} / "
            f"{1e3 * c['before']['median']:.1f} → {1e3 * c['after']['min']:.1f} / "
            f"{1e3 * c['after']['median']:.1f}"
            for name, c in rep["correct_detection"].items()
        )
        + ".",
    ]
    v = a["1920x1080 streamed video"]
    lines += [
        "",
        f"Streamed 1920x1080 video ({rep['frames']} frames, ms per frame): "
        f"{1e3 / v['off_ms']:.1f} fps without the correction, "
        f"{1e3 / b['1920x1080 streamed video']['on_ms']:.1f} fps with it before, "
        f"{1e3 / v['on_ms']:.1f} fps with it after.",
        "",
        "## Results on blurred images: f error with the correction, before / after",
        "",
        "| image | without the correction | with, before | with, after | same |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, r in rep["results"].items():
        t = r["truth"]
        lines.append(
            f"| {name} | {_rel(r['off'], t)} | {_rel(r['before'], t)} | "
            f"{_rel(r['after'], t)} | {'yes' if r['before'] == r['after'] else 'NO'} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if benchlib.is_worker():
        benchlib.serve(_worker)
    else:
        main()
