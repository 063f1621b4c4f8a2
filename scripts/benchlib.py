"""What the benchmark scripts share (``scripts/bench_*.py``, ``real_photos.py``),
one copy of each: they import it as ``benchlib`` (run as ``python scripts/X.py``,
the scripts' folder is on ``sys.path``; the tests have it on pytest's
``pythonpath``).

- Timing in this process: :func:`time_median`, :func:`time_alternately` (wall
  clock and CPU time, medians).
- Before and after in worker processes: :func:`export_tree` (the code at a git
  ref) and :func:`this_tree` (this one) as import paths, :class:`Worker` (a
  single-threaded process running a script's job handler, one JSON line per job
  and answer) and :func:`serve` (the worker's side).
- The synthetic stills and videos the speed benchmarks time
  (:func:`sharp_frames`).
- OpenCV's one-view calibration under focalgrid's assumptions
  (:func:`opencv_one_view`), the baseline the benchmarks and tests compare with.
- A report run, written and shown (:func:`run_and_report`).

What the product already has is the product's, not a copy here: the Wilson
interval is ``focalgrid.study.stats.wilson``, a board's object points
``focalgrid.calib.checkerboard.board.board_points``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

#: The environment of a single-threaded worker (besides cv2.setNumThreads(1)).
SINGLE_THREAD = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
#: The argument that makes a benchmark script a worker (:func:`serve`).
SERVE = "--serve"
#: The frame sizes of the speed benchmarks.
SIZES = ((960, 540), (1920, 1080), (3840, 2160))


# --- timing in this process ---


def time_median(fn: Callable[[], object], repeats: int) -> tuple[float, float, object]:
    """Median wall and CPU seconds of ``repeats`` calls of ``fn`` after one
    warm-up call; and the last call's result."""
    out = fn()  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), out


def time_alternately(fns, repeats: int) -> list[tuple[float, float, object]]:
    """Median wall and CPU seconds of each function, timed in rounds (one call of
    each per round, after one warm-up call each), so that a change of the
    machine's load hits them alike; and each one's last result."""
    outs = [fn() for fn in fns]
    wall = [[] for _ in fns]
    cpu = [[] for _ in fns]
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0, c0 = time.perf_counter(), time.process_time()
            outs[k] = fn()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return [
        (statistics.median(w), statistics.median(c), o)
        for w, c, o in zip(wall, cpu, outs, strict=True)
    ]


# --- before and after, in worker processes ---


def git(*args: str) -> str:
    """``git ARGS`` in the repository; its output, stripped."""
    return subprocess.run(
        ["git", *args], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def export_tree(ref: str, tmp: Path) -> Path:
    """The code at ``ref`` (``git archive``) as ``tmp/before/focalgrid``; the
    folder to put on ``PYTHONPATH`` to import it."""
    pkg = tmp / "before" / "focalgrid"
    pkg.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "archive", ref], cwd=ROOT, capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(pkg)], input=archive, check=True)
    return pkg.parent


def this_tree(tmp: Path) -> Path:
    """This tree as ``tmp/after/focalgrid`` (a link); the folder to put on
    ``PYTHONPATH`` to import it."""
    after = tmp / "after"
    after.mkdir()
    (after / "focalgrid").symlink_to(ROOT)
    return after


