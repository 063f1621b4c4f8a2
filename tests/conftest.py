"""Shared fixtures.

Tests marked ``@pytest.mark.blender`` start from a fresh file: an autouse fixture
runs ``bpy.ops.wm.read_homefile(app_template="")`` before each of them.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

_ADDON_TESTS = Path(__file__).resolve().parent / "addon"


def pytest_collection_modifyitems(config, items):
    """With ``FOCALGRID_BLENDER_TESTS_ONLY=1`` (``./scripts/test --bpy VERSION``
    without test paths), keep only the Blender tests: ``tests/addon`` and the tests
    marked ``blender`` elsewhere."""
    if os.environ.get("FOCALGRID_BLENDER_TESTS_ONLY") != "1":
        return
    keep, drop = [], []
    for item in items:
        in_addon = _ADDON_TESTS in Path(str(item.path)).resolve().parents
        blender = item.get_closest_marker("blender") is not None
        (keep if in_addon or blender else drop).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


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
