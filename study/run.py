"""The verification study: focalgrid's claim measured on Cycles renders.

Stages (``--stages``, all by default):

``lens``
    the lens sweep: 18-135 mm on a 36 mm sensor at 1920×1080, plus a 4:3 frame, a
    portrait frame and a lens-shifted camera; each rendered clean and calibrated
    by :func:`addon.verify.run_verification`. Also measures the render's own
    sampling noise (two Cycles seeds of one configuration).
``noise``
    the Monte Carlo on one clean render (35 mm, the first frame): Gaussian noise,
    blur, JPEG and a backlight gradient, seeded; RMS error, mean predicted σ and
    the coverage of the 95 % interval per condition. The OpenCV baseline (a
    chessboard of the plate's width, rendered with the same camera at its own best
    tilt, found in a small pre-study) is degraded with the *same* random draws and
    timed side by side, trial by trial.
``claim``
    the paper's claim: the optimal grid (α*, β*) against the square grid (90°, its
    own optimal β), same camera, distance, lines per family, stroke width, margin
    and noise; measured std ratio against the predicted 0.884.
``beta``
    the pose: the optimal grid rendered at several β (same distance and N); the
    measured error curve and its minimum against β* = 49.1°.

Renders are cached under ``<out>/cache/<hash of the configuration>/`` and each
Monte Carlo condition's trials under ``<out>/cache/mc-<hash>.json``, so an
interrupted study resumes where it stopped. Outputs: ``<out>/report.md``,
``<out>/report.json`` and the figures ``<out>/fig_*.png``.

Run it as::

    .venv/bin/focalgrid study [--quick]             # the CLI (a subprocess)
    blender -b -P addon/study.py -- [--quick]       # a Blender binary
    .venv/bin/python addon/study.py [--quick]       # the bpy module

Only the standard library is imported at module level, so the file runs as a
script; :func:`_script_main` loads the ``focalgrid`` package first.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from ..calib.fileio import read_json, write_json_atomic

#: Bump to invalidate every cached render and Monte Carlo result.
CACHE_VERSION = 1

#: The goals of the issue.
GOAL_LENS_ERROR_PCT = 0.05
GOAL_COVERAGE = (0.90, 0.98)
GOAL_RMS_OVER_SIGMA = 0.25
GOAL_PREDICTED_STD_RATIO = 0.8843
GOAL_OPENCV_RMS_RATIO = 0.5
GOAL_OPENCV_TIME_RATIO = 0.2

STAGES = ("lens", "noise", "claim", "beta")


# --- configuration ---


@dataclass(frozen=True)
class CameraSpec:
    """One camera of the lens sweep (a Blender camera and render size)."""

    label: str
    lens_mm: float
    resolution: tuple[int, int]
    sensor_width_mm: float = 36.0
    shift_x: float = 0.0
    shift_y: float = 0.0


@dataclass(frozen=True)
class StudyConfig:
    """What the study runs.

    Args:
        out_dir (Path): outputs (report, figures) and ``cache/``.
        quick (bool): the smoke-test sizes.
        stages (tuple[str, ...]): which stages to run.
        cameras (tuple[CameraSpec, ...]): the lens sweep; the first one is the
            camera of the noise, claim and β stages.
        samples (int): Cycles samples per render.
        trials (int): Monte Carlo trials per noise condition.
        claim_trials (int): trials per pattern in the claim stage.
        beta_trials (int): trials per β.
        betas_deg (tuple[float, ...]): the β sweep.
        tilts_deg (tuple[float, ...]): chessboard tilts of the OpenCV pre-study.
        tilt_trials (int): trials per tilt in the pre-study.
        claim_noise (float): the sensor noise of the claim and β stages.
        render_seeds (int): renders of the noise study's camera, with Cycles seeds
            0, 1, ...; trial k degrades render k mod render_seeds, so that the
            renders' own sampling noise (as large as 1 % sensor noise near the
            strokes) varies between trials as it does between real images.
        lens_seeds (int): Cycles seeds per lens-sweep camera (the table's row is
            seed 0; the others give the coverage of the interval on clean renders,
            where one render's sampling noise is the whole error).
        seed (int): the Monte Carlo seed.
        opencv (bool): run the OpenCV baseline in the noise stage.
        cache (Path | None): the cache folder. Defaults to ``out_dir / "cache"``.
    """

    out_dir: Path
    quick: bool = False
    stages: tuple[str, ...] = STAGES
    cameras: tuple[CameraSpec, ...] = ()
    samples: int = 64
    trials: int = 100
    claim_trials: int = 200
    beta_trials: int = 100
    betas_deg: tuple[float, ...] = (37.0, 43.0, 49.1066053, 55.0, 61.0)
    tilts_deg: tuple[float, ...] = (35.0, 45.0, 55.0, 65.0)
    tilt_trials: int = 30
    claim_noise: float = 0.02
    render_seeds: int = 10
    lens_seeds: int = 4
    seed: int = 2026
    opencv: bool = True
    cache: Path | None = None

    @property
    def cache_dir(self) -> Path:
        """Where renders and Monte Carlo trials are cached (``<out>/cache`` unless
        ``cache`` is given)."""
        return Path(self.cache) if self.cache is not None else self.out_dir / "cache"


def full_cameras() -> tuple[CameraSpec, ...]:
    """The full lens sweep (35 mm first: it is the noise study's camera)."""
    hd = (1920, 1080)
    cams = [CameraSpec(f"{lens:g} mm", lens, hd) for lens in (35, 18, 24, 50, 85, 135)]
    cams += [
        CameraSpec("35 mm, 4:3 (1440×1080)", 35.0, (1440, 1080)),
        CameraSpec("35 mm, portrait (1080×1920)", 35.0, (1080, 1920)),
        CameraSpec("35 mm, shift (0.1, 0.05)", 35.0, hd, shift_x=0.1, shift_y=0.05),
    ]
    return tuple(cams)


def quick_cameras() -> tuple[CameraSpec, ...]:
    """The smoke test's two lenses on a small frame."""
    return (
        CameraSpec("35 mm", 35.0, (640, 360)),
        CameraSpec("85 mm", 85.0, (640, 360)),
    )


def make_config(
    out_dir: str | Path, *, quick: bool = False, **overrides: Any
) -> StudyConfig:
    """The full or quick configuration, with ``overrides`` (StudyConfig fields)."""
    if quick:
        cfg = StudyConfig(
            out_dir=Path(out_dir),
            quick=True,
            cameras=quick_cameras(),
            samples=16,
            trials=8,
            claim_trials=8,
            beta_trials=6,
            betas_deg=(40.0, 49.1066053, 58.0),
            tilts_deg=(40.0, 50.0),
            tilt_trials=3,
            render_seeds=2,
            lens_seeds=2,
        )
    else:
        cfg = StudyConfig(out_dir=Path(out_dir), cameras=full_cameras())
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


def noise_conditions(quick: bool) -> list:
    """The noise study's conditions (:class:`calib.degrade.Degradation`).

    Blur, JPEG and the gradient are deterministic by themselves, so each comes
    with 1 % sensor noise (the trials' randomness); the gradient's direction is
    random per trial.
    """
    from ..calib.degrade import Degradation as D

    if quick:
        return [
            D(noise_frac=0.02),
            D(blur_px=1.0, noise_frac=0.01),
            D(jpeg_quality=75, noise_frac=0.01),
            D(gradient_frac=0.3, noise_frac=0.01),
        ]
    return [
        D(noise_frac=0.01),
        D(noise_frac=0.02),
        D(noise_frac=0.03),
        D(noise_frac=0.05),
        D(blur_px=0.5, noise_frac=0.01),
        D(blur_px=1.0, noise_frac=0.01),
        D(blur_px=2.0, noise_frac=0.01),
        D(jpeg_quality=95, noise_frac=0.01),
        D(jpeg_quality=80, noise_frac=0.01),
        D(jpeg_quality=60, noise_frac=0.01),
        D(gradient_frac=0.3, noise_frac=0.01),
    ]


# --- small helpers ---


def config_key(spec: dict) -> str:
    """A short hash of a JSON-able configuration."""
    text = json.dumps({"v": CACHE_VERSION, **spec}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


@functools.cache
def calibrator_fingerprint() -> str:
    """A hash of the calibrator's source (the modules of ``calib/`` but the
    degradations, plots, CLI, overlay drawing, synthetic data, camera-file readers
    and lens calibration), part of the
    key of cached calibrations: a changed calibrator recalibrates, a changed
    renderer does not re-render (bump :data:`CACHE_VERSION` for that).

    Computed once per process (first called when the calibrator is imported), so
    that it describes the code this process runs even if the files change later.
    """
    # not the calibrator: degradations, figures, the CLI, the overlay drawing,
    # the synthetic-data generators of tests and benchmarks, the camera-file
    # readers and the multi-view lens calibration (not used by the study)
    EXCLUDED = (
        "degrade.py",
        "plots.py",
        "cli.py",
        "overlay.py",
        "synthetic.py",
        "intrinsics_io.py",
        "lens.py",
    )
    root = Path(__file__).resolve().parents[1] / "calib"
    h = hashlib.sha1()
    for p in sorted(root.glob("*.py")):
        if p.name not in EXCLUDED:
            h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()[:12]


def _write_json(path: Path, data: Any) -> None:
    write_json_atomic(path, data, indent=2, trailing_newline=False)


@contextlib.contextmanager
def _quiet_stdout(enabled: bool = True):
    """Silence Blender's render log (C-level stdout) meanwhile."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    fd = sys.stdout.fileno()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=True, dynamic_ncols=True)


def _git_commit() -> str | None:
    """The checkout's short commit, marked when ``calib/`` has uncommitted
    changes (None outside a git checkout)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "calib"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", ""
    if commit and dirty:
        commit += " (calib/ with uncommitted changes)"
    return commit or None


def machine_info() -> dict:
    """Where and with what the study ran."""
    import cv2
    import numpy as np

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import bpy

        blender = bpy.app.version_string
    except ImportError:  # pragma: no cover
        blender = None
    try:
        n_cpu = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        n_cpu = os.cpu_count()
    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "git_commit": _git_commit(),
        "calibrator_fingerprint": calibrator_fingerprint(),
        "host": platform.node(),
        "cpu": cpu,
        "cpus_available": n_cpu,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "blender": blender,
        "opencv": cv2.__version__,
        "numpy": np.__version__,
    }


def _stats(errors, sigmas, inside) -> dict:
    """Summary of a set of trials (errors in px against the truth)."""
    import numpy as np

    e = np.asarray(errors, dtype=float)
    n = len(e)
    if n == 0:
        return {"n": 0}
    out = {
        "n": n,
        "bias_px": float(e.mean()),
        "std_px": float(e.std(ddof=1)) if n > 1 else 0.0,
        "rms_px": float(np.sqrt(np.mean(e**2))),
    }
    if sigmas is not None and len(sigmas):
        s = np.asarray(sigmas, dtype=float)
        out["mean_sigma_px"] = float(s.mean())
        out["rms_over_sigma"] = out["rms_px"] / float(s.mean())
    if inside is not None and len(inside):
        k = int(np.sum(inside))
        out["coverage"] = k / n
        out["coverage_ci95"] = list(_wilson(k, n))
    return out


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


# --- the calibrator ---


def _calibrate_fn():
    from ..addon import verify

    calibrator_fingerprint()  # of the code about to be imported
    calibrate, _overlay, missing = verify.calibrator_status()
    if calibrate is None:
        raise verify._calibrator_error()(missing)
    return calibrate


def focalgrid_trial(calibrate, image, *, alpha_deg: float, principal_point) -> dict:
    """One focalgrid calibration of an image array, timed.

    Returns:
        dict: ``ok``, ``f`` (px), ``std`` (px), ``lo``, ``hi``, ``seconds``, and
        ``error`` (the message) when the calibrator failed.
    """
    from ..calib.errors import FocalgridError

    t0 = time.perf_counter()
    try:
        cal = calibrate(
            image,
            angle_deg=float(alpha_deg),
            principal_point=tuple(principal_point),
            target="grid",
            confidence=0.95,
        )
    except FocalgridError as exc:
        return {"ok": False, "seconds": time.perf_counter() - t0, "error": str(exc)}
    dt = time.perf_counter() - t0
    lo, hi = (float(v) for v in cal.ci95_px)
    rec = {
        "ok": True,
        "f": float(cal.focal_length_px),
        "std": float(cal.std_px),
        "lo": lo,
        "hi": hi,
        "seconds": dt,
    }
    d = cal.to_dict() if hasattr(cal, "to_dict") else {}
    for key in ("kappa_method", "kappa", "epsilon_px", "n_lines"):
        if key in d:
            rec[key] = d[key]
    return rec


# --- renders (cached) ---


def _camera_verify_params(cam: CameraSpec, cfg: StudyConfig, out_dir: Path, seed=0):
    from ..addon.verify import VerifyParams

    return VerifyParams(
        lens_mm=cam.lens_mm,
        sensor_width_mm=cam.sensor_width_mm,
        resolution=tuple(cam.resolution),
        shift_x=cam.shift_x,
        shift_y=cam.shift_y,
        samples=cfg.samples,
        out_dir=out_dir,
        seed=seed,
    )


def render_grid(
    cfg: StudyConfig,
    cam: CameraSpec,
    *,
    alpha_deg: float | None = None,
    beta_deg: float | None = None,
    lines_per_family: int | None = None,
    distance_mm: float | None = None,
    seed: int = 0,
    tilt_deg: float | None = None,
) -> dict:
    """Render (or find in the cache) the focalgrid rig for one camera and pattern.

    With ``tilt_deg`` the pattern designed for (α, β, N, distance) is kept as it
    is (the same plate, strokes and distance) and only turned about its tilt axis
    to ``tilt_deg``: the paper's setting of a fixed pattern (fixed r, d, l) seen at
    another inclination. It may then underfill the frame or run out of it; the
    light box is left out.

    Built from the add-on's own pieces: :func:`addon.verify.setup_scene`,
    :func:`addon.scene.design_params_for_scene`, :func:`calib.design.design_pattern`,
    :func:`addon.scene.build_rig`, :func:`addon.render.configure_render` and
    :func:`addon.render.render_to_file` (``run_verification`` takes no β or
    distance).

    Returns:
        dict: ``key``, ``render`` (path), ``design`` (path), ``f_true``,
        ``principal_point``, ``alpha_deg``, ``beta_deg``, ``lines_per_family``,
        ``distance_mm``, ``plate_mm`` (width, length), ``render_seconds``.
    """
    spec = {
        "kind": "grid",
        "camera": asdict(cam),
        "samples": cfg.samples,
        "alpha_deg": alpha_deg,
        "beta_deg": beta_deg,
        "lines": lines_per_family,
        "distance_mm": distance_mm,
        "seed": seed,
    }
    if tilt_deg is not None:
        spec["tilt_deg"] = tilt_deg
    key = config_key(spec)
    folder = cfg.cache_dir / key
    meta = read_json(folder / "meta.json")
    if meta and Path(meta["render"]).is_file():
        return meta

    from ..addon import render as rnd
    from ..addon import scene as rig
    from ..addon.verify import setup_scene
    from ..calib.design import design_pattern

    sc = setup_scene(_camera_verify_params(cam, cfg, folder, seed))
    design = design_pattern(
        rig.design_params_for_scene(
            sc,
            alpha_deg=alpha_deg,
            beta_deg=beta_deg,
            lines_per_family=lines_per_family,
            distance_mm=distance_mm,
        )
    )
    if tilt_deg is not None:
        from ..calib.design import pose_matrix

        design = replace(
            design,
            beta_deg=float(tilt_deg),
            T_cam_plate=pose_matrix(math.radians(tilt_deg), design.distance_mm),
        )  # T_world_plate kept: the camera moves around the plate
    rig.build_rig(sc, design, light_box=tilt_deg is None)
    truth = rig.scene_intrinsics(sc).camera()
    rnd.configure_render(sc, rnd.RenderParams(samples=cfg.samples, seed=seed))
    t0 = time.perf_counter()
    with _quiet_stdout():
        path = rnd.render_to_file(sc, folder / "render.png")
    meta = {
        "key": key,
        "spec": spec,
        "render": str(path),
        "design": str(design.save(folder / "design.json")),
        "f_true": truth.focal_length_px,
        "principal_point": list(truth.principal_point_px),
        "resolution": [truth.width_px, truth.height_px],
        "alpha_deg": design.alpha_deg,
        "beta_deg": design.beta_deg,
        "lines_per_family": design.lines_per_family,
        "distance_mm": design.distance_mm,
        "plate_mm": [design.plate.width_mm, design.plate.length_mm],
        "render_seconds": round(time.perf_counter() - t0, 2),
    }
    _write_json(folder / "meta.json", meta)
    return meta


def render_chessboard(
    cfg: StudyConfig, cam: CameraSpec, *, width_mm: float, tilt_deg: float
) -> dict:
    """Render (or find in the cache) the chessboard for the OpenCV baseline.

    Returns:
        dict: ``key``, ``render``, ``f_true``, ``principal_point``, ``square_mm``,
        ``distance_mm``, ``board`` (ChessboardParams as a dict).
    """
    from . import chessboard as cb

    params = cb.ChessboardParams(width_mm=round(float(width_mm), 3), tilt_deg=tilt_deg)
    spec = {
        "kind": "chessboard",
        "camera": asdict(cam),
        "samples": cfg.samples,
        "board": params.to_dict(),
    }
    key = config_key(spec)
    folder = cfg.cache_dir / key
    meta = read_json(folder / "meta.json")
    if meta and Path(meta["render"]).is_file():
        return meta

    from ..addon import render as rnd
    from ..addon import scene as rig
    from ..addon.verify import setup_scene

    sc = setup_scene(_camera_verify_params(cam, cfg, folder))
    truth = rig.scene_intrinsics(sc).camera()
    geo = cb.build_chessboard(sc, truth, params)
    rnd.configure_render(sc, rnd.RenderParams(samples=cfg.samples))
    t0 = time.perf_counter()
    with _quiet_stdout():
        path = rnd.render_to_file(sc, folder / "render.png")
    meta = {
        "key": key,
        "spec": spec,
        "render": str(path),
        "f_true": truth.focal_length_px,
        "principal_point": list(truth.principal_point_px),
        "square_mm": geo.square_mm,
        "distance_mm": geo.distance_mm,
        "board": params.to_dict(),
        "render_seconds": round(time.perf_counter() - t0, 2),
    }
    _write_json(folder / "meta.json", meta)
    return meta


def _load_grey(path: str):
    import cv2

    from ..calib.errors import InputError

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"cannot read the render {path}")
    return img


# --- Monte Carlo (cached per condition) ---


def run_trials(
    cfg: StudyConfig,
    label: str,
    degradation,
    trials: int,
    *,
    grid: dict | list[dict] | None = None,
    board: dict | None = None,
    bar=None,
) -> dict:
    """Degrade the clean render(s) ``trials`` times and calibrate each.

    Trial k of a condition uses the generator ``trial_rng(seed, label, k)`` for
    the grid and for the chessboard alike (the same noise draws when the frames
    are the same size), and the two calibrations run one after the other.

    Args:
        cfg (StudyConfig): the study.
        label (str): the condition's name (part of the seeds).
        degradation (calib.degrade.Degradation): the condition.
        trials (int): how many.
        grid (dict | list[dict] | None): a :func:`render_grid` entry to calibrate
            with focalgrid, or several renders of one scene (other seeds): trial k
            uses entry k mod their number.
        board (dict | None): a :func:`render_chessboard` entry for OpenCV.
        bar: a tqdm bar to advance per trial.

    Returns:
        dict: ``focalgrid`` and/or ``opencv``: lists of trial records.
    """
    from ..calib.degrade import degrade, trial_rng

    grids = [grid] if isinstance(grid, dict) else list(grid or [])
    spec = {
        "kind": "mc",
        "label": label,
        "degradation": degradation.to_dict(),
        "trials": trials,
        "seed": cfg.seed,
        "grid": (grids[0]["key"] if len(grids) == 1 else [g["key"] for g in grids])
        if grids
        else None,
        "board": board and board["key"],
        "calibrator": calibrator_fingerprint() if grid is not None else None,
    }
    path = cfg.cache_dir / f"mc-{config_key(spec)}.json"
    done = read_json(path)
    if done is not None:
        if bar is not None:
            bar.update(trials)
        _CACHED_TRIALS.append(done.get("made") or {})
        return done
    t_start = time.perf_counter()
    made = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "git_commit": _git_commit(),
    }

    calibrate = _calibrate_fn() if grids else None
    grid_imgs = [_load_grey(g["render"]) for g in grids]
    board_img = _load_grey(board["render"]) if board is not None else None
    out: dict[str, list] = {}
    if grids:
        out["focalgrid"] = []
    if board is not None:
        out["opencv"] = []
        from . import chessboard as cb

        bparams = cb.ChessboardParams(
            inner_corners=tuple(board["board"]["inner_corners"]),
            width_mm=board["board"]["width_mm"],
            tilt_deg=board["board"]["tilt_deg"],
        )
    for k in range(trials):
        if grids:
            grid = grids[k % len(grids)]
            img = degrade(
                grid_imgs[k % len(grids)], degradation, trial_rng(cfg.seed, label, k)
            )
            rec = focalgrid_trial(
                calibrate,
                img,
                alpha_deg=grid["alpha_deg"],
                principal_point=grid["principal_point"],
            )
            if rec["ok"]:
                rec["err"] = rec["f"] - grid["f_true"]
                rec["inside"] = rec["lo"] <= grid["f_true"] <= rec["hi"]
            out["focalgrid"].append(rec)
        if board is not None:
            img = degrade(board_img, degradation, trial_rng(cfg.seed, label, k))
            rec = cb.opencv_calibrate(
                img, bparams, board["square_mm"], board["principal_point"]
            )
            rec["ok"] = rec.pop("found")
            if rec["ok"]:
                rec["f"] = rec.pop("focal_length_px")
                rec["err"] = rec["f"] - board["f_true"]
            out["opencv"].append(rec)
        if bar is not None:
            bar.update(1)
    out["made"] = {**made, "seconds": round(time.perf_counter() - t_start, 1)}
    _write_json(path, out)
    return out


