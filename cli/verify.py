"""``focalgrid verify``: render the optimal rig in Blender and check the calibration.

Runs the add-on's headless script ``addon/verify.py`` in a subprocess with the same
Python interpreter (which has the ``bpy`` module), or with a Blender binary given by
``--blender``; the options below are the script's own (it reads them with this
module's :func:`add_arguments`). Exit status: 0 truth inside the interval, 1 outside,
2 error.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import forward_argv, parse_resolution, run_script, script_command

HELP = "render the optimal rig in Blender, calibrate the render, compare with the truth"

#: The headless script, relative to the package root.
SCRIPT = Path(__file__).resolve().parents[1] / "addon" / "verify.py"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The verification options (shared by the CLI and ``addon/verify.py``)."""
    a = parser.add_argument
    a("--lens", type=float, default=35.0, help="camera lens in mm (default 35)")
    a(
        "--sensor-width",
        type=float,
        default=36.0,
        help="sensor width in mm (default 36)",
    )
    a("--resolution", default="1920x1080", help="render size WxH (default 1920x1080)")
    a("--percentage", type=int, default=100, help="resolution percentage (default 100)")
    a("--shift-x", type=float, default=0.0, help="lens shift x (default 0)")
    a("--shift-y", type=float, default=0.0, help="lens shift y (default 0)")
    a("--samples", type=int, default=32, help="Cycles samples (default 32)")
    a("--lines", type=int, default=None, help="lines per family (default: automatic)")
    a("--stroke-width", type=float, default=4.0, help="stroke width in px (default 4)")
    a("--alpha", type=float, default=None, help="angle between families, deg (α*)")
    a("--beta", type=float, default=None, help="plate inclination, deg (optimal)")
    a("--confidence", type=float, default=0.95, help="interval confidence (0.95)")
    a("--out", default="renders/verify", help="output folder (default renders/verify)")
    a(
        "--engine",
        default="CYCLES",
        choices=["CYCLES", "BLENDER_EEVEE", "BLENDER_WORKBENCH"],
        help="render engine (default CYCLES)",
    )
    a("--seed", type=int, default=0, help="Cycles sampling seed (default 0)")
    a("--no-light-box", action="store_true", help="leave the light box out")
    a("--json", action="store_true", help="print the result JSON instead of text")
    a(
        "--use-installed",
        action="store_true",
        help="use the installed extension (bl_ext.*.focalgrid), not this checkout",
    )
    a(
        "--blender",
        default=None,
        metavar="PATH",
        help="run in this Blender binary (blender -b -P ...) instead of this Python",
    )


#: (option, dest, kind) for forwarding parsed options to the script.
_FORWARD = [
    ("--lens", "lens", "value"),
    ("--sensor-width", "sensor_width", "value"),
    ("--resolution", "resolution", "value"),
    ("--percentage", "percentage", "value"),
    ("--shift-x", "shift_x", "value"),
    ("--shift-y", "shift_y", "value"),
    ("--samples", "samples", "value"),
    ("--lines", "lines", "value"),
    ("--stroke-width", "stroke_width", "value"),
    ("--alpha", "alpha", "value"),
    ("--beta", "beta", "value"),
    ("--confidence", "confidence", "value"),
    ("--out", "out", "value"),
    ("--engine", "engine", "value"),
    ("--seed", "seed", "value"),
    ("--no-light-box", "no_light_box", "flag"),
    ("--json", "json", "flag"),
    ("--use-installed", "use_installed", "flag"),
]


def script_argv(args: argparse.Namespace) -> list[str]:
    """The script's options that reproduce ``args``."""
    return forward_argv(args, _FORWARD)


def command(args: argparse.Namespace) -> list[str]:
    """The subprocess command line for ``args``."""
    parse_resolution(args.resolution)  # fail early, with the CLI's message
    return script_command(SCRIPT, script_argv(args), args.blender)


def run(args: argparse.Namespace) -> int:
    """Run the verification script; its exit status is this command's."""
    return run_script(SCRIPT, command(args), "verification")
