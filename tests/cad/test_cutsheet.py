"""cad/cutsheet.py: a label placed inside its panel clear of the edges and holes
(smaller when it must be, none when it cannot fit), a sheet's cut wires and
engraved labels, and the SVG and DXF files: the SVG exactly the sheet in mm, the
DXF's cut outlines closed polylines through the placed panel's vertices."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from focalgrid.cad.lightbox import Circle, Panel, Placement
from focalgrid.cad.poly import cw, point_in_polygon, polygons_meet

cutsheet = pytest.importorskip("focalgrid.cad.cutsheet")
ezdxf = pytest.importorskip("ezdxf")


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _panel(name="SIDE L", w=120.0, h=60.0, holes=(), circles=()) -> Panel:
    outline = _rect(0, 0, w, h)
    return Panel(name, outline, list(holes), list(circles), np.eye(4), outline)


def _box(lab) -> np.ndarray:
    w, h = 0.62 * lab.size * len(lab.text) + lab.size, 1.6 * lab.size
    x, y = lab.centre
    return _rect(x - w / 2, y - h / 2, x + w / 2, y + h / 2)


def test_a_label_goes_near_the_middle_clear_of_a_hole():
    hole = cw(_rect(40, 20, 80, 40))  # right in the middle
    p = _panel(holes=[hole], circles=[Circle((20.0, 30.0), 4.0)])
    lab = cutsheet.place_label(p, "SIDE L")
    assert lab is not None and lab.size == cutsheet.LABEL_MM
    box = _box(lab)
    assert np.all(point_in_polygon(box, p.outline))
    assert not polygons_meet(box, p.outline) and not polygons_meet(box, hole)
    assert not np.any(point_in_polygon(box, hole))
    assert not np.any(point_in_polygon(hole, box))
    # clear of the round hole by its radius and a millimetre
    cx, cy = 20.0, 30.0
    nx, ny = np.clip(cx, box[0, 0], box[1, 0]), np.clip(cy, box[0, 1], box[2, 1])
    assert np.hypot(nx - cx, ny - cy) > 4.0 + 1.0
    free = cutsheet.place_label(_panel(), "SIDE L")
    assert free.centre == pytest.approx((60.0, 30.0), abs=3.0)  # the middle


def test_a_label_shrinks_or_is_left_out():
    narrow = _panel(w=55.0, h=8.0)  # 6 mm text (9.6 mm tall) does not fit; 3.6 does
    lab = cutsheet.place_label(narrow, "FRONT")
    assert lab is not None and lab.size == pytest.approx(0.6 * cutsheet.LABEL_MM)
    assert np.all(point_in_polygon(_box(lab), narrow.outline))
    assert cutsheet.place_label(_panel(w=20.0, h=5.0), "A LONG NAME") is None


@pytest.fixture
def sheet():
    hole = cw(_rect(40, 20, 80, 40))
    panels = {
        "A": _panel("A", holes=[hole], circles=[Circle((20.0, 30.0), 4.0)]),
        "B": _panel("B", w=50.0, h=30.0),
        "C": _panel("C"),
    }
    placements = [
        Placement(0, "A", False, (10.0, 10.0)),
        Placement(0, "B", True, (200.0, 10.0)),
        Placement(1, "C", False, (10.0, 10.0)),
    ]
    labels = {n: cutsheet.place_label(p, n) for n, p in panels.items()}
    labels["B"] = None
    return panels, placements, labels


def test_sheet_shapes_are_the_placed_panels(sheet):
    panels, placements, labels = sheet
    cut, engrave = cutsheet.sheet_shapes(panels, placements, labels, 0)
    assert len(cut) == 1 + 1 + 1 + 1  # A's outline, hole, circle; B's outline
    assert len(engrave) == 1  # A's label (B has none; C is on sheet 1)
    bb = cut[0].bounding_box()
    assert (bb.min.X, bb.min.Y, bb.max.X, bb.max.Y) == pytest.approx((10, 10, 130, 70))
    rot = cut[3].bounding_box()  # B turned 90 degrees: (a, b) -> (-b, a) + offset
    assert (rot.min.X, rot.min.Y, rot.max.X, rot.max.Y) == pytest.approx(
        (170, 10, 200, 60)
    )
    circle = cut[2].bounding_box()
    assert (circle.min.X, circle.max.X) == pytest.approx((26.0, 34.0))


def test_svg_is_the_sheet_in_mm(sheet, tmp_path):
    cut, engrave = cutsheet.sheet_shapes(*sheet, 0)
    path = tmp_path / "sheet.svg"
    cutsheet.write_svg(cut, engrave, (600.0, 400.0), path)
    root = ET.parse(path).getroot()
    assert (root.get("width"), root.get("height")) == ("600mm", "400mm")
    assert root.get("viewBox") == "0 -400 600 400"
    text = path.read_text()
    assert re.search(r'id="cut"', text) and re.search(r'id="engrave"', text)


def test_dxf_cut_outlines_are_closed_polylines(sheet, tmp_path):
    panels, placements, labels = sheet
    cut, engrave = cutsheet.sheet_shapes(panels, placements, labels, 0)
    path = tmp_path / "sheet.dxf"
    cutsheet.write_dxf(cut, engrave, path)
    msp = ezdxf.readfile(path).modelspace()
    cut_ents = [e for e in msp if e.dxf.layer == cutsheet.CUT_LAYER]
    assert not [e for e in cut_ents if e.dxftype() == "LINE"]  # all joined
    polys = [e for e in cut_ents if e.dxftype() == "LWPOLYLINE"]
    assert len(polys) == 3 and all(p.closed for p in polys)
    got = sorted(
        sorted(map(tuple, np.round(np.array(p.get_points("xy")), 6))) for p in polys
    )
    want = [
        Placement(0, "A", False, (10.0, 10.0)).apply(panels["A"].outline),
        Placement(0, "A", False, (10.0, 10.0)).apply(panels["A"].holes[0]),
        Placement(0, "B", True, (200.0, 10.0)).apply(panels["B"].outline),
    ]
    assert got == sorted(sorted(map(tuple, np.round(w, 6))) for w in want)
    assert len([e for e in cut_ents if e.dxftype() == "CIRCLE"]) == 1
    assert any(e.dxf.layer == cutsheet.ENGRAVE_LAYER for e in msp)