#: Provenance of the Monte Carlo results a stage took from the cache (what
#: :func:`run_trials` ran earlier), collected per stage by :func:`run_study`.
_CACHED_TRIALS: list[dict] = []


def _cache_provenance(entries: list[dict]) -> dict | None:
    """When and at which commits the cached trials of a stage were run."""
    if not entries:
        return None
    dates = sorted(e["date_utc"] for e in entries if e.get("date_utc"))
    return {
        "conditions": len(entries),
        "first_utc": dates[0] if dates else None,
        "last_utc": dates[-1] if dates else None,
        "commits": sorted({e["git_commit"] for e in entries if e.get("git_commit")}),
        "seconds": round(sum(e.get("seconds") or 0 for e in entries), 1),
        "unknown": sum(1 for e in entries if not e.get("date_utc")),
    }


def summarise(records: list[dict], *, with_sigma: bool = True) -> dict:
    """Statistics of a list of trial records (failures counted, not averaged)."""
    import numpy as np

    ok = [r for r in records if r.get("ok")]
    s = _stats(
        [r["err"] for r in ok],
        [r["std"] for r in ok] if with_sigma else None,
        [r["inside"] for r in ok] if with_sigma else None,
    )
    s["failures"] = len(records) - len(ok)
    if records:
        s["seconds_per_image"] = float(np.median([r["seconds"] for r in records]))
    errors = {r.get("error") for r in records if not r.get("ok") and r.get("error")}
    if errors:
        s["failure_messages"] = sorted(errors)[:3]
    return s


