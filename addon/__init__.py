"""The Blender add-on: a sidebar panel (3D View → N → focalgrid), four operators, the
``File › Import › focalgrid camera`` entry (``camera_import``), the lens keyframed
from a per-frame CSV (``zoom``), a Movie Clip's tracking camera (``clip``: Calibrate
Clip and the Movie Clip Editor's panel) and one PropertyGroup at ``Scene.focalgrid``.

Modules register in the order of :data:`MODULES` (properties first, the panel last)
and unregister in reverse. Only this package imports ``bpy``; it calls the pure
``calib`` / ``cad`` code through relative imports, so it works the same from the
repository (``focalgrid.addon``) and installed (``bl_ext.<repo>.focalgrid.addon``).
"""

from __future__ import annotations

import importlib

#: Sub-modules with register()/unregister(), in registration order.
MODULES = ("props", "operators", "camera_import", "zoom", "clip", "panel")


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in MODULES]


def register() -> None:
    """Register every module in order."""
    for module in _modules():
        module.register()


def unregister() -> None:
    """Unregister every module in reverse order."""
    for module in reversed(_modules()):
        module.unregister()
