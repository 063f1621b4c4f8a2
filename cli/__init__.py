"""The ``focalgrid`` command line: ``focalgrid SUBCOMMAND [options]``.

The top floor of the package: it may use ``calib``, ``cad``, ``study`` and ``addon``,
and nothing below imports it. Each subcommand is a module of this package (see
``COMMANDS``) that defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``, imports nothing heavy at module level (so that ``focalgrid
--help`` stays fast), and calls the same public functions as the Blender operators.
Every failure a user or their machine can cause (a bad option value, an unreadable
input, a full disk, a closed pipe) exits with status 2 and one line on stderr,
``focalgrid COMMAND: error: ...``, never a traceback (:func:`.common.run_command`);
a bug keeps its traceback. Progress goes to stderr only when it is a terminal, or
with ``--progress``. ``docs/errors.md`` lists the limits and the refusals.

Run it as ``focalgrid ...`` (the installed entry point), ``python -m focalgrid.cli
...``, or inside a Blender binary with ``blender -b -P cli/blender_entry.py --
...`` (see :mod:`.blender_entry`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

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

#: The subcommands that read images, which get ``--max-pixels``.
IMAGE_COMMANDS = ("calibrate", "lens")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand (each option
    hardened against hostile values, :func:`.common.harden`)."""
    from .common import Parser, add_run_arguments, harden

    parser = Parser(
        prog="focalgrid",
        description=(
            "Focal length calibration with the optimal grid pattern of Kanatani & "
            "Maruyama (1995): design the pattern, fabricate it, render it in "
            "Blender and recover the focal length with a confidence interval."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parser.commands = {}
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name, __name__)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        add_run_arguments(p, images=name in IMAGE_COMMANDS)
        p.set_defaults(_run=module.run)
        parser.commands[name] = p
    harden(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 check failed, 2 user error,
    130 interrupted, 143 terminated)."""
    from .common import (
        fail,
        guard_streams,
        join_negative_values,
        keep_freed_memory,
        os_error_message,
        run_command,
    )

    guard_streams()
    # a run of the command is a process of its own: reuse freed memory
    keep_freed_memory()
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = parser.parse_args(join_negative_values(parser, argv))
    except SystemExit as exc:  # --help (0), or a bad option (2, its one line)
        return exc.code if isinstance(exc.code, int) else 2
    except OSError as exc:  # --help into a closed pipe
        return fail(None, os_error_message(exc))
    return run_command(args)
