"""The verification study's driver: runs the configured stages with a renderer and
writes ``report.json``, ``report.md`` and the figures.

Stages (:data:`study.config.STAGES`):

``lens``
    the lens sweep: 18-135 mm on a 36 mm sensor at 1920×1080, plus a 4:3 frame, a
    portrait frame and a lens-shifted camera; each rendered clean and calibrated
    by the renderer's ``verify_camera`` (``focalgrid verify``'s pipeline). Also
    measures the render's own sampling noise (two Cycles seeds of one
    configuration).
``noise``
    the Monte Carlo on one clean render (35 mm, the first frame): Gaussian noise,
    blur, JPEG and a backlight gradient, seeded; RMS error, mean predicted σ and
    the coverage of the 95 % interval per condition. The OpenCV baseline (a
    checkerboard of the plate's width, rendered with the same camera at its own best
    tilt, found in a small pre-study) is degraded with the *same* random draws and
    timed side by side, trial by trial.
``claim``
    the paper's claim: the optimal grid (α*, β*) against the square grid (90°, its
    own optimal β), same camera, distance, lines per family, stroke width, margin
    and noise; measured std ratio against the predicted 0.884.
``beta``
    the pose: the optimal grid rendered at several β (same distance and N); the
    measured error curve and its minimum against β* = 49.1°.
``camera``
    a colour camera's pipeline (calib/synth/camera.py) on the noise study's
    renders, each effect alone and all together, calibrated on green and on
    luma: bias, z and coverage per condition.
``optics``
    real optics: an f-number sweep (f/2.8-f/22, depth of field at the design's
    balanced focus) and radial distortion k1 ∈ {−0.2, −0.1, +0.1} with k2,
    rendered through the lens and estimated; each condition's clean render
    verified, then a seeded Monte Carlo of 1 % sensor noise (coverage, error,
    k1's error).
``asmade``
    the pattern as made: prints with an x/y scale mismatch, a skew and a bow
    rendered (the strokes moved by ``calib.pattern.print_points``), calibrated
    with the designed angle, and their f shift against the design's fabrication
    error budget (within 10 % wherever the predicted shift is at least 5σ).

Renders are cached under ``<out>/cache/<hash of the configuration>/`` and each
Monte Carlo condition's trials under ``<out>/cache/mc-<hash>.json``, so an
interrupted study resumes where it stopped.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from typing import Any

from ..calib.core import read_json
from .cache import (
    CACHED_TRIALS,
    cache_provenance,
    calibrator_fingerprint,
    machine_info,
    stage_run,
)
from .config import STAGES, StudyConfig
from .renderer import Renderer
from .report import write_report
from .stages import (
    stage_asmade,
    stage_beta,
    stage_camera,
    stage_claim,
    stage_lens,
    stage_noise,
    stage_optics,
)

#: Each stage's function: (cfg, renderer) -> a result with ``to_dict()``.
STAGE_FUNCTIONS = {
    "lens": stage_lens,
    "noise": stage_noise,
    "claim": stage_claim,
    "beta": stage_beta,
    "optics": stage_optics,
    "asmade": stage_asmade,
    "camera": stage_camera,
}


def _new_report(cfg: StudyConfig, renderer: Renderer) -> dict[str, Any]:
    return {
        "schema": "focalgrid.study/1",
        "quick": cfg.quick,
        "samples": cfg.samples,
        "seed": cfg.seed,
        "config": {
            k: v for k, v in asdict(cfg).items() if k not in ("out_dir", "cameras")
        },
        "cameras": [asdict(c) for c in cfg.cameras],
        "machine": machine_info(blender=renderer.version()),
        "errors": {},
    }


def _keep_previous(report: dict, previous: dict, cfg: StudyConfig) -> None:
    """Stages not run this time are kept from the previous report of the same
    mode, with their own provenance (``stage_runs``)."""
    if previous.get("quick") != cfg.quick or set(cfg.stages) == set(STAGES):
        return
    for name in STAGES:
        if name not in cfg.stages and name in previous:
            report[name] = previous[name]
            run = previous.get("stage_runs", {}).get(name)
            report.setdefault("stage_runs", {})[name] = run or stage_run(
                previous.get("machine", {}),
                previous.get("stage_seconds", {}).get(name),
            )
            if name in previous.get("errors", {}):
                report["errors"][name] = previous["errors"][name]


def _run_stage(report: dict, name: str, cfg: StudyConfig, renderer: Renderer):
    """Run one stage into ``report`` (its section, or its error), with its
    time and provenance."""
    from ..calib.core import FocalgridError

    ts = time.perf_counter()
    CACHED_TRIALS.clear()
    try:
        report[name] = STAGE_FUNCTIONS[name](cfg, renderer).to_dict()
    except FocalgridError as exc:
        report["errors"][name] = f"{type(exc).__name__}: {exc}"
        print(f"focalgrid study: stage {name} failed: {exc}", file=sys.stderr)
    report.setdefault("stage_seconds", {})[name] = round(time.perf_counter() - ts, 1)
    report.setdefault("stage_runs", {})[name] = stage_run(
        {**report["machine"], "calibrator_fingerprint": calibrator_fingerprint()},
        report["stage_seconds"][name],
    )
    cached = cache_provenance(CACHED_TRIALS)
    if cached:
        report["stage_runs"][name]["cached_trials"] = cached


def run_study(cfg: StudyConfig, *, renderer: Renderer) -> dict:
    """Run the configured stages, write ``report.json``, ``report.md`` and the
    figures into ``cfg.out_dir``.

    A stage that raises a FocalgridError is recorded in ``errors`` and the others
    still run. A partial report is written after every stage.

    Args:
        cfg (StudyConfig): what to run (:func:`study.make_config`).
        renderer (Renderer): makes the renders the cache lacks (in Blender:
            ``addon.study_render.BlenderRenderer()``).

    Returns:
        dict: the report (report.json's content).
    """
    t0 = time.perf_counter()
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    previous = read_json(cfg.out_dir / "report.json") or {}
    report = _new_report(cfg, renderer)
    _keep_previous(report, previous, cfg)
    for name in STAGES:
        if name not in cfg.stages:
            continue
        _run_stage(report, name, cfg, renderer)
        # A partial report after every stage: an interrupted study still shows
        # what it measured.
        report["seconds"] = round(time.perf_counter() - t0, 1)
        report["complete"] = False
        write_report(report, cfg.out_dir)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    report["complete"] = True
    write_report(report, cfg.out_dir)
    return report