# --- stages ---


def stage_lens(cfg: StudyConfig) -> dict:
    """The lens sweep, through :func:`addon.verify.run_verification` (one call per
    camera, resumable), and the render-noise check (two Cycles seeds)."""
    from ..addon import verify
    from ..calib.errors import FocalgridError

    rows = []
    missing = None
    bar = _bar(len(cfg.cameras) + 1, "lens sweep")
    for cam in cfg.cameras:
        bar.set_postfix_str(cam.label)
        spec = {"kind": "verify", "camera": asdict(cam), "samples": cfg.samples}
        folder = cfg.cache_dir / config_key(spec)
        res = read_json(folder / "result.json")
        rendered = bool(res and Path(res.get("render", "")).is_file())
        fp = calibrator_fingerprint()
        if rendered and (
            "focal_length_px" not in res or res.get("study_calibrator") != fp
        ):
            # Rendered by an earlier run, not (or differently) calibrated.
            try:
                res = _calibrate_cached(res, folder)
            except FocalgridError as exc:
                res = {**res, "study_error": f"{type(exc).__name__}: {exc}"}
        elif not rendered:
            try:
                with _quiet_stdout():
                    res = verify.run_verification(
                        _camera_verify_params(cam, cfg, folder)
                    )
                res["study_calibrator"] = fp
                _write_json(folder / "result.json", res)
            except FocalgridError as exc:
                if "not available" in str(exc):
                    missing = exc  # render the others; report it at the end
                res = read_json(folder / "result.json") or {}
                res["study_error"] = f"{type(exc).__name__}: {exc}"
        if "focal_length_px" not in res:
            rows.append(
                {
                    "label": cam.label,
                    "lens_mm": cam.lens_mm,
                    "resolution": list(cam.resolution),
                    "error": res.get("study_error", "no result"),
                    "pass": False,
                }
            )
            bar.update(1)
            continue
        f_true = res["true_focal_length_px"]
        err = res["focal_length_px"] - f_true
        rows.append(
            {
                "label": cam.label,
                "lens_mm": cam.lens_mm,
                "resolution": list(cam.resolution),
                "shift": [cam.shift_x, cam.shift_y],
                "principal_point": res["principal_point_px"],
                "lines_per_family": res["lines_per_family"],
                "f_true": f_true,
                "f": res["focal_length_px"],
                "sigma": res["std_px"],
                "ci95": res["ci95_px"],
                "error_px": err,
                "error_pct": 100.0 * err / f_true,
                "inside": bool(res["inside"]),
                "render_seconds": res.get("render_seconds"),
                "calibrate_seconds": res.get("calibrate_seconds"),
                "pass": bool(res["inside"])
                and abs(100.0 * err / f_true) < GOAL_LENS_ERROR_PCT,
            }
        )
        bar.update(1)

    if missing is not None:
        bar.close()
        raise missing
    bar.close()
    seeds = _lens_seeds(cfg, rows)
    bar = _bar(1, "render noise")

    # Render noise: the first camera rendered with a second Cycles seed.
    import numpy as np

    bar.set_postfix_str("render noise (seed 1)")
    cam = cfg.cameras[0]
    a = render_grid(cfg, cam, seed=0)
    b = render_grid(cfg, cam, seed=1)
    ia = _load_grey(a["render"]).astype(float)
    ib = _load_grey(b["render"]).astype(float)
    calibrate = _calibrate_fn()
    ra = focalgrid_trial(
        calibrate,
        ia.astype(np.uint8),
        alpha_deg=a["alpha_deg"],
        principal_point=a["principal_point"],
    )
    rb = focalgrid_trial(
        calibrate,
        ib.astype(np.uint8),
        alpha_deg=b["alpha_deg"],
        principal_point=b["principal_point"],
    )
    diff = ia - ib
    render_noise = {
        "camera": cam.label,
        "samples": cfg.samples,
        "pixel_noise_rms_grey": float(np.sqrt(np.mean(diff**2)) / math.sqrt(2)),
        "pixel_noise_rms_grey_max_in_edges": float(
            np.sqrt(np.mean(diff[np.abs(diff) > 0] ** 2)) / math.sqrt(2)
        )
        if np.any(diff)
        else 0.0,
        "f_seed0": ra.get("f"),
        "f_seed1": rb.get("f"),
        "sigma": ra.get("std"),
        "f_difference_px": (ra["f"] - rb["f"]) if ra["ok"] and rb["ok"] else None,
    }
    bar.update(1)
    bar.close()
    return {
        "rows": rows,
        "seeds": seeds,
        "render_noise": render_noise,
        "all_pass": all(r["pass"] for r in rows),
    }


