"""cad/solids.py: the plate and its inlaid strokes partition the plate's block,
the strokes' volume is their depth times the area the stroke polygons cover, the
diffuser and the plate sit where the design puts them, in the printable box's
pocket without touching it. Small design: fast."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from focalgrid.cad.poly import ccw, clip_convex, signed_area
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern

solids = pytest.importorskip("focalgrid.cad.solids")


@pytest.fixture(scope="module")
def design():
    return design_pattern(
        DesignParams(camera=Camera(500.0, 640, 360), lens_mm=35.0, sensor_width_mm=36.0)
    )


@pytest.fixture(scope="module")
def parts(design):
    return solids.plate_parts(design)


def _covered_area_mm2(design) -> float:
    """Area the stroke polygons cover: their areas less the crossings' (a stroke
    of one family overlaps only strokes of the other, in a convex quadrilateral
    each; cad.poly's exact clip)."""
    fam_a, fam_b = design.stroke_polygons()
    total = sum(abs(signed_area(p)) for p in (*fam_a, *fam_b))
    overlap = 0.0
    for a in fam_a:
        for b in fam_b:
            c = clip_convex(ccw(b), ccw(a))
            overlap += abs(signed_area(c)) if len(c) >= 3 else 0.0
    assert overlap > 0  # the families cross
    return total - overlap


def _bbox(shape) -> np.ndarray:
    b = shape.bounding_box()
    return np.array([[b.min.X, b.min.Y, b.min.Z], [b.max.X, b.max.Y, b.max.Z]])


def test_stroke_depth_is_at_most_half_the_plate():
    def plate(t):
        return SimpleNamespace(plate=SimpleNamespace(thickness_mm=t))

    assert solids.stroke_depth(plate(3.0)) == solids.STROKE_DEPTH_MM == 1.0
    assert solids.stroke_depth(plate(1.5)) == 0.75


def test_plate_and_strokes_partition_the_block(design, parts):
    body, strokes = parts
    pl = design.plate
    thk = pl.thickness_mm
    depth = solids.stroke_depth(design)
    block = pl.width_mm * pl.length_mm * thk
    assert body.volume + strokes.volume == pytest.approx(block, rel=1e-9)
    assert strokes.volume == pytest.approx(depth * _covered_area_mm2(design), rel=1e-9)
    np.testing.assert_allclose(
        _bbox(body), [[pl.x_min_mm, pl.y_min_mm, -thk], [pl.x_max_mm, pl.y_max_mm, 0]],
        atol=1e-6,
    )  # fmt: skip
    sb = _bbox(strokes)
    assert sb[0, 2] == pytest.approx(-depth) and sb[1, 2] == pytest.approx(0.0)
    assert (body.label, strokes.label) == ("plate", "strokes")
    assert tuple(strokes.color) == pytest.approx((*solids.STROKES_RGB, 1.0))


def _world(design, pts):
    T = np.asarray(design.T_world_plate)
    return np.asarray(pts) @ T[:3, :3].T + T[:3, 3]


def test_the_diffuser_sits_under_the_plate(design):
    d = solids.diffuser_sheet(design)
    pl = design.plate
    thk, t = pl.thickness_mm, solids.PRINT_DIFFUSER_MM
    assert d.volume == pytest.approx(pl.width_mm * pl.length_mm * t, rel=1e-9)
    corners = [
        (x, y, z)
        for x in (pl.x_min_mm, pl.x_max_mm)
        for y in (pl.y_min_mm, pl.y_max_mm)
        for z in (-thk, -thk - t)
    ]
    w = _world(design, corners)
    np.testing.assert_allclose(_bbox(d), [w.min(axis=0), w.max(axis=0)], atol=1e-6)
    assert d.label == "diffuser"


def test_the_plate_fits_the_printable_boxs_pocket(design, parts):
    box = solids.printable_box(design)
    assert box.label == "light_box" and box.volume > 0
    bb = _bbox(box)
    assert bb[0, 2] == pytest.approx(0.0, abs=1e-6)  # stands on the table
    rig = solids.rig(design, *parts, box)
    assert [c.label for c in rig.children] == [
        "light_box", "diffuser", "plate", "strokes",
    ]  # fmt: skip
    placed = {c.label: c for c in rig.children}
    # the plate in the world frame where the design says, its top face the pattern
    pl = design.plate
    corners = [
        (x, y, z)
        for x in (pl.x_min_mm, pl.x_max_mm)
        for y in (pl.y_min_mm, pl.y_max_mm)
        for z in (0.0, -pl.thickness_mm)
    ]
    w = _world(design, corners)
    np.testing.assert_allclose(
        _bbox(placed["plate"]), [w.min(axis=0), w.max(axis=0)], atol=1e-6
    )
    # in the pocket, clear of the box (the clearance all round)
    for part in ("plate", "diffuser"):
        assert (placed[part] & box).volume == pytest.approx(0.0, abs=1e-6), part
