"""Property-based fuzzing of the design reader (issue 25): a valid design with
any one field replaced by a hostile value, removed, or the whole text cut or
nested, is read into a Design whose geometry is finite, or refused with
InputError: never another exception."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hostile import fuzz_settings, hostile_numbers
from hypothesis import given
from hypothesis import strategies as st

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core import InputError
from focalgrid.calib.pattern.design import Design, DesignParams, design_pattern

FUZZ = fuzz_settings(200)
numbers = hostile_numbers(10**25, [0, -0.0, 1e308, -1, 1])
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6),
        st.dictionaries(st.text(max_size=5), inner, max_size=4),
    ),
    max_leaves=20,
)


@pytest.fixture(scope="module")
def good() -> dict:
    cam = Camera(500.0, 320, 240)
    return json.loads(
        design_pattern(DesignParams(camera=cam, stroke_width_px=3.0)).to_json()
    )


def _paths(obj, prefix=()):
    """Every path into the object (keys and indices), the root excluded."""
    items = obj.items() if isinstance(obj, dict) else enumerate(obj)
    for k, v in items:
        yield (*prefix, k)
        if isinstance(v, (dict, list)):
            yield from _paths(v, (*prefix, k))


def _check(text: str) -> None:
    try:
        d = Design.from_json(text)
    except InputError:
        return
    assert isinstance(d, Design)
    for a in (d.T_cam_plate, d.T_world_plate, d.region_mm, d.crossings_mm):
        assert np.all(np.isfinite(a))
    assert all(
        math.isfinite(s.width0_mm) and s.width0_mm > 0
        for f in d.families
        for s in f.strokes
    )
    assert math.isfinite(d.distance_mm) and d.distance_mm > 0


@FUZZ
@given(data=st.data(), value=values, delete=st.booleans())
def test_one_field_replaced_or_removed(good, data, value, delete):
    paths = list(_paths(good))
    path = data.draw(st.sampled_from(paths))
    d = json.loads(json.dumps(good))
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    _check(json.dumps(d))


@FUZZ
@given(cut=st.integers(0, 4000), junk=st.text(max_size=20))
def test_cut_text(good, cut, junk):
    text = json.dumps(good)
    _check(text[: cut % (len(text) + 1)] + junk)


@FUZZ
@given(depth=st.integers(1, 300))
def test_nesting(good, depth):
    _check(
        json.dumps({**good, "extra": {"x": "[" * 0}}).replace(
            '"extra": {"x": ""}', '"extra": ' + '{"a":' * depth + "1" + "}" * depth
        )
    )
