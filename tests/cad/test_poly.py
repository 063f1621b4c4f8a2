"""cad/poly.py: exact 2-D polygon helpers against independent answers (areas of
regular polygons, matplotlib's point-in-path test, offsets of squares and regular
polygons, clips of rectangles)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath

from focalgrid.cad.poly import (
    ccw,
    clip_convex,
    cw,
    is_simple,
    offset_right,
    point_in_polygon,
    polygons_meet,
    signed_area,
    simplify,
)


def _regular(n: int, r: float = 1.0, centre=(0.0, 0.0)) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(a), np.sin(a)]) * r + centre  # counter-clockwise


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _star(n: int = 7) -> np.ndarray:
    a = np.pi * np.arange(2 * n) / n
    r = np.where(np.arange(2 * n) % 2 == 0, 10.0, 4.0)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


@pytest.mark.parametrize("n", [3, 5, 12])
def test_signed_area_of_regular_polygons(n):
    want = 0.5 * n * 2.5**2 * math.sin(2 * math.pi / n)
    p = _regular(n, 2.5, (7.0, -3.0))
    assert signed_area(p) == pytest.approx(want, rel=1e-12)
    assert signed_area(p[::-1]) == pytest.approx(-want, rel=1e-12)
    assert signed_area(ccw(p[::-1])) > 0 and signed_area(cw(p)) < 0
    np.testing.assert_array_equal(ccw(p), p)  # already counter-clockwise


def test_simplify_drops_repeated_and_collinear_vertices():
    p = np.array(
        [[0, 0], [5, 0], [5, 0], [10, 0], [10, 4], [10, 10], [0, 10], [0, 3]], float
    )
    out = simplify(p)
    assert sorted(map(tuple, out)) == [(0, 0), (0, 10), (10, 0), (10, 10)]
    assert signed_area(out) == pytest.approx(100.0)
    # a spike back along an edge is not "collinear and onward": kept
    spike = np.array([[0, 0], [10, 0], [5, 0], [5, 5]], float)
    assert len(simplify(spike)) == 4


def test_offset_right_of_squares_and_holes():
    sq = _rect(0, 0, 10, 10)  # counter-clockwise: right of travel is outside
    grown = offset_right(sq, 1.0)
    assert signed_area(grown) == pytest.approx(144.0)
    np.testing.assert_allclose(grown.min(axis=0), [-1, -1], atol=1e-12)
    assert signed_area(offset_right(sq, -1.0)) == pytest.approx(64.0)
    hole = cw(sq)  # clockwise: right of travel is inside the hole's material side
    assert signed_area(offset_right(hole, 1.0)) == pytest.approx(-64.0)
    # one distance per edge i -> i + 1: only the bottom edge moves down
    per_edge = offset_right(sq, np.array([2.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(per_edge.min(axis=0), [0, -2], atol=1e-12)
    assert signed_area(per_edge) == pytest.approx(120.0)


@pytest.mark.parametrize("n", [5, 8])
def test_offset_of_a_regular_polygon_is_mitred(n):
    """Every edge moves out by d: the apothem grows by d, the polygon scales by
    (a + d) / a about its centre."""
    p = _regular(n, 10.0)
    a = 10.0 * math.cos(math.pi / n)
    np.testing.assert_allclose(offset_right(p, 0.5), p * (a + 0.5) / a, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6))
def test_point_in_polygon_is_matplotlibs(seed):
    poly = _star()
    pts = np.random.default_rng(seed).uniform(-11, 11, (300, 2))
    want = MplPath(poly).contains_points(pts)
    np.testing.assert_array_equal(point_in_polygon(pts, poly), want)
    assert point_in_polygon(pts.reshape(15, 20, 2), poly).shape == (15, 20)


def test_clip_convex():
    a = _rect(0, 0, 10, 10)
    np.testing.assert_allclose(
        signed_area(clip_convex(a, _rect(5, -5, 20, 5))), 25.0, rtol=1e-12
    )
    assert clip_convex(a, _rect(20, 20, 30, 30)).shape == (0, 2)
    inner = _rect(2, 2, 3, 3)
    assert signed_area(clip_convex(inner, a)) == pytest.approx(1.0)
    # a non-convex subject clipped to a half: half the star (symmetric about y = 0)
    star = _star()
    half = clip_convex(star, _rect(-20, 0, 20, 20))
    assert signed_area(half) == pytest.approx(signed_area(star) / 2, rel=1e-9)


def test_polygons_meet():
    a = _rect(0, 0, 10, 10)
    assert polygons_meet(a, _rect(5, 5, 15, 15))  # edges cross
    assert polygons_meet(a, _rect(10, 0, 20, 10))  # share an edge
    assert polygons_meet(a, _rect(10, 10, 20, 20))  # touch at a corner
    assert not polygons_meet(a, _rect(10.001, 0, 20, 10))
    assert not polygons_meet(a, _rect(2, 2, 3, 3))  # inside, edges apart


def test_is_simple():
    assert is_simple(_rect(0, 0, 10, 10)) and is_simple(_star())
    bow_tie = np.array([[0, 0], [10, 10], [10, 0], [0, 10]], float)
    assert not is_simple(bow_tie)
    # the cavity of a box whose walls are too thick turns inside out: still
    # simple, but clockwise (why cad.solids checks the area as well)
    inverted = offset_right(ccw(_rect(0, 0, 10, 4)), -3.0)
    assert is_simple(inverted) and signed_area(inverted) < 0
