"""The ``focalgrid`` command line: ``focalgrid SUBCOMMAND [options]``.

Subcommands live in their own modules (see ``COMMANDS``) and call the same public
functions as the Blender operators. Errors a user can cause exit with status 2 and
one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .errors import FocalgridError

#: Subcommand name -> module (relative to the ``focalgrid`` package).
COMMANDS: dict[str, str] = {
    "demo": ".calib.commands.demo",
    "theory": ".calib.commands.theory",
    "design": ".calib.commands.design",
    "calibrate": ".calib.commands.calibrate",
    "lens": ".calib.commands.lens",
    "fabricate": ".cad.command",
    "verify": ".calib.commands.verify",
    "study": ".calib.commands.study",
}

_PACKAGE = __package__.rsplit(".", 1)[0]  # "focalgrid" (or bl_ext.<repo>.focalgrid)


def _load(module: str):
    try:
        return importlib.import_module(module, _PACKAGE)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.endswith(module.rsplit(".", 1)[-1]):
            return None  # subcommand not built yet
        raise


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
        module = _load(module_name)
        if module is None:
            continue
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
    parser = build_parser()
    args = parser.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
