"""``focalgrid study``: the verification study (lens sweep, noise Monte Carlo, the
paper's claim, the β sweep, the OpenCV baseline) and its report.

Runs the study (:func:`study.run_study`, rendering with
:class:`addon.study_render.BlenderRenderer`) in this process, whose Python has the
``bpy`` module, or in a Blender binary given by ``--blender`` (``PATH -b -P
cli/blender_entry.py -- study ...``). Results go to ``renders/verify/``
(``report.md``, ``report.json``, ``fig_*.png``; renders are cached in
``renders/verify/cache/`` so an interrupted study resumes). ``--quick`` is the
few-minute smoke test (two lenses, small frames, few trials), written to
``renders/verify/quick/`` by default.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..calib.core import InputError
from .common import forward_argv, run_in_blender

HELP = "run the verification study (renders, Monte Carlo, OpenCV baseline, report)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The study's options."""
    a = parser.add_argument
    a("--quick", action="store_true", help="the smoke test: small frames, few trials")
    a(
        "--out",
        default=None,
        help="output folder (default renders/verify, or renders/verify/quick)",
    )
    a(
        "--stages",
        default=None,
        help="comma-separated subset of lens,noise,claim,beta,optics,camera "
        "(default: all)",
    )
    a("--trials", type=int, default=None, help="Monte Carlo trials per condition")
    a(
        "--optics-trials",
        type=int,
        default=None,
        help="Monte Carlo trials per condition of the optics stage (f-numbers, "
        "lens distortion; default 40, quick 4)",
    )
    a(
        "--camera-trials",
        type=int,
        default=None,
        help="Monte Carlo trials per condition of the camera pipeline stage "
        "(colour cameras: lateral CA, mosaics, sharpening, JPEG; default 32, "
        "quick 3)",
    )
    a("--samples", type=int, default=None, help="Cycles samples per render")
    a(
        "--render-seeds",
        type=int,
        default=None,
        help="renders (Cycles seeds) the noise study's trials cycle through "
        "(default 10, quick 2)",
    )
    a("--seed", type=int, default=None, help="Monte Carlo seed (default 2026)")
    a("--no-opencv", action="store_true", help="leave out the OpenCV baseline")
    a("--cache", default=None, help="cache folder (default OUT/cache)")
    a(
        "--blender",
        default=None,
        metavar="PATH",
        help="run in this Blender binary (blender -b -P ...) instead of this Python",
    )


#: (option, dest, kind) for forwarding parsed options to a Blender binary.
_FORWARD = [
    ("--quick", "quick", "flag"),
    ("--out", "out", "value"),
    ("--stages", "stages", "value"),
    ("--trials", "trials", "value"),
    ("--optics-trials", "optics_trials", "value"),
    ("--camera-trials", "camera_trials", "value"),
    ("--samples", "samples", "value"),
    ("--render-seeds", "render_seeds", "value"),
    ("--seed", "seed", "value"),
    ("--no-opencv", "no_opencv", "flag"),
    ("--cache", "cache", "value"),
]


def script_argv(args: argparse.Namespace) -> list[str]:
    """The options that reproduce ``args`` (without ``--blender``)."""
    return forward_argv(args, _FORWARD)


def _check(args: argparse.Namespace) -> None:
    for name in ("trials", "optics_trials", "camera_trials", "samples", "render_seeds"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            raise InputError(f"--{name.replace('_', '-')} must be at least 1, got {v}")


def command(args: argparse.Namespace) -> list[str]:
    """The ``--blender`` command line for ``args``."""
    from .common import blender_command

    _check(args)
    return blender_command(args.blender, ["study", *script_argv(args)])


def config_from_args(args: argparse.Namespace):
    """A :class:`study.StudyConfig` from the parsed options."""
    from ..study import STAGES, make_config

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
        optics_trials=getattr(args, "optics_trials", None),
        camera_trials=getattr(args, "camera_trials", None),
        samples=args.samples,
        render_seeds=getattr(args, "render_seeds", None),
        seed=args.seed,
        opencv=False if args.no_opencv else None,
        cache=Path(args.cache) if args.cache else None,
    )


def run(args: argparse.Namespace) -> int:
    """Run the study and print where its report is; 0 all stages ran, 1 a stage
    failed, 2 error."""
    _check(args)
    if args.blender:
        return run_in_blender(args.blender, ["study", *script_argv(args)])
    from ..addon.study_render import BlenderRenderer
    from ..study import run_study

    cfg = config_from_args(args)
    report = run_study(cfg, renderer=BlenderRenderer())
    print(f"report: {cfg.out_dir / 'report.md'} ({report['seconds']:.0f} s)")
    return 1 if report["errors"] else 0
