"""focalgrid: focal length calibration with the optimal grid pattern.

The repository root is both the Python package ``focalgrid`` and the Blender extension
(next to ``blender_manifest.toml``). Nothing here imports ``bpy``: Blender calls
:func:`register` / :func:`unregister`, which import :mod:`.addon` lazily, so that
``focalgrid.calib`` and ``focalgrid.cad`` stay importable without Blender.
"""

__version__ = "0.1.0"


def register() -> None:
    """Register the Blender add-on (called by Blender)."""
    from .addon import register as _register

    _register()


def unregister() -> None:
    """Unregister the Blender add-on (called by Blender)."""
    from .addon import unregister as _unregister

    _unregister()