def _lens_seeds(cfg: StudyConfig, rows: list[dict]) -> dict | None:
    """Every lens-sweep camera rendered with Cycles seeds 1 .. lens_seeds - 1 too
    (the row itself is seed 0): on a clean render the only error is the render's
    own sampling noise, so whether one interval holds the truth is one draw; over
    several seeds it is a coverage."""
    n = max(1, int(cfg.lens_seeds))
    if n < 2:
        return None
    calibrate = _calibrate_fn()
    bar = _bar(len(cfg.cameras) * (n - 1), "lens sweep, more seeds")
    out = []
    for cam, row in zip(cfg.cameras, rows, strict=True):
        per = []
        if "f" in row:
            per.append(
                {
                    "seed": 0,
                    "error_px": row["error_px"],
                    "sigma": row["sigma"],
                    "inside": row["inside"],
                }
            )
        for seed in range(1, n):
            bar.set_postfix_str(f"{cam.label}, seed {seed}")
            g = render_grid(cfg, cam, seed=seed)
            rec = focalgrid_trial(
                calibrate,
                _load_grey(g["render"]),
                alpha_deg=g["alpha_deg"],
                principal_point=g["principal_point"],
            )
            if rec["ok"]:
                per.append(
                    {
                        "seed": seed,
                        "error_px": rec["f"] - g["f_true"],
                        "sigma": rec["std"],
                        "inside": rec["lo"] <= g["f_true"] <= rec["hi"],
                    }
                )
            else:
                per.append({"seed": seed, "error": rec["error"], "inside": False})
            bar.update(1)
        out.append({"label": cam.label, "renders": per})
    bar.close()
    flat = [r for c in out for r in c["renders"]]
    k = sum(bool(r["inside"]) for r in flat)
    z = [r["error_px"] / r["sigma"] for r in flat if r.get("sigma")]
    import numpy as np

    return {
        "seeds": n,
        "cameras": out,
        "renders": len(flat),
        "inside": k,
        "coverage": k / len(flat) if flat else None,
        "coverage_ci": list(_wilson(k, len(flat))) if flat else None,
        "z_mean": float(np.mean(z)) if z else None,
        "z_std": float(np.std(z, ddof=1)) if len(z) > 1 else None,
    }


def _calibrate_cached(res: dict, folder: Path) -> dict:
    """Complete a ``run_verification`` result whose render exists but whose
    calibration does not (the same call as ``render_and_calibrate`` makes)."""
    calibrate = _calibrate_fn()
    rec = focalgrid_trial(
        calibrate,
        res["render"],
        alpha_deg=res["alpha_deg"],
        principal_point=res["principal_point_px"],
    )
    if not rec["ok"]:
        from ..calib.errors import PatternNotFoundError

        raise PatternNotFoundError(f"{res['render']}: {rec['error']}")
    f_true = res["true_focal_length_px"]
    res = dict(res)
    res.update(
        {
            "focal_length_px": rec["f"],
            "std_px": rec["std"],
            "ci95_px": [rec["lo"], rec["hi"]],
            "inside": rec["lo"] <= f_true <= rec["hi"],
            "error_px": rec["f"] - f_true,
            "calibrate_seconds": round(rec["seconds"], 3),
            "study_calibrator": calibrator_fingerprint(),
        }
    )
    _write_json(folder / "result.json", res)
    return res


def _chessboard_width(grid: dict) -> float:
    return float(grid["plate_mm"][0])


def stage_noise(cfg: StudyConfig) -> dict:
    """Monte Carlo per condition on the first camera's render; the OpenCV baseline
    beside it (pre-study of its tilt first)."""
    cam = cfg.cameras[0]
    seeds = max(1, int(cfg.render_seeds))
    bar = _bar(seeds, "noise study renders")
    grids = []
    for s in range(seeds):
        bar.set_postfix_str(f"seed {s}")
        grids.append(render_grid(cfg, cam, seed=s))
        bar.update(1)
    bar.close()
    grid = grids[0]
    conds = noise_conditions(cfg.quick)
    from ..calib.degrade import Degradation

    result: dict[str, Any] = {
        "camera": cam.label,
        "f_true": grid["f_true"],
        "lines_per_family": grid["lines_per_family"],
        "trials": cfg.trials,
        "render_seeds": seeds,
        "conditions": [],
    }
    board = None
    if cfg.opencv:
        width = _chessboard_width(grid)
        bar = _bar(len(cfg.tilts_deg) * (cfg.tilt_trials + 1), "OpenCV tilt pre-study")
        pre = []
        pre_cond = Degradation(noise_frac=cfg.claim_noise)
        for tilt in cfg.tilts_deg:
            bar.set_postfix_str(f"tilt {tilt:g}°")
            b = render_chessboard(cfg, cam, width_mm=width, tilt_deg=tilt)
            bar.update(1)
            t = run_trials(
                cfg, f"tilt-{tilt:g}", pre_cond, cfg.tilt_trials, board=b, bar=bar
            )
            s = summarise(t["opencv"], with_sigma=False)
            pre.append({"tilt_deg": tilt, "distance_mm": b["distance_mm"], **s})
        bar.close()
        usable = [p for p in pre if p.get("n", 0) > 0 and p["failures"] == 0]
        usable = usable or [p for p in pre if p.get("n", 0) > 0]
        if usable:
            best = min(usable, key=lambda p: p["rms_px"])
            board = render_chessboard(
                cfg, cam, width_mm=width, tilt_deg=best["tilt_deg"]
            )
            result["opencv"] = {
                "tilt_prestudy": pre,
                "prestudy_condition": pre_cond.label(),
                "best_tilt_deg": best["tilt_deg"],
                "board": board["board"],
                "square_mm": board["square_mm"],
                "distance_mm": board["distance_mm"],
                "grid_distance_mm": grid["distance_mm"],
            }
        else:
            result["opencv"] = {"tilt_prestudy": pre, "error": "no tilt was detected"}

    bar = _bar(len(conds) * cfg.trials, "noise study")
    for d in conds:
        label = d.label()
        bar.set_postfix_str(label)
        t = run_trials(cfg, label, d, cfg.trials, grid=grids, board=board, bar=bar)
        fg = summarise(t["focalgrid"])
        row = {"condition": label, "degradation": d.to_dict(), "focalgrid": fg}
        cov = fg.get("coverage")
        row["coverage_pass"] = cov is not None and (
            GOAL_COVERAGE[0] <= cov <= GOAL_COVERAGE[1]
        )
        ros = fg.get("rms_over_sigma")
        row["rms_pass"] = ros is not None and abs(ros - 1.0) <= GOAL_RMS_OVER_SIGMA
        if board is not None:
            oc = summarise(t["opencv"], with_sigma=False)
            row["opencv"] = oc
            if oc.get("n") and fg.get("n"):
                row["rms_ratio"] = fg["rms_px"] / oc["rms_px"] if oc["rms_px"] else None
                row["time_ratio"] = fg["seconds_per_image"] / oc["seconds_per_image"]
                row["opencv_pass"] = (
                    row["rms_ratio"] is not None
                    and row["rms_ratio"] <= GOAL_OPENCV_RMS_RATIO
                    and row["time_ratio"] <= GOAL_OPENCV_TIME_RATIO
                    and oc["failures"] == 0
                )
        result["conditions"].append(row)
    bar.close()
    return result


def stage_claim(cfg: StudyConfig) -> dict:
    """Optimal grid against the square grid, each at its own optimal β."""
    from ..calib.degrade import Degradation
    from ..calib.theory import summary

    th = summary()
    cam = cfg.cameras[0]
    bar = _bar(2 + 2 * cfg.claim_trials, "optimal vs square grid")
    opt = render_grid(cfg, cam)  # α*, β*, automatic N, the default plate
    n, dist = opt["lines_per_family"], opt["distance_mm"]
    bar.update(1)
    sq = render_grid(cfg, cam, alpha_deg=90.0, lines_per_family=n, distance_mm=dist)
    bar.update(1)
    d = Degradation(noise_frac=cfg.claim_noise)
    out = {
        "noise": d.label(),
        "trials": cfg.claim_trials,
        "predicted_std_ratio": th["std_ratio"],
    }
    for name, g in (("optimal", opt), ("square", sq)):
        t = run_trials(cfg, f"claim-{d.label()}", d, cfg.claim_trials, grid=g, bar=bar)
        out[name] = {
            "alpha_deg": g["alpha_deg"],
            "beta_deg": g["beta_deg"],
            "lines_per_family": g["lines_per_family"],
            "distance_mm": g["distance_mm"],
            "plate_mm": g["plate_mm"],
            **summarise(t["focalgrid"]),
        }
    bar.close()
    o, s = out["optimal"], out["square"]
    if o.get("n") and s.get("n") and s["std_px"] > 0:
        out["measured_std_ratio"] = o["std_px"] / s["std_px"]
        out["measured_rms_ratio"] = o["rms_px"] / s["rms_px"]
        out["predicted_sigma_ratio"] = o["mean_sigma_px"] / s["mean_sigma_px"]
        out["std_ratio_ci95"] = list(
            _ratio_ci(o["std_px"], o["n"], s["std_px"], s["n"])
        )
    out["held_equal"] = (
        "camera (lens, sensor, frame, principal point), camera-to-plate distance "
        f"({dist:.1f} mm), lines per family (N = {n}), stroke width in the image, "
        "frame margin, render samples, noise and its random draws; each pattern at its "
        "own optimal β for its α. The grid region is the frame less the margin for "
        "both, so the plates differ slightly in size (see plate_mm)."
    )
    return out


