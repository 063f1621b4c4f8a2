"""Helpers shared by the subcommands: argument types (camera, sizes, points), option
forwarding, and running the command line in a Blender binary or the installed copy."""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from ..calib.core import InputError


def parse_resolution(text: str) -> tuple[int, int]:
    """``"1920x1080"`` -> (1920, 1080); raises InputError (at least 16x16)."""
    from ..calib.core import parse_pair

    w, h = parse_pair(
        str(text), int, f"resolution must look like 1920x1080, got {text!r}"
    )
    if w < 16 or h < 16:
        raise InputError(f"resolution must be at least 16x16, got {text!r}")
    return w, h


def resolution_arg(text: str) -> tuple[int, int]:
    """:func:`parse_resolution` for argparse's ``type=`` (its message, exit 2)."""
    try:
        return parse_resolution(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_point(text: str) -> tuple[float, float]:
    """'960.5,540' -> (960.5, 540.0)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a point must look like X,Y (pixels), got {text!r}"
        ) from None
    return x, y


def add_camera_arguments(p: argparse.ArgumentParser) -> None:
    """Camera options: --lens/--sensor-* or --focal-px, --resolution, --principal-point.

    Args:
        p (ArgumentParser): the subcommand's parser.
    """
    g = p.add_argument_group("camera (defaults: 35 mm lens, 36 mm sensor, 1920x1080)")
    g.add_argument("--lens", type=float, metavar="MM", help="lens focal length (mm)")
    g.add_argument(
        "--sensor-width",
        type=float,
        default=36.0,
        metavar="MM",
        help="sensor width (mm). Default 36",
    )
    g.add_argument(
        "--sensor-height",
        type=float,
        default=24.0,
        metavar="MM",
        help="sensor height (mm), for --sensor-fit VERTICAL. Default 24",
    )
    g.add_argument(
        "--sensor-fit",
        choices=("AUTO", "HORIZONTAL", "VERTICAL"),
        default="AUTO",
        help="Blender's sensor fit. Default AUTO",
    )
    g.add_argument(
        "--focal-px",
        type=float,
        metavar="PX",
        help="focal length in pixels (instead of --lens)",
    )
    g.add_argument(
        "--resolution",
        type=resolution_arg,
        default=(1920, 1080),
        metavar="WxH",
        help="frame size in pixels. Default 1920x1080",
    )
    g.add_argument(
        "--principal-point",
        type=parse_point,
        metavar="X,Y",
        help="principal point (pixels). Default: the frame centre",
    )


def add_process_arguments(p: argparse.ArgumentParser, *, kerf: bool = True) -> None:
    """The maker's process: --process, --nozzle-mm, --kerf-mm, --dpi, --adapt.

    Args:
        p (ArgumentParser): the subcommand's parser.
        kerf (bool): add --kerf-mm (``focalgrid fabricate`` has its own, which
            also sets the light box's kerf compensation).
    """
    g = p.add_argument_group(
        "process (the narrowest stroke must be at least the smallest feature)"
    )
    g.add_argument(
        "--process",
        choices=("fdm", "laser", "print"),
        help="how the pattern is made: fdm (nozzle), laser (kerf), print (dpi)",
    )
    g.add_argument(
        "--nozzle-mm",
        type=float,
        default=0.4,
        metavar="MM",
        help="FDM nozzle width, the smallest fdm feature. Default 0.4",
    )
    if kerf:
        g.add_argument(
            "--kerf-mm",
            type=float,
            default=0.15,
            metavar="MM",
            help="laser kerf (engraved line width), the smallest laser feature. "
            "Default 0.15",
        )
    g.add_argument(
        "--dpi",
        type=float,
        default=300.0,
        metavar="DPI",
        help="printer resolution; the smallest print feature is 2 dots. Default 300",
    )
    g.add_argument(
        "--adapt",
        choices=("plate", "strokes"),
        help="when a stroke is too narrow: enlarge the plate (and the distance) or "
        "widen the strokes. Default: refuse",
    )


def limits_from_args(args: argparse.Namespace):
    """The :class:`~..calib.pattern.MakerLimits` of the flags, or None."""
    from ..calib.pattern import MakerLimits

    if args.process is None:
        if args.adapt is not None:
            raise InputError("--adapt needs --process fdm, laser or print")
        return None
    return MakerLimits(
        args.process, nozzle_mm=args.nozzle_mm, kerf_mm=args.kerf_mm, dpi=args.dpi
    )


def camera_from_args(args: argparse.Namespace):
    """Build (Camera, lens_mm | None, sensor_width_mm | None) from the options."""
    from ..calib.camera import Camera, blender_intrinsics

    w, h = args.resolution
    if args.focal_px is not None and args.lens is not None:
        raise InputError("give --lens or --focal-px, not both")
    if args.focal_px is not None:
        return Camera(args.focal_px, w, h, args.principal_point), None, None
    lens = 35.0 if args.lens is None else args.lens
    intr = blender_intrinsics(
        lens,
        args.sensor_width,
        w,
        h,
        sensor_height_mm=args.sensor_height,
        sensor_fit=args.sensor_fit,
    )
    cam = Camera(intr.fx, w, h, args.principal_point)
    return cam, lens, args.sensor_width


def forward_argv(
    args: argparse.Namespace, table: list[tuple[str, str, str]]
) -> list[str]:
    """The script options that reproduce ``args``.

    Args:
        args (Namespace): the parsed options.
        table (list): (option, dest, kind) rows; kind is "flag" or "value".

    Returns:
        list[str]: e.g. ["--lens", "35", "--json"].
    """
    out: list[str] = []
    for opt, dest, kind in table:
        v = getattr(args, dest, None)
        if kind == "flag":
            if v:
                out.append(opt)
        elif v is not None:
            out += [opt, str(v)]
    return out


#: The script a Blender binary runs: ``blender -b -P BLENDER_ENTRY -- COMMAND ...``.
BLENDER_ENTRY = Path(__file__).resolve().with_name("blender_entry.py")


def blender_command(blender: str, argv: list[str]) -> list[str]:
    """The command line running ``focalgrid ARGV`` inside the Blender binary
    ``blender`` (``blender -b -P cli/blender_entry.py -- ARGV``)."""
    return [blender, "-b", "-P", str(BLENDER_ENTRY), "--", *argv]


def run_in_blender(blender: str, argv: list[str]) -> int:
    """Run ``focalgrid ARGV`` in the Blender binary ``blender``; its exit status."""
    return subprocess.run(blender_command(blender, argv), check=False).returncode


def is_installed_copy() -> bool:
    """True when this command line is the installed extension's
    (``bl_ext.<repo>.focalgrid.cli``)."""
    return __package__.startswith("bl_ext.")


def run_installed(argv: list[str], command: str) -> int:
    """Run ``focalgrid ARGV`` with the installed extension's copy of the package
    (``--use-installed``) in this process; its exit status (1 and one line on
    stderr when there is none)."""
    from .blender_entry import installed_package, run_cli

    package = installed_package()
    if package is None:
        print(
            f"focalgrid {command}: error: no installed bl_ext.*.focalgrid",
            file=sys.stderr,
        )
        return 1
    return run_cli(package, argv)


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Every long option of ``parser`` and its subcommands that takes exactly one
    value (``nargs`` unset)."""
    out: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _value_options(sub)
        elif action.nargs is None and action.option_strings:
            out |= {s for s in action.option_strings if s.startswith("--")}
    return out


def join_negative_values(
    parser: argparse.ArgumentParser, argv: Sequence[str]
) -> list[str]:
    """``--distortion -0.27,-0.04`` -> ``--distortion=-0.27,-0.04``.

    argparse reads a value that starts with ``-`` and is not a plain number (a list
    such as ``-0.27,-0.04`` or ``-3,5``) as an option, so the space form of an
    option given a negative first value fails with "expected one argument". Joining
    the option and a value that starts with a minus followed by a digit or a point
    makes both forms work for every option that takes one value.
    """
    import re

    takes_value = _value_options(parser)
    negative = re.compile(r"^-(\d|\.\d)")
    args = list(argv)
    out: list[str] = []
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--":
            out.extend(args[i:])
            break
        if a in takes_value and i + 1 < len(args) and negative.match(args[i + 1]):
            out.append(f"{a}={args[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


#: glibc's mallopt parameters and the values :func:`keep_freed_memory` sets:
#: freed memory is kept until 1 GiB is free at the top of the heap, and blocks
#: up to 32 MiB (glibc's largest threshold) come from the heap, not a fresh map.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_TRIM_BYTES, _MMAP_BYTES = 1 << 30, 1 << 25


def keep_freed_memory() -> bool:
    """Have this process's allocator keep the memory it frees (glibc on Linux
    only; elsewhere nothing changes). Returns whether it was set.

    By default glibc hands large freed blocks back to the kernel and maps each
    large block afresh, so a calibration's numpy temporaries (several MB each,
    allocated and freed every frame) are faulted in page by page again on every
    frame of a video: about a sixth of a streamed 1920x1080 frame's time on the
    machines measured (``benchmarks/speed.md``). Kept, they are reused. The
    price is that the process holds on to its peak memory (a few hundred MB on
    4K frames) until it exits, which suits a command that runs and ends; a
    long-lived host (Blender) is left to its own settings."""
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    trim = mallopt(_M_TRIM_THRESHOLD, _TRIM_BYTES)
    mmap = mallopt(_M_MMAP_THRESHOLD, _MMAP_BYTES)
    return bool(trim and mmap)
