"""The printed light box split for a print bed: every part fits, and the parts'
union is the unsplit box (build123d: export, re-import, volume and bounding box)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from stlfile import stl_triangles

from focalgrid.cad.bedsplit import (
    DOVETAIL_DEPTH_MM,
    JOINT_CLEARANCE_MM,
    fits_bed,
    plan_split,
)
from focalgrid.cad.poly import point_in_polygon
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, default_camera, design_pattern

build123d = pytest.importorskip("build123d")


@settings(max_examples=40, deadline=None)
@given(
    w=st.floats(50, 900),
    d=st.floats(50, 900),
    bed=st.tuples(st.floats(120, 400), st.floats(120, 400)),
)
def test_the_cells_partition_the_footprint_and_fit_the_bed(w, d, bed):
    plan = plan_split((-w / 2, w / 2, 0.0, d), bed)
    rng = np.random.default_rng(1)
    pts = rng.uniform([-w / 2, 0], [w / 2, d], size=(2000, 2))
    hits = np.zeros(len(pts), dtype=int)
    for cell in plan.cells:
        hits += point_in_polygon(pts, cell)
        inside = np.clip(cell, [-w / 2, 0], [w / 2, d])
        assert fits_bed(tuple(np.ptp(inside, axis=0)), bed)
    assert np.all(hits == 1)  # every point in exactly one part
    n = len(plan.cells)
    assert n == (len(plan.x_cuts) + 1) * (len(plan.y_cuts) + 1)
    # a footprint that fits the bed either way round is not cut
    if max(w, d) <= min(bed):
        assert n == 1


def test_a_bed_too_small_is_refused():
    with pytest.raises(InputError, match="cannot be split"):
        plan_split((0, 300, 0, 150), (10, 10))


@pytest.fixture(scope="module")
def fab(tmp_path_factory):
    from focalgrid.cad import FabricationOptions, fabricate

    cam, lens, sensor = default_camera()
    design = design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )
    out = tmp_path_factory.mktemp("split") / "out"
    fabricate(
        design, out, FabricationOptions(formats=["step", "stl"], bed_mm="220x220")
    )
    return out


@pytest.mark.slow
def test_every_printed_part_fits_and_their_union_is_the_box(fab):
    manifest = json.loads((fab / "fabrication.json").read_text())
    info = manifest["printed_parts"]
    assert info["bed_mm"] == [220.0, 220.0] and info["joint"] == "dovetail"
    n = len(info["parts"])
    assert n == 2  # the 306 mm box: two parts, cut at x = 0
    box = build123d.import_step(fab / "lightbox_printed.step")
    box_bb = box.bounding_box()
    parts = [
        build123d.import_step(fab / f"lightbox_part{i + 1}.step") for i in range(n)
    ]
    for p in parts:
        bb = p.bounding_box()
        assert fits_bed((bb.size.X, bb.size.Y), (220.0, 220.0))
    union = parts[0].fuse(*parts[1:])
    assert union.volume == pytest.approx(box.volume, rel=1e-3)
    assert sum(p.volume for p in parts) == pytest.approx(box.volume, rel=1e-3)
    # they only lose the joints' clearance, and do not overlap
    assert sum(p.volume for p in parts) < box.volume
    common = parts[0] & parts[1]
    assert common is None or common.volume == pytest.approx(0.0, abs=1e-3)
    assert (box - union).volume == pytest.approx(box.volume - union.volume, abs=1.0)
    ub = union.bounding_box()
    for a, b in ((ub.min, box_bb.min), (ub.max, box_bb.max)):
        assert (a.X, a.Y, a.Z) == pytest.approx((b.X, b.Y, b.Z), abs=1e-3)
    # the STL of each part is the STEP's solid
    for i, p in enumerate(parts):
        tri = stl_triangles(fab / f"lightbox_part{i + 1}.stl")
        vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
        assert vol / 6 == pytest.approx(p.volume, rel=2e-4)
        lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
        assert fits_bed(tuple(hi[:2] - lo[:2]), (220.0, 220.0))
    assert info["one_piece_volume_mm3"] == pytest.approx(box.volume, rel=1e-6)
    assert JOINT_CLEARANCE_MM > 0


@pytest.mark.slow
def test_without_clearance_the_parts_are_exactly_the_box():
    from focalgrid.cad import bedsplit, solids

    cam, _, _ = default_camera()
    box = solids.printable_box(design_pattern(DesignParams(camera=cam)))
    plan, parts = bedsplit.split_box(box, (220.0, 220.0), clearance_mm=0.0)
    assert len(parts) == 2 and plan.x_cuts == pytest.approx((0.0,), abs=1e-9)
    assert sum(p.volume for p in parts) == pytest.approx(box.volume, rel=1e-9)
    assert (box - parts[0].fuse(parts[1])).volume == pytest.approx(0.0, abs=1e-3)
    # the dovetails interlock: part 1 reaches past the cut into part 2's side
    b0, b1 = (p.bounding_box() for p in parts)
    assert b0.max.X == pytest.approx(DOVETAIL_DEPTH_MM, abs=1e-6)
    assert b1.min.X == pytest.approx(0.0, abs=1e-6)