def _ratio_ci(s1: float, n1: int, s2: float, n2: int) -> tuple[float, float]:
    """95 % interval of a ratio of standard deviations (F distribution)."""
    from scipy.stats import f as fdist

    r2 = (s1 / s2) ** 2
    lo = r2 / fdist.ppf(0.975, n1 - 1, n2 - 1)
    hi = r2 / fdist.ppf(0.025, n1 - 1, n2 - 1)
    return math.sqrt(lo), math.sqrt(hi)


def stage_beta(cfg: StudyConfig) -> dict:
    """The optimal grid at several plate inclinations (same distance and N)."""
    import numpy as np

    from ..calib.degrade import Degradation
    from ..calib.theory import ALPHA_STAR, BETA_STAR_DEG, theta_for_beta, variance_eq31

    cam = cfg.cameras[0]
    base = render_grid(cfg, cam)
    n, dist = base["lines_per_family"], base["distance_mm"]
    d = Degradation(noise_frac=cfg.claim_noise)
    bar = _bar(len(cfg.betas_deg) * (2 * cfg.beta_trials + 1), "β sweep")
    grids = []
    for beta in cfg.betas_deg:  # all renders first, then the trials
        bar.set_postfix_str(f"render β {beta:g}°")
        if abs(beta - BETA_STAR_DEG) < 1e-4:
            grids.append(base)  # the same design
        else:
            grids.append(
                render_grid(
                    cfg, cam, beta_deg=beta, lines_per_family=n, distance_mm=dist
                )
            )
        bar.update(1)
    rows = []
    for beta, g in zip(cfg.betas_deg, grids, strict=True):
        bar.set_postfix_str(f"β {beta:g}°")
        t = run_trials(cfg, f"beta-{d.label()}", d, cfg.beta_trials, grid=g, bar=bar)
        th = theta_for_beta(ALPHA_STAR, math.radians(beta))
        rows.append(
            {
                "beta_deg": beta,
                "theory_var_eq31": variance_eq31(th, th, ALPHA_STAR),
                **summarise(t["focalgrid"]),
            }
        )
    # The same physical pattern (designed for β*) turned to each β.
    fixed = []
    for beta in cfg.betas_deg:
        bar.set_postfix_str(f"fixed pattern, β {beta:g}°")
        if abs(beta - BETA_STAR_DEG) < 1e-4:
            g = base
        else:
            g = render_grid(cfg, cam, tilt_deg=beta)
        t = run_trials(cfg, f"beta-{d.label()}", d, cfg.beta_trials, grid=g, bar=bar)
        th = theta_for_beta(ALPHA_STAR, math.radians(beta))
        fixed.append(
            {
                "beta_deg": beta,
                "theory_var_eq31": variance_eq31(th, th, ALPHA_STAR),
                **summarise(t["focalgrid"]),
            }
        )
    bar.close()
    out = {
        "noise": d.label(),
        "trials": cfg.beta_trials,
        "rows": rows,
        "fixed_pattern_rows": fixed,
        "beta_star_deg": BETA_STAR_DEG,
    }
    ok = [r for r in fixed if r.get("n", 0) > 2]
    if len(ok) >= 3:
        bb = np.array([r["beta_deg"] for r in ok])
        yy = np.array([r["std_px"] for r in ok])
        cc = np.polyfit(bb, yy, 2)
        out["fixed_parabola_min_beta_deg"] = (
            float(-cc[1] / (2 * cc[0])) if cc[0] > 0 else None
        )
        out["fixed_argmin_measured_std_beta_deg"] = float(bb[np.argmin(yy)])
    good = [r for r in rows if r.get("n", 0) > 2]
    if len(good) >= 3:
        b = np.array([r["beta_deg"] for r in good])
        y = np.array([r["std_px"] for r in good])
        c = np.polyfit(b, y, 2)
        out["parabola_min_beta_deg"] = float(-c[1] / (2 * c[0])) if c[0] > 0 else None
        out["argmin_measured_std_beta_deg"] = float(b[np.argmin(y)])
        ys = np.array([r["mean_sigma_px"] for r in good])
        out["argmin_predicted_sigma_beta_deg"] = float(b[np.argmin(ys)])
    return out


# --- report ---


def _fmt(v, spec=".3f", none="–"):
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    return format(v, spec)


