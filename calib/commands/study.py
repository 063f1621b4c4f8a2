"""``focalgrid study``: the verification study (lens sweep, noise Monte Carlo, the
paper's claim, the β sweep, the OpenCV baseline) and its report.

Runs the add-on's script ``addon/study.py`` in a subprocess with the same Python
interpreter (which has the ``bpy`` module), or in a Blender binary given by
``--blender``. Results go to ``renders/verify/`` (``report.md``, ``report.json``,
``fig_*.png``; renders are cached in ``renders/verify/cache/`` so an interrupted
study resumes). ``--quick`` is the few-minute smoke test (two lenses, small frames,
few trials), written to ``renders/verify/quick/`` by default.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from .common import forward_argv, run_script, script_command

HELP = "run the verification study (renders, Monte Carlo, OpenCV baseline, report)"

#: The study script, relative to the package root.
SCRIPT = Path(__file__).resolve().parents[2] / "addon" / "study_script.py"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The study's options (shared by the CLI and ``addon/study.py``)."""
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
        help="comma-separated subset of lens,noise,claim,beta (default: all)",
    )
    a("--trials", type=int, default=None, help="Monte Carlo trials per condition")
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


#: (option, dest, kind) for forwarding parsed options to the script.
_FORWARD = [
    ("--quick", "quick", "flag"),
    ("--out", "out", "value"),
    ("--stages", "stages", "value"),
    ("--trials", "trials", "value"),
    ("--samples", "samples", "value"),
    ("--render-seeds", "render_seeds", "value"),
    ("--seed", "seed", "value"),
    ("--no-opencv", "no_opencv", "flag"),
    ("--cache", "cache", "value"),
]


def script_argv(args: argparse.Namespace) -> list[str]:
    """The script's options that reproduce ``args``."""
    return forward_argv(args, _FORWARD)


def command(args: argparse.Namespace) -> list[str]:
    """The subprocess command line for ``args``."""
    for name in ("trials", "samples", "render_seeds"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            raise InputError(f"--{name.replace('_', '-')} must be at least 1, got {v}")
    return script_command(SCRIPT, script_argv(args), args.blender)


def run(args: argparse.Namespace) -> int:
    """Run the study script; its exit status is this command's (0 all stages ran,
    1 a stage failed, 2 error)."""
    return run_script(SCRIPT, command(args), "study")