class Worker:
    """A process running ``script``'s job handler (``python SCRIPT --serve``, see
    :func:`serve`) with ``pythonpath`` as ``PYTHONPATH`` (the tree it imports
    ``focalgrid`` from) and single-threaded; called with a job, it answers.

    Args:
        script (str | Path): the benchmark script.
        pythonpath (str | Path): :func:`export_tree`'s or :func:`this_tree`'s.
        env (dict[str, str | None] | None): more environment (None: unset it).
    """

    def __init__(
        self,
        script: str | Path,
        pythonpath: str | Path,
        env: dict[str, str | None] | None = None,
    ):
        full = {**os.environ, **SINGLE_THREAD, "PYTHONPATH": str(pythonpath)}
        for key, value in (env or {}).items():
            if value is None:
                full.pop(key, None)
            else:
                full[key] = value
        self.p = subprocess.Popen(
            [sys.executable, str(script), SERVE],
            env=full,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def __call__(self, job: dict):
        """Send one job, wait for its answer (JSON both ways)."""
        self.p.stdin.write(json.dumps(job) + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        """End the worker (its input closed) and wait for it."""
        self.p.stdin.close()
        self.p.wait()


def serve(make_handler: Callable[[], Callable[[dict], object]]) -> None:
    """The worker's side: ``make_handler()`` once (imports, thread settings), then
    one job per line of stdin, answered with one line of JSON on stdout."""
    handle = make_handler()
    for line in sys.stdin:
        print(json.dumps(handle(json.loads(line))), flush=True)


def is_worker(argv: list[str] | None = None) -> bool:
    """Whether this process was started by :class:`Worker`."""
    return (sys.argv[1:] if argv is None else argv) == [SERVE]


class ImageCache:
    """Images read once (8-bit as stored, or ``.npy`` arrays), by path: the
    workers time the calibration of decoded frames, not their decoding."""

    def __init__(self):
        self.images: dict[str, np.ndarray] = {}

    def __call__(self, path: str) -> np.ndarray:
        if path not in self.images:
            import cv2

            self.images[path] = (
                np.load(path)
                if path.endswith(".npy")
                else cv2.imread(path, cv2.IMREAD_UNCHANGED)
            )
        return self.images[path]


def write_report(out: Path, report: dict, md: list[str]) -> None:
    """A benchmark's report: ``out`` (JSON, numpy numbers as floats) and the same
    name ending ``.md`` (the markdown lines), the markdown also printed."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, default=float) + "\n")
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


def run_and_report(args, run: Callable, write_outputs: Callable) -> int:
    """``write_outputs(run(args), args.out)``, then the Markdown it wrote beside
    ``args.out`` (``.md``) printed; exit status 0."""
    report = run(args)
    write_outputs(report, args.out)
    print(args.out.with_suffix(".md").read_text())
    return 0


# --- the synthetic frames ---


def sharp_frames(
    folder: Path, size: tuple[int, int], frames: int, *, prefix: str = ""
) -> tuple[list[str], float]:
    """A video of the optimal design as the speed benchmarks time it: 35 mm on a
    36 mm sensor, the lens ramping by 0.2 mm a frame, noise 0.02, blur 0.5 px,
    frame k drawn with ``default_rng(k)``; written as PNGs into ``folder``.

    Returns:
        tuple[list[str], float]: the frames' paths (the first is the still) and
        the design's angle between the families (degrees).
    """
    import cv2

    from focalgrid.calib.camera.model import Camera
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth import synthetic as sy

    w, h = size
    d = design_pattern(DesignParams(camera=Camera(35 / 36 * w, w, h)))
    paths = []
    for k in range(frames):
        cam = Camera((35 + 0.2 * k) / 36 * w, w, h)
        im = sy.render_design(
            d, camera=cam, noise=0.02, blur_px=0.5, rng=np.random.default_rng(k)
        ).image
        paths.append(str(folder / f"{prefix}{w}x{h}_{k:03d}.png"))
        cv2.imwrite(paths[-1], im)
    return paths, d.alpha_deg


# --- OpenCV's one-view baseline ---


def opencv_one_view(
    object_points: np.ndarray,
    corners: np.ndarray,
    image_size: tuple[int, int],
    initial_focal_px: float,
    principal_point: tuple[float, float],
    dist: np.ndarray | None = None,
    *,
    with_std: bool = False,
) -> tuple[float, float | None, float]:
    """OpenCV's focal length from one view under focalgrid's assumptions:
    ``calibrateCamera`` with the principal point, the aspect ratio and the
    distortion (``dist``, zero by default: k1, k2, k3 and the tangential terms)
    held fixed, f started from ``initial_focal_px``; ``calibrateCameraExtended``
    with ``with_std`` (the same f, and its standard deviation).

    Returns:
        tuple[float, float | None, float]: f (px), OpenCV's standard deviation of
        f with ``with_std`` (its fy's; fx is tied to it), and the reprojection
        RMS (px).
    """
    import cv2

    f0 = float(initial_focal_px)
    K = np.array(
        [[f0, 0.0, principal_point[0]], [0.0, f0, principal_point[1]], [0, 0, 1.0]]
    )
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
        | cv2.CALIB_FIX_TANGENT_DIST
    )
    run = cv2.calibrateCameraExtended if with_std else cv2.calibrateCamera
    out = run(
        [object_points],
        [corners],
        tuple(image_size),
        K,
        np.zeros(5) if dist is None else dist,
        flags=flags,
    )
    std = float(np.ravel(out[5])[1]) if with_std else None
    return float(out[1][0, 0]), std, float(out[0])
