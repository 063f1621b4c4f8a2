"""Run the ``focalgrid`` command line inside a Blender binary::

    blender -b -P cli/blender_entry.py -- verify --lens 35 --out renders/verify
    blender -b -P cli/blender_entry.py -- study --quick

(``focalgrid verify --blender PATH`` and ``focalgrid study --blender PATH`` run
exactly this.) Blender runs the file as a script, outside any package, so it
imports only the standard library and then *one* ``focalgrid`` package, the way
any user code would: ``focalgrid`` if it is importable in that Python, else the
installed extension ``bl_ext.<repo>.focalgrid`` (enabled if need be), and calls
that package's ``cli.main`` with the options after ``--``. It never loads the
files around it under a name of its own.

Exit status: the command's; 2 with one line on stderr when neither package is
there.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path


def script_argv(argv: list[str]) -> list[str]:
    """The command line's own arguments: after ``--`` when Blender ran the file
    (``blender -b -P blender_entry.py -- ...``), else everything after the script
    path (``python blender_entry.py ...``)."""
    if "--" in argv:
        return argv[argv.index("--") + 1 :]
    if any(a in ("-P", "--python") for a in argv):
        return []
    return argv[1:]


def installed_package():
    """The installed extension ``bl_ext.<repo>.focalgrid`` (enabled if it is not
    yet), or None when there is none (or no ``bpy`` to ask)."""
    try:
        import bpy  # first: it puts Blender's script modules on the path
    except ImportError:
        return None
    addon_utils = importlib.import_module("addon_utils")
    names = [
        m.__name__
        for m in addon_utils.modules()
        if m.__name__.startswith("bl_ext.")
        and m.__name__.rsplit(".", 1)[-1] == "focalgrid"
    ]
    if not names:
        return None
    name = names[0]
    if name not in bpy.context.preferences.addons:
        addon_utils.enable(name, default_set=True)
    return importlib.import_module(name)


def find_package():
    """``focalgrid`` if it is importable here, else the installed extension, else
    None."""
    try:
        return importlib.import_module("focalgrid")
    except ModuleNotFoundError as exc:
        if exc.name != "focalgrid":
            raise
    return installed_package()


def run_cli(package, argv: list[str]) -> int:
    """``package.cli.main(argv)``; 2 and one line on stderr if it has no ``cli``."""
    try:
        cli = importlib.import_module(package.__name__ + ".cli")
    except ModuleNotFoundError as exc:
        if exc.name != package.__name__ + ".cli":
            raise
        print(
            f"focalgrid: error: {package.__name__} has no command line "
            f"({package.__name__}.cli); install a current build of the extension",
            file=sys.stderr,
        )
        return 2
    return int(cli.main(argv) or 0)


def main(argv: list[str] | None = None) -> int:
    """Find the package and run its command line with ``argv`` (default: this
    process's arguments, see :func:`script_argv`)."""
    argv = script_argv(list(sys.argv)) if argv is None else list(argv)
    package = find_package()
    if package is None:
        print(
            "focalgrid: error: no focalgrid package in this Python: neither "
            "`import focalgrid` nor an installed extension bl_ext.*.focalgrid "
            "(see docs/extension.md)",
            file=sys.stderr,
        )
        return 2
    return run_cli(package, argv)


if __name__ == "__main__":
    # ``python cli/blender_entry.py``: the script's folder is sys.path[0]; its
    # modules (calibrate.py, lens.py, ...) must not shadow top-level ones.
    if (
        sys.path
        and Path(sys.path[0] or ".").resolve() == Path(__file__).parent.resolve()
    ):
        del sys.path[0]
    sys.exit(main())
