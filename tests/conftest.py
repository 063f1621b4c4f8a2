"""Shared fixtures.

Tests marked ``@pytest.mark.blender`` start from a fresh file: an autouse fixture
runs ``bpy.ops.wm.read_homefile(app_template="")`` before each of them.
"""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _blender_fresh_file(request):
    """Reset Blender's file before every test marked ``blender``."""
    if request.node.get_closest_marker("blender") is None:
        yield
        return
    import bpy

    bpy.ops.wm.read_homefile(app_template="")
    yield


@pytest.fixture
def focalgrid_addon():
    """The dev-tree add-on, registered for the test and unregistered after it.

    Yields:
        module: ``focalgrid.addon``.
    """
    import focalgrid.addon

    focalgrid.addon.register()
    try:
        yield focalgrid.addon
    finally:
        focalgrid.addon.unregister()
