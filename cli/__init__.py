"""The ``focalgrid`` command line: ``focalgrid SUBCOMMAND [options]``.

The top floor of the package: it may use ``calib``, ``cad``, ``study`` and ``addon``,
and nothing below imports it. Each subcommand is a module of this package (see
``COMMANDS``) that defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``, imports nothing heavy at module level (so that ``focalgrid
--help`` stays fast), and calls the same public functions as the Blender operators.
Errors a user can cause exit with status 2 and one line on stderr, never a traceback.

Run it as ``focalgrid ...`` (the installed entry point), ``python -m focalgrid.cli
...``, or inside a Blender binary with ``blender -b -P cli/blender_entry.py --
...`` (see :mod:`.blender_entry`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..calib.core import FocalgridError

#: Subcommand name -> its module in this package.
COMMANDS: dict[str, str] = {
    "demo": ".demo",
    "theory": ".theory",
    "design": ".design",
    "calibrate": ".calibrate",
    "lens": ".lens",
    "fabricate": ".fabricate",
    "verify": ".verify",
    "study": ".study",
}


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="focalgrid",
        description=(
            "Focal length calibration with the optimal grid pattern of Kanatani & "
            "Maruyama (1995): design the pattern, fabricate it, render it in "
            "Blender and recover the focal length with a confidence interval."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name, __name__)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 check failed, 2 user error)."""
    for stream in (sys.stdout, sys.stderr):
        # Output has Greek letters and ±; never crash on an ASCII-only terminal.
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    from .common import join_negative_values, keep_freed_memory

    # a run of the command is a process of its own: reuse freed memory
    keep_freed_memory()
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(join_negative_values(parser, argv))
    try:
        return int(args._run(args) or 0)
    except FocalgridError as exc:
        print(f"focalgrid {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"focalgrid {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``| head``): stop quietly, as Unix tools do
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
