"""focalgrid: focal length calibration with the optimal grid pattern.

The repository root is both the Python package ``focalgrid`` and the Blender extension
(next to ``blender_manifest.toml``). Nothing here imports ``bpy`` at module level:
Blender calls :func:`register` / :func:`unregister`, which import :mod:`.addon` and
``bpy`` lazily, so that ``focalgrid.calib`` and ``focalgrid.cad`` stay importable
without Blender.

This extension root is the one place that wires the rooms together for Blender:
besides the add-on (:mod:`.addon`) it registers Blender's own command-line command
``blender -c focalgrid ...`` (:data:`CLI_COMMAND`, ``bpy.utils.register_cli_command``),
whose handler runs the top floor's ``cli.main``; the add-on itself may not import
the command line (``tests/test_layering.py``).
"""

__version__ = "0.1.0"

#: ``blender -c focalgrid <command> ...`` (Blender 4.2+).
CLI_COMMAND = "focalgrid"

_cli_handle = None


def cli_command(argv: list[str]) -> int:
    """``blender -c focalgrid ARGS``: the ``focalgrid`` command line run with ARGS
    (the same options, output and exit status as ``focalgrid ARGS``).

    Args:
        argv (list[str]): the arguments after ``-c focalgrid``.

    Returns:
        int: the exit status (0, 1 for a failed verification, 2 for an error).
    """
    from .cli import main

    try:
        return int(main(list(argv)) or 0)
    except SystemExit as exc:  # argparse: --help, or a usage error
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)


def register() -> None:
    """Register the Blender add-on and ``blender -c focalgrid`` (called by
    Blender)."""
    global _cli_handle
    import bpy

    from .addon import register as _register

    _register()
    register_cli = getattr(bpy.utils, "register_cli_command", None)
    if register_cli is not None and _cli_handle is None:
        _cli_handle = register_cli(CLI_COMMAND, cli_command)


def unregister() -> None:
    """Unregister ``blender -c focalgrid`` and the add-on (called by Blender)."""
    global _cli_handle
    import bpy

    from .addon import unregister as _unregister

    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    _unregister()