def write_figures(report: dict, out_dir: Path) -> list[str]:
    """The four figures (PNG): error vs lens, coverage vs noise, error vs β,
    focalgrid vs OpenCV. Returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = []
    kw = dict(dpi=90, bbox_inches="tight")

    lens = report.get("lens")
    rows = [r for r in (lens or {}).get("rows", []) if "f" in r]
    if rows:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        x = np.arange(len(rows))
        err = [r["error_pct"] for r in rows]
        sig = [
            100 * (r["ci95"][1] - r["ci95"][0]) / 2 / r["f_true"]
            if r.get("ci95")
            else 100 * 1.96 * r["sigma"] / r["f_true"]
            for r in rows
        ]
        ax.errorbar(x, err, yerr=sig, fmt="o", capsize=4, label="error ± 95 % interval")
        ax.axhline(0, color="k", lw=0.8)
        for s in (-GOAL_LENS_ERROR_PCT, GOAL_LENS_ERROR_PCT):
            ax.axhline(s, color="r", ls="--", lw=0.8)
        ax.set_xticks(
            x, [r["label"] for r in rows], rotation=30, ha="right", fontsize=8
        )
        ax.set_ylabel("focal length error (%)")
        ax.set_title("Lens sweep: recovered f − true f (dashed: ±0.05 % goal)")
        ax.legend(fontsize=8)
        fig.savefig(out_dir / "fig_lens_error.png", **kw)
        plt.close(fig)
        names.append("fig_lens_error.png")

    noise = report.get("noise")
    if noise and noise.get("conditions"):
        rows = noise["conditions"]
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
        x = np.arange(len(rows))
        cov = [r["focalgrid"].get("coverage", np.nan) for r in rows]
        ci = np.array(
            [r["focalgrid"].get("coverage_ci95", [np.nan, np.nan]) for r in rows]
        )
        a1.errorbar(
            x,
            cov,
            yerr=np.clip([np.array(cov) - ci[:, 0], ci[:, 1] - np.array(cov)], 0, None),
            fmt="o",
            capsize=3,
        )
        a1.axhspan(*GOAL_COVERAGE, color="g", alpha=0.15, label="goal 90-98 %")
        a1.axhline(0.95, color="k", lw=0.8)
        a1.set_ylim(0, 1.02)
        a1.set_ylabel("coverage of the 95 % interval")
        a1.set_xticks(
            x, [r["condition"] for r in rows], rotation=45, ha="right", fontsize=7
        )
        a1.legend(fontsize=8)
        a1.set_title(f"Coverage ({noise['trials']} trials each)")
        rms = [r["focalgrid"].get("rms_px", np.nan) for r in rows]
        sig = [r["focalgrid"].get("mean_sigma_px", np.nan) for r in rows]
        a2.plot(x, rms, "o-", label="RMS error")
        a2.plot(x, sig, "s--", label="mean predicted σ")
        a2.set_xticks(
            x, [r["condition"] for r in rows], rotation=45, ha="right", fontsize=7
        )
        a2.set_ylabel("px")
        a2.legend(fontsize=8)
        a2.set_title("RMS error vs predicted σ")
        fig.tight_layout()
        fig.savefig(out_dir / "fig_coverage.png", **kw)
        plt.close(fig)
        names.append("fig_coverage.png")

        if any("opencv" in r for r in rows):
            rows_o = [r for r in rows if "opencv" in r]
            fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
            x = np.arange(len(rows_o))
            w = 0.38

            def side_by_side(ax, key, scale, ylabel, opencv_label, title):
                for dx, method, label in (
                    (-w / 2, "focalgrid", "focalgrid"),
                    (w / 2, "opencv", opencv_label),
                ):
                    ax.bar(
                        x + dx,
                        [scale * r[method].get(key, np.nan) for r in rows_o],
                        w,
                        label=label,
                    )
                ax.set_ylabel(ylabel)
                ax.set_xticks(
                    x,
                    [r["condition"] for r in rows_o],
                    rotation=45,
                    ha="right",
                    fontsize=7,
                )
                ax.legend(fontsize=8)
                ax.set_title(title)

            side_by_side(
                a1,
                "rms_px",
                1.0,
                "RMS error of f (px)",
                "OpenCV chessboard",
                "Accuracy, one view each",
            )
            side_by_side(
                a2,
                "seconds_per_image",
                1e3,
                "time per image (ms, median)",
                "OpenCV",
                "Time",
            )
            fig.tight_layout()
            fig.savefig(out_dir / "fig_opencv.png", **kw)
            plt.close(fig)
            names.append("fig_opencv.png")

    beta = report.get("beta")
    if beta and beta.get("rows"):
        rows = [r for r in beta["rows"] if r.get("n")]
        if rows:
            fig, ax = plt.subplots(figsize=(6, 3.8))
            b = np.array([r["beta_deg"] for r in rows])
            ax.plot(
                b, [r["std_px"] for r in rows], "o-", label="redesigned: measured std"
            )
            ax.plot(b, [r["rms_px"] for r in rows], "^:", label="measured RMS error")
            ax.plot(
                b, [r["mean_sigma_px"] for r in rows], "s--", label="mean predicted σ"
            )
            fx = [r for r in beta.get("fixed_pattern_rows", []) if r.get("n")]
            if fx:
                ax.plot(
                    [r["beta_deg"] for r in fx],
                    [r["std_px"] for r in fx],
                    "D-",
                    color="k",
                    label="one pattern turned to β: measured std",
                )
                ref = [
                    r for r in fx if abs(r["beta_deg"] - beta["beta_star_deg"]) < 1e-3
                ]
                if ref:
                    from ..calib.theory import ALPHA_STAR, theta_for_beta, variance_eq31

                    bb = np.linspace(min(b), max(b), 100)
                    v = [
                        variance_eq31(t, t, ALPHA_STAR)
                        for t in (
                            theta_for_beta(ALPHA_STAR, math.radians(x)) for x in bb
                        )
                    ]
                    ax.plot(
                        bb,
                        ref[0]["std_px"]
                        * np.sqrt(np.array(v) / ref[0]["theory_var_eq31"]),
                        ":",
                        color="k",
                        label="eq. 31 (fixed r, d, l), scaled at β*",
                    )
            ax.axvline(beta["beta_star_deg"], color="r", lw=0.8, label="β* = 49.1°")
            ax.set_xlabel("plate inclination β (deg)")
            ax.set_ylabel("px")
            ax.set_title(
                f"Optimal grid vs β ({beta['noise']}, {beta['trials']} trials)"
            )
            ax.legend(fontsize=8)
            fig.savefig(out_dir / "fig_beta.png", **kw)
            plt.close(fig)
            names.append("fig_beta.png")
    return names


def _cached_note(cached: dict | None) -> str:
    """The provenance table's note for Monte Carlo results taken from the cache
    (same configuration and calibrator sources, run earlier)."""
    if not cached:
        return ""
    when = cached["first_utc"]
    if cached["last_utc"] and cached["last_utc"] != when:
        when = f"{when} to {cached['last_utc']}"
    commits = ", ".join(f"`{c}`" for c in cached["commits"]) or "unknown commit"
    n = cached["conditions"]
    what = (
        "1 Monte Carlo condition was" if n == 1 else f"{n} Monte Carlo conditions were"
    )
    note = (
        f" ({what} taken from the cache: run {when} UTC at {commits}, "
        f"{cached['seconds']:.0f} s)"
    )
    if cached.get("unknown"):
        note = note[:-1] + f"; {cached['unknown']} of unknown date)"
    return note


def _span(values, spec: str = ".2f") -> str:
    """ "lo-hi" of the values, or one value when both round alike."""
    lo, hi = format(min(values), spec), format(max(values), spec)
    return lo if lo == hi else f"{lo}-{hi}"


def headline(report: dict) -> list[tuple[str, str, str, str]]:
    """The summary table: (claim, goal, measured, met?) per goal of the issue."""
    rows = []
    lens = report.get("lens")
    if lens and lens.get("rows"):
        r = lens["rows"]
        ok = [x for x in r if "f" in x]
        worst = max((abs(x["error_pct"]) for x in ok), default=float("nan"))
        n_in = sum(x["inside"] for x in ok)
        rows.append(
            (
                "lens sweep: f error, truth inside the 95 % interval",
                f"< {GOAL_LENS_ERROR_PCT} % and inside, every row",
                f"largest error {worst:.4f} %; inside {n_in}/{len(r)}",
                "yes" if lens["all_pass"] else "no",
            )
        )
        sd = lens.get("seeds")
        if sd:
            lo, hi = sd["coverage_ci"]
            rows.append(
                (
                    f"lens sweep, {sd['seeds']} Cycles seeds per camera: coverage "
                    "of the 95 % interval",
                    "(no goal: one render is one draw)",
                    f"{sd['inside']}/{sd['renders']} = {100 * sd['coverage']:.0f} % "
                    f"[95 % CI {100 * lo:.0f}-{100 * hi:.0f}]; error/σ std "
                    f"{_fmt(sd['z_std'], '.2f')}",
                    "–",
                )
            )
    noise = report.get("noise")
    conds = [c for c in (noise or {}).get("conditions", []) if c["focalgrid"].get("n")]
    if conds:
        cov = [c["focalgrid"]["coverage"] for c in conds]
        ros = [c["focalgrid"]["rms_over_sigma"] for c in conds]
        rows.append(
            (
                f"noise study: coverage of the 95 % interval ({noise['trials']} "
                "trials per condition)",
                "90-98 % in every condition",
                f"{100 * min(cov):.0f}-{100 * max(cov):.0f} %",
                "yes" if all(c["coverage_pass"] for c in conds) else "no",
            )
        )
        rows.append(
            (
                "noise study: RMS error / mean predicted σ",
                "within 25 % (0.75-1.25)",
                f"{min(ros):.2f}-{max(ros):.2f}",
                "yes" if all(c["rms_pass"] for c in conds) else "no",
            )
        )
        oc = [c for c in conds if c.get("rms_ratio") is not None]
        if oc:
            rr = [c["rms_ratio"] for c in oc]
            tr = [c["time_ratio"] for c in oc]
            rows.append(
                (
                    "vs OpenCV chessboard: RMS error ratio",
                    f"≤ {GOAL_OPENCV_RMS_RATIO} at every level",
                    _span(rr),
                    "yes" if max(rr) <= GOAL_OPENCV_RMS_RATIO else "no",
                )
            )
            rows.append(
                (
                    "vs OpenCV chessboard: time per image ratio",
                    f"≤ {GOAL_OPENCV_TIME_RATIO} at every level",
                    _span(tr),
                    "yes" if max(tr) <= GOAL_OPENCV_TIME_RATIO else "no",
                )
            )
    claim = report.get("claim")
    if claim and "measured_std_ratio" in claim:
        lo, hi = claim["std_ratio_ci95"]
        rows.append(
            (
                "optimal vs square grid: std ratio of f",
                f"the paper's {claim['predicted_std_ratio']:.3f}",
                f"{claim['measured_std_ratio']:.3f} [95 % CI {lo:.3f}-{hi:.3f}]",
                "yes" if lo <= claim["predicted_std_ratio"] <= hi else "no",
            )
        )
    beta = report.get("beta")
    if beta and beta.get("fixed_parabola_min_beta_deg") is not None:
        bmin = beta["fixed_parabola_min_beta_deg"]
        rows.append(
            (
                "β sweep (one pattern turned to each β): minimum of the error curve",
                f"near β* = {beta['beta_star_deg']:.1f}°",
                f"{bmin:.1f}° (parabola fit); smallest measured at "
                f"{beta['fixed_argmin_measured_std_beta_deg']:.1f}°",
                "yes" if abs(bmin - beta["beta_star_deg"]) <= 5.0 else "no",
            )
        )
    if beta and beta.get("argmin_measured_std_beta_deg") is not None:
        rows.append(
            (
                "β sweep (pattern redesigned to fill the frame at each β)",
                "(no goal: the plate grows with β)",
                "smallest measured error at "
                f"{beta['argmin_measured_std_beta_deg']:.1f}°",
                "–",
            )
        )
    return rows


def _cam_label(row: dict) -> str:
    w, h = row["resolution"]
    return row["label"] if "×" in row["label"] else f"{row['label']} ({w}×{h})"


def format_report(report: dict) -> str:
    """The Markdown report."""
    m = report["machine"]
    L = [
        "# focalgrid verification study",
        "",
        f"Mode: **{'quick (smoke test)' if report['quick'] else 'full'}**; "
        f"made {m['date_utc']} UTC on `{m['host']}` ({m['cpu']}, "
        f"{m['cpus_available']} CPUs available, shared), Blender {m['blender']}, "
        f"OpenCV {m['opencv']}, Python {m['python']}; code at commit "
        f"`{m.get('git_commit')}` (calibrator sources "
        f"`{m.get('calibrator_fingerprint')}`); wall time "
        f"{report['seconds'] / 60:.1f} min; Cycles {report['samples']} samples; "
        f"seed {report['seed']}."
        + (
            ""
            if report.get("complete", True)
            else " **Partial report: the study did not finish.**"
        ),
        "",
        "Rerun: `focalgrid study" + (" --quick" if report["quick"] else "") + "`.",
        "",
    ]
    head = headline(report)
    if head:
        L += [
            "## Summary",
            "",
            "| claim | goal | measured | met? |",
            "| --- | --- | --- | --- |",
        ]
        L += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in head]
        L.append("")
    lens = report.get("lens")
    if lens:
        L += [
            "## Lens sweep (clean renders)",
            "",
            "| camera | N | true f (px) | recovered f | σ | 95 % interval | error (px) "
            "| error (%) | truth inside? |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in lens["rows"]:
            if "f" not in r:
                L.append(
                    f"| {_cam_label(r)} "
                    f"| – | – | failed: {r['error']} | | | | | **no** |"
                )
                continue
            L.append(
                f"| {_cam_label(r)} "
                f"| {r['lines_per_family']} | {r['f_true']:.2f} | {r['f']:.2f} "
                f"| {r['sigma']:.3f} | [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}] "
                f"| {r['error_px']:+.3f} | {r['error_pct']:+.4f} "
                f"| {_fmt(r['inside'])} |"
            )
        rn = lens["render_noise"]
        L += [
            "",
            f"Goal: error < {GOAL_LENS_ERROR_PCT} % and truth inside, every row: "
            f"**{'met' if lens['all_pass'] else 'NOT met'}**.",
            "",
            f"Render noise ({rn['camera']}, {rn['samples']} samples, seeds 0 and 1): "
            f"RMS {rn['pixel_noise_rms_grey']:.3f} grey levels per pixel over the "
            f"frame ({rn['pixel_noise_rms_grey_max_in_edges']:.2f} over the pixels "
            f"that differ); f differs by {_fmt(rn['f_difference_px'], '+.3f')} px "
            f"between the seeds (σ = {_fmt(rn['sigma'])} px).",
            "",
        ]
        sd = lens.get("seeds")
        if sd:
            lo, hi = sd["coverage_ci"]
            L += [
                f"### Every camera with {sd['seeds']} Cycles seeds",
                "",
                "On a clean render the only error is the render's own sampling "
                "noise, so whether one row's interval holds the truth is a single "
                "draw (nine honest 95 % intervals all hold it only 63 % of the "
                "time). Rendered again with other seeds (seed 0 is the row above), "
                f"the truth is inside **{sd['inside']} of {sd['renders']}** intervals "
                f"({100 * sd['coverage']:.0f} %, 95 % CI {100 * lo:.0f}-"
                f"{100 * hi:.0f} %); error/σ has mean {_fmt(sd['z_mean'], '+.2f')} "
                f"and standard deviation {_fmt(sd['z_std'], '.2f')}.",
                "",
                "| camera | error/σ per seed | inside |",
                "| --- | --- | --- |",
            ]
            for c in sd["cameras"]:
                zs = ", ".join(
                    f"{r['error_px'] / r['sigma']:+.2f}" if r.get("sigma") else "failed"
                    for r in c["renders"]
                )
                k = sum(bool(r["inside"]) for r in c["renders"])
                L.append(f"| {c['label']} | {zs} | {k}/{len(c['renders'])} |")
            L.append("")
    noise = report.get("noise")
    if noise:
        L += [
            f"## Noise study ({noise['camera']}, true f = {noise['f_true']:.2f} px, "
            f"{noise['trials']} trials per condition)",
            "",
            "Blur, JPEG and the gradient each come with 1 % sensor noise (the "
            "trials' randomness); the gradient's direction is random per trial. "
            "Order: gradient, blur, noise, JPEG. "
            f"The trials cycle through {noise.get('render_seeds', 1)} renders of "
            "the scene with different Cycles seeds: a render's own sampling noise "
            "is as large as 1 % sensor noise near the strokes, and with one render "
            "it would be the same in every trial (a fixed bias the trials' scatter "
            "does not show, while each trial's σ rightly counts it).",
            "",
            "| condition | bias (px) | std (px) | RMS error (px) | mean σ (px) "
            "| RMS/σ | coverage [95 % CI] | failures |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in noise["conditions"]:
            s = r["focalgrid"]
            if not s.get("n"):
                L.append(
                    f"| {r['condition']} | – | – | – | – | – | – | {s['failures']} |"
                )
                continue
            ci = s["coverage_ci95"]
            L.append(
                f"| {r['condition']} | {s['bias_px']:+.3f} | {s['std_px']:.3f} "
                f"| {s['rms_px']:.3f} | {s['mean_sigma_px']:.3f} "
                f"| {s['rms_over_sigma']:.2f} | {100 * s['coverage']:.0f} % "
                f"[{100 * ci[0]:.0f}, {100 * ci[1]:.0f}] | {s['failures']} |"
            )
        ok_cov = all(r["coverage_pass"] for r in noise["conditions"])
        ok_rms = all(r["rms_pass"] for r in noise["conditions"])
        L += [
            "",
            f"Goals: coverage in 90-98 % **{'met' if ok_cov else 'NOT met'}**; "
            f"RMS error within 25 % of the predicted σ "
            f"**{'met' if ok_rms else 'NOT met'}** (every condition).",
            "",
        ]
        oc = noise.get("opencv")
        if oc and "best_tilt_deg" in oc:
            b = oc["board"]
            L += [
                "## Against OpenCV (one chessboard view)",
                "",
                f"Chessboard {b['inner_corners'][0]}×{b['inner_corners'][1]} inner "
                f"corners, {b['width_mm']:.1f} mm wide (the focalgrid plate's width), "
                f"squares {oc['square_mm']:.2f} mm, white border one square; at "
                f"{oc['distance_mm']:.0f} mm so that it fills the frame (focalgrid's "
                f"plate: {oc['grid_distance_mm']:.0f} mm). `findChessboardCornersSB` "
                "(NORMALIZE_IMAGE | ACCURACY) + `calibrateCamera` with "
                "USE_INTRINSIC_GUESS (f₀ = the larger frame side), FIX_PRINCIPAL_POINT "
                "(the true one), FIX_ASPECT_RATIO, ZERO_TANGENT_DIST, FIX_K1..K6. "
                "Best tilt from the pre-study ("
                + oc["prestudy_condition"]
                + "): "
                + ", ".join(
                    f"{p['tilt_deg']:g}° → RMS {_fmt(p.get('rms_px'))} px"
                    + (f" ({p['failures']} not found)" if p["failures"] else "")
                    for p in oc["tilt_prestudy"]
                )
                + f"; chosen **{oc['best_tilt_deg']:g}°**. Same camera, same "
                "degradations with the same random draws, timed trial by trial in "
                "the same process (median time per image).",
                "",
                "| condition | focalgrid RMS (px) | OpenCV RMS (px) | ratio "
                "| focalgrid ms | OpenCV ms | ratio | OpenCV not found | goal met? |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
            ]
            for r in noise["conditions"]:
                if "opencv" not in r:
                    continue
                f, o = r["focalgrid"], r["opencv"]
                L.append(
                    f"| {r['condition']} | {_fmt(f.get('rms_px'))} | "
                    f"{_fmt(o.get('rms_px'))} | {_fmt(r.get('rms_ratio'), '.2f')} | "
                    f"{1e3 * f.get('seconds_per_image', float('nan')):.0f} | "
                    f"{1e3 * o.get('seconds_per_image', float('nan')):.0f} | "
                    f"{_fmt(r.get('time_ratio'), '.2f')} | {o['failures']} | "
                    f"{_fmt(r.get('opencv_pass'))} |"
                )
            L += [
                "",
                f"Goal: RMS ratio ≤ {GOAL_OPENCV_RMS_RATIO} and time ratio ≤ "
                f"{GOAL_OPENCV_TIME_RATIO} at every level.",
                "",
            ]
    claim = report.get("claim")
    if claim:
        L += ["## The paper's claim: optimal vs square grid", ""]
        L += [
            "| pattern | α | β | N | distance (mm) | plate (mm) | std of f (px) "
            "| RMS (px) | mean σ (px) | coverage |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name in ("optimal", "square"):
            s = claim[name]
            L.append(
                f"| {name} | {s['alpha_deg']:.2f}° | {s['beta_deg']:.2f}° "
                f"| {s['lines_per_family']} | {s['distance_mm']:.1f} "
                f"| {s['plate_mm'][0]:.1f} × {s['plate_mm'][1]:.1f} "
                f"| {_fmt(s.get('std_px'))} | {_fmt(s.get('rms_px'))} "
                f"| {_fmt(s.get('mean_sigma_px'))} "
                f"| {_fmt(100 * s['coverage'] if 'coverage' in s else None, '.0f')} % |"
            )
        if "measured_std_ratio" in claim:
            lo, hi = claim["std_ratio_ci95"]
            L += [
                "",
                "Measured std ratio optimal/square: "
                f"**{claim['measured_std_ratio']:.3f}** "
                f"(95 % CI [{lo:.3f}, {hi:.3f}], {claim['trials']} trials each, "
                f"{claim['noise']}); RMS ratio {claim['measured_rms_ratio']:.3f}; the "
                f"calibrator's predicted σ ratio {claim['predicted_sigma_ratio']:.3f}; "
                f"the paper: {claim['predicted_std_ratio']:.4f}.",
            ]
        L += ["", "Held equal: " + claim["held_equal"], ""]
    beta = report.get("beta")
    if beta:
        L += [
            f"## The pose: error vs β (optimal α, {beta['noise']}, {beta['trials']} "
            "trials per β, same distance and N)",
            "",
            "| β | std of f (px) | RMS (px) | mean σ (px) | coverage | failures |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for r in beta["rows"]:
            if not r.get("n"):
                L.append(f"| {r['beta_deg']:.2f}° | – | – | – | – | {r['failures']} |")
                continue
            L.append(
                f"| {r['beta_deg']:.2f}° | {r['std_px']:.3f} | {r['rms_px']:.3f} "
                f"| {r['mean_sigma_px']:.3f} | {100 * r['coverage']:.0f} % "
                f"| {r['failures']} |"
            )
        if "parabola_min_beta_deg" in beta:
            L += [
                "",
                "(a) Above, the pattern is **redesigned at each β** to fill the frame "
                "(as `focalgrid design --beta` would): at a fixed distance the plate, "
                "its line spacing and length grow with β, so this is not the paper's "
                "setting. Minimum of a parabola fitted to the measured std: "
                f"{_fmt(beta['parabola_min_beta_deg'], '.1f')}°; smallest measured std "
                f"at {beta['argmin_measured_std_beta_deg']:.1f}°; smallest predicted σ "
                f"at {beta['argmin_predicted_sigma_beta_deg']:.1f}°.",
            ]
        fixed = beta.get("fixed_pattern_rows")
        if fixed:
            L += [
                "",
                "(b) **One pattern** (the one designed for β*: same plate, strokes and "
                "distance) turned about its tilt axis to each β — the paper's setting "
                "of fixed r, d and l; away from β* it underfills the frame or runs out "
                "of it. The eq. 31 column is the paper's V[f] for θ = θ' at that β, "
                "relative to β*.",
                "",
                "| β | std of f (px) | RMS (px) | mean σ (px) | coverage "
                "| eq. 31 σ/σ(β*) | measured std/std(β*) | failures |",
                "| --- | --- | --- | --- | --- | --- | --- | --- |",
            ]
            ref = [
                r for r in fixed if abs(r["beta_deg"] - beta["beta_star_deg"]) < 1e-3
            ]
            v0 = ref[0]["theory_var_eq31"] if ref else None
            s0 = ref[0].get("std_px") if ref else None
            for r in fixed:
                th = math.sqrt(r["theory_var_eq31"] / v0) if v0 else None
                if not r.get("n"):
                    L.append(
                        f"| {r['beta_deg']:.2f}° | – | – | – | – | {_fmt(th, '.3f')} "
                        f"| – | {r['failures']} |"
                    )
                    continue
                L.append(
                    f"| {r['beta_deg']:.2f}° | {r['std_px']:.3f} | {r['rms_px']:.3f} "
                    f"| {r['mean_sigma_px']:.3f} | {100 * r['coverage']:.0f} % "
                    f"| {_fmt(th, '.3f')} "
                    f"| {_fmt(r['std_px'] / s0 if s0 else None, '.3f')} "
                    f"| {r['failures']} |"
                )
            if beta.get("fixed_parabola_min_beta_deg") is not None:
                L += [
                    "",
                    "Minimum of a parabola fitted to the measured std: "
                    f"{beta['fixed_parabola_min_beta_deg']:.1f}°; smallest measured "
                    f"std at {beta['fixed_argmin_measured_std_beta_deg']:.1f}°; β* = "
                    f"{beta['beta_star_deg']:.2f}°.",
                ]
        L.append("")
    runs = report.get("stage_runs", {})
    if runs:
        L += [
            "## Provenance of each stage",
            "",
            "| stage | run at (UTC) | commit | calibrator sources | seconds |",
            "| --- | --- | --- | --- | --- |",
        ]
        L += [
            f"| {k} | {v.get('date_utc')}{_cached_note(v.get('cached_trials'))} "
            f"| `{v.get('git_commit')}` "
            f"| `{v.get('calibrator_fingerprint')}` | {_fmt(v.get('seconds'), '.0f')} |"
            for k, v in runs.items()
        ]
        L.append("")
    if report.get("figures"):
        L += ["## Figures", ""] + [f"![{n}]({n})" for n in report["figures"]] + [""]
    if report.get("errors"):
        L += ["## Stages that failed", ""]
        L += [f"- {k}: {v}" for k, v in report["errors"].items()] + [""]
    return "\n".join(L)


# --- the driver ---


def run_study(cfg: StudyConfig) -> dict:
    """Run the configured stages, write ``report.json``, ``report.md`` and the
    figures into ``cfg.out_dir``.

    A stage that raises a FocalgridError is recorded in ``errors`` and the others
    still run.

    Returns:
        dict: the report.
    """
    from ..calib.errors import FocalgridError

    t0 = time.perf_counter()
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    previous = read_json(cfg.out_dir / "report.json") or {}
    report: dict[str, Any] = {
        "schema": "focalgrid.study/1",
        "quick": cfg.quick,
        "samples": cfg.samples,
        "seed": cfg.seed,
        "config": {
            k: v for k, v in asdict(cfg).items() if k not in ("out_dir", "cameras")
        },
        "cameras": [asdict(c) for c in cfg.cameras],
        "machine": machine_info(),
        "errors": {},
    }
    funcs = {
        "lens": stage_lens,
        "noise": stage_noise,
        "claim": stage_claim,
        "beta": stage_beta,
    }
    # Stages not run this time are kept from the previous report of the same mode,
    # with their own provenance (``stage_runs``).
    if previous.get("quick") == cfg.quick and set(cfg.stages) != set(STAGES):
        for name in STAGES:
            if name not in cfg.stages and name in previous:
                report[name] = previous[name]
                run = previous.get("stage_runs", {}).get(name)
                report.setdefault("stage_runs", {})[name] = run or _stage_run(
                    previous.get("machine", {}),
                    previous.get("stage_seconds", {}).get(name),
                )
                if name in previous.get("errors", {}):
                    report["errors"][name] = previous["errors"][name]
    for name in STAGES:
        if name not in cfg.stages:
            continue
        ts = time.perf_counter()
        _CACHED_TRIALS.clear()
        try:
            report[name] = funcs[name](cfg)
        except FocalgridError as exc:
            report["errors"][name] = f"{type(exc).__name__}: {exc}"
            print(f"focalgrid study: stage {name} failed: {exc}", file=sys.stderr)
        report.setdefault("stage_seconds", {})[name] = round(
            time.perf_counter() - ts, 1
        )
        report.setdefault("stage_runs", {})[name] = _stage_run(
            {**report["machine"], "calibrator_fingerprint": calibrator_fingerprint()},
            report["stage_seconds"][name],
        )
        cached = _cache_provenance(_CACHED_TRIALS)
        if cached:
            report["stage_runs"][name]["cached_trials"] = cached
        # A partial report after every stage: an interrupted study still shows
        # what it measured.
        report["seconds"] = round(time.perf_counter() - t0, 1)
        report["complete"] = False
        _write_report(report, cfg.out_dir)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    report["complete"] = True
    _write_report(report, cfg.out_dir)
    return report


def _stage_run(machine: dict, seconds) -> dict:
    return {
        "date_utc": machine.get("date_utc"),
        "git_commit": machine.get("git_commit"),
        "calibrator_fingerprint": machine.get("calibrator_fingerprint"),
        "seconds": seconds,
    }


def _write_report(report: dict, out_dir: Path) -> None:
    report["figures"] = write_figures(report, out_dir)
    _write_json(out_dir / "report.json", report)
    (out_dir / "report.md").write_text(format_report(report))


def config_from_args(args) -> StudyConfig:
    """A :class:`StudyConfig` from :func:`calib.commands.study.add_arguments`."""
    from ..calib.errors import InputError

    stages = tuple(s.strip() for s in (args.stages or ",".join(STAGES)).split(","))
    bad = [s for s in stages if s not in STAGES]
    if bad:
        raise InputError(f"unknown stage(s) {bad}; choose from {list(STAGES)}")
    out = args.out or ("renders/verify/quick" if args.quick else "renders/verify")
    return make_config(
        out,
        quick=args.quick,
        stages=stages,
        trials=args.trials,
        samples=args.samples,
        render_seeds=getattr(args, "render_seeds", None),
        seed=args.seed,
        opencv=False if args.no_opencv else None,
        cache=Path(args.cache) if args.cache else None,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (the options after Blender's ``--``), run, print a summary."""
    import argparse

    from ..calib.commands.study import add_arguments
    from ..calib.errors import FocalgridError

    parser = argparse.ArgumentParser(
        prog="addon/study.py",
        description="The focalgrid verification study (renders, Monte Carlo, report).",
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cfg = config_from_args(args)
        report = run_study(cfg)
    except FocalgridError as exc:
        print(f"focalgrid study: error: {exc}", file=sys.stderr)
        return 2
    print(f"report: {cfg.out_dir / 'report.md'} ({report['seconds']:.0f} s)")
    return 1 if report["errors"] else 0


# --- running as a script ---


def _script_main() -> int:
    import importlib
    import importlib.util

    here = Path(__file__).resolve().parent
    spec = importlib.util.spec_from_file_location(
        "_focalgrid_verify_script", here / "verify.py"
    )
    vmod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = vmod  # dataclasses look their module up
    spec.loader.exec_module(vmod)  # stdlib only at module level
    argv = vmod._script_argv(list(sys.argv))
    pkg = vmod._load_package(False)
    study = importlib.import_module(pkg.__name__ + ".addon.study")
    return study.main(argv)


if __name__ == "__main__":
    sys.exit(_script_main())
