"""study/renderer.py: the Renderer protocol the study is handed. The Blender
renderer (addon/study_render.py) and the test suite's stand-ins implement each of
its methods with its parameters, so that the study calls them all alike."""

from __future__ import annotations

import inspect

import pytest

from focalgrid.study.renderer import Renderer

METHODS = [
    name
    for name, fn in vars(Renderer).items()
    if inspect.isfunction(fn) and not name.startswith("_")
]


def _params(fn) -> list[tuple[str, object, object]]:
    sig = inspect.signature(fn)
    return [
        (p.name, p.kind, p.default) for p in sig.parameters.values() if p.name != "self"
    ]


def test_the_protocol_lists_what_the_study_asks():
    assert sorted(METHODS) == [
        "render_checkerboard",
        "render_grid",
        "verify_camera",
        "verify_optics",
        "version",
    ]
    for name in METHODS:
        if name == "version":
            continue
        kinds = [k for _, k, _ in _params(getattr(Renderer, name))]
        # (cam, out_dir), then keyword-only options
        assert kinds[:2] == [inspect.Parameter.POSITIONAL_OR_KEYWORD] * 2, name
        assert set(kinds[2:]) == {inspect.Parameter.KEYWORD_ONLY}, name


def test_the_synthetic_verify_optics_fits_the_protocol(verify_optics):
    """tests/study/conftest.py's stand-in, which the stage tests render with."""
    assert _params(verify_optics) == _params(Renderer.verify_optics)


@pytest.mark.blender
def test_the_blender_renderer_implements_every_method():
    from focalgrid.addon.study_render import BlenderRenderer

    for name in METHODS:
        impl = getattr(BlenderRenderer, name)
        assert _params(impl) == _params(getattr(Renderer, name)), name
