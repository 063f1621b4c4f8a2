"""The laser-cut light box: closed outlines, interlocking joints, kerf rule, β."""

from __future__ import annotations

import math

import numpy as np
import pytest

from focalgrid.cad.lightbox import build_light_box, nest
from focalgrid.cad.poly import is_simple, point_in_polygon, polygons_meet, signed_area
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, design_pattern

KERF = 0.15


@pytest.fixture(scope="module")
def design():
    return design_pattern(DesignParams(camera=Camera(1866.67, 1920, 1080)))


@pytest.fixture(scope="module")
def box(design):
    return build_light_box(design, material_mm=3.0, kerf_mm=KERF)


def test_outlines_are_closed_simple_and_hold_their_holes(box):
    assert set(box.panels) == {
        "BOTTOM",
        "FRONT",
        "BACK",
        "SIDE L",
        "SIDE R",
        "TOP",
        "LIP",
    }
    for name, p in box.panels.items():
        for poly in [p.outline, p.compensated(KERF).outline]:
            assert signed_area(poly) > 0, name
            assert is_simple(poly), name
        for hole in p.holes:
            assert signed_area(hole) < 0, name
            assert np.all(point_in_polygon(hole, p.outline)), name
            assert not polygons_meet(hole, p.outline), name
        for c in p.circles:
            ring = np.array(c.centre) + c.radius * np.array(
                [[math.cos(a), math.sin(a)] for a in np.linspace(0, 2 * math.pi, 36)]
            )
            assert np.all(point_in_polygon(ring, p.outline)), name
    assert box.panels["TOP"].holes, "the top needs a window"
    assert box.panels["SIDE L"].holes and box.panels["SIDE R"].holes, "diffuser slot"
    assert box.panels["BACK"].circles, "cable hole"


def test_top_window_is_the_grid_region(box, design):
    """Light reaches all of the pattern: the window is the grid region itself."""
    top = box.panels["TOP"]
    T = np.linalg.inv(top.T_world_panel) @ np.asarray(design.T_world_plate)
    region = np.column_stack(
        [design.region_mm, np.full(4, -design.plate.thickness_mm), np.ones(4)]
    )
    loc = (region @ T.T)[:, :3]
    assert np.allclose(loc[:, 2], box.material_mm)  # on the panel's top face
    window = top.holes[0]
    assert len(window) == 4
    assert abs(signed_area(window)) == pytest.approx(
        abs(signed_area(loc[:, :2])), rel=1e-9
    )
    for corner in loc[:, :2]:
        assert np.min(np.linalg.norm(window - corner, axis=1)) < 1e-9


def test_every_tab_has_its_slot(box):
    """Inside each joint's t × t cross-section, every point belongs to exactly one
    of the two panels, and to the one whose finger it is."""
    t = box.material_mm
    uv = np.linspace(0.1, 0.9, 4)
    for j in box.joints:
        A, B = box.panels[j.a], box.panels[j.b]
        assert len(j.segments) % 2 == 1 and len(j.segments) >= 3
        for seg in j.segments:
            along = np.linspace(seg.start, seg.end, 7)[1:-1]
            pts = np.array(
                [
                    j.origin + a * j.direction + u * j.cross[0] + v * j.cross[1]
                    for a in along
                    for u in uv
                    for v in uv
                ]
            )
            in_a, in_b = A.contains(pts, t), B.contains(pts, t)
            assert np.all(in_a ^ in_b), (j.a, j.b, seg)
            assert np.all(in_a if seg.owner == j.a else in_b), (j.a, j.b, seg)


def test_panels_do_not_overlap(box, design):
    t = box.material_mm
    lb = design.light_box
    rng = np.random.default_rng(1)
    lo = np.array([-lb.width_mm / 2, -2 * t, 0.0])
    hi = np.array([lb.width_mm / 2, lb.depth_mm, lb.back_height_mm])
    pts = lo + rng.random((150_000, 3)) * (hi - lo)
    cover = sum(p.contains(pts, t).astype(int) for p in box.panels.values())
    assert cover.max() == 1
    # and the panels fill the box's walls: a point just inside the front face,
    # away from the joints, is in the front panel
    mid = np.array([[0.0, t / 2, lb.front_height_mm / 2]])
    assert box.panels["FRONT"].contains(mid, t)[0]
    # the lip sits on the front face, its top at the plate's near bottom edge
    lip = box.panels["LIP"]
    T = np.asarray(design.T_world_plate)
    near = T[:3, :3] @ [0.0, design.plate.y_min_mm, -design.plate.thickness_mm]
    near = near + T[:3, 3]
    top = lip.T_world_panel[:3, :3] @ [0.0, lip.outline[:, 1].max(), 0.0]
    assert (top + lip.T_world_panel[:3, 3])[2] == pytest.approx(near[2])
    assert near[1] == pytest.approx(0.0, abs=1e-9)  # on the front face's plane
    assert lip.contains(np.array([[0.0, -t / 2, near[2] - 1]]), t)[0]


def test_panels_and_plate_do_not_intersect_exactly(box, design):
    """Exact solids (build123d booleans): no two panels, and no panel and the
    plate lying on the box, share any volume."""
    bd = pytest.importorskip("build123d")
    from focalgrid.cad.solids import _face, _location

    t = box.material_mm
    solids = {}
    for name, p in box.panels.items():
        face = _face(p.outline)
        for hole in p.holes:
            face = face - _face(hole)
        solid = bd.extrude(face, amount=t)
        for c in p.circles:
            solid = solid - bd.Cylinder(c.radius, 3 * t).moved(
                bd.Location((c.centre[0], c.centre[1], 0))
            )
        solids[name] = _location(p.T_world_panel) * solid
        assert solids[name].volume == pytest.approx(
            (signed_area(p.outline) + sum(signed_area(h) for h in p.holes)) * t
            - sum(math.pi * c.radius**2 * t for c in p.circles),
            rel=1e-6,
        )
    pl = design.plate
    plate = _location(design.T_world_plate) * bd.Box(
        pl.width_mm, pl.length_mm, pl.thickness_mm
    ).moved(
        bd.Location(
            (
                (pl.x_min_mm + pl.x_max_mm) / 2,
                (pl.y_min_mm + pl.y_max_mm) / 2,
                -pl.thickness_mm / 2,
            )
        )
    )
    names = list(solids)
    for i, a in enumerate(names):
        for b in [*names[i + 1 :], "plate"]:
            other = plate if b == "plate" else solids[b]
            inter = solids[a] & other
            vol = 0.0 if inter is None else inter.volume
            assert vol < 1e-6, (a, b, vol)
    # and the plate rests on the top panel: they touch along the top face
    gap = plate.distance_to(solids["TOP"])
    assert gap == pytest.approx(0.0, abs=1e-6)


def test_top_is_inclined_at_beta_to_the_front(box, design):
    beta = design.beta_deg
    n_top = box.panels["TOP"].T_world_panel[:3, 2]
    n_front = box.panels["FRONT"].T_world_panel[:3, 2]
    angle = math.degrees(math.acos(abs(float(n_top @ n_front))))
    assert angle == pytest.approx(beta, abs=0.01)
    # the side panel's outline: angle between its front and top edges
    side = box.panels["SIDE L"].base
    front = side[0] - side[3]  # (0, Hf) → (0, 0)
    top = side[2] - side[3]  # (0, Hf) → (D, Hb)
    cosang = front @ top / np.linalg.norm(front) / np.linalg.norm(top)
    assert math.degrees(math.acos(cosang)) == pytest.approx(180.0 - beta, abs=0.01)
    # the top panel lies in the plate's underside plane
    n_plate = np.asarray(design.T_world_plate)[:3, 2]
    assert float(n_top @ n_plate) == pytest.approx(1.0, abs=1e-9)


def _crossings(poly: np.ndarray, p0: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Parameters s where the line p0 + s d crosses the polygon's edges."""
    out = []
    q0, q1 = poly, np.roll(poly, -1, axis=0)
    for a, b in zip(q0, q1, strict=True):
        e = b - a
        m = np.array([[d[0], -e[0]], [d[1], -e[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        s, r = np.linalg.solve(m, a - p0)
        if 0 <= r < 1:
            out.append(s)
    return np.sort(np.array(out))


@pytest.mark.parametrize("kerf", [0.0, KERF, 0.3])
def test_tabs_and_slots_differ_by_the_kerf(design, kerf):
    """Probed half-way through the material, each finger boundary of the drawn
    (kerf-compensated) outlines sits kerf/2 beyond the nominal boundary on the
    tab's side: a tab is drawn kerf wider, its slot kerf narrower."""
    box = build_light_box(design, material_mm=3.0, kerf_mm=kerf)
    for j in box.joints:
        for name in (j.a, j.b):
            p = box.panels[name].compensated(kerf)
            Tinv = np.linalg.inv(p.T_world_panel)

            def local(x, Tinv=Tinv):
                return (Tinv[:3, :3] @ x + Tinv[:3, 3])[:2]

            mid = j.origin + 0.5 * j.cross[0] + 0.5 * j.cross[1]
            p0 = local(mid)
            d = local(mid + j.direction) - p0
            assert np.linalg.norm(d) == pytest.approx(1.0)
            xs = _crossings(p.outline, p0, d)
            for left, right in zip(j.segments[:-1], j.segments[1:], strict=True):
                assert left.end == pytest.approx(right.start)
                mine_left = left.owner == name
                assert mine_left != (right.owner == name)
                expected = left.end + (kerf / 2 if mine_left else -kerf / 2)
                assert np.min(np.abs(xs - expected)) < 1e-9, (name, j.a, j.b)
            # so tab width − slot width == 2·kerf for every inner finger
            for seg in j.segments[1:-1]:
                lo = seg.start + (-kerf / 2 if seg.owner == name else kerf / 2)
                hi = seg.end + (kerf / 2 if seg.owner == name else -kerf / 2)
                width = hi - lo
                nominal = seg.end - seg.start
                assert width == pytest.approx(
                    nominal + (kerf if seg.owner == name else -kerf), abs=1e-9
                )
                assert np.min(np.abs(xs - lo)) < 1e-9
                assert np.min(np.abs(xs - hi)) < 1e-9


def test_nesting_keeps_parts_apart_and_on_the_sheet(box):
    drawn = [p.compensated(KERF) for p in box.panels.values()]
    sheet = (600.0, 400.0)
    placements = nest(drawn, sheet)
    assert {pl.name for pl in placements} == set(box.panels)
    by_sheet: dict[int, list[np.ndarray]] = {}
    for pl, p in zip(placements, [box.panels[q.name] for q in placements], strict=True):
        outline = pl.apply(p.compensated(KERF).outline)
        assert outline.min() >= 5.0 - 1e-9
        assert outline[:, 0].max() <= sheet[0] - 5.0 + 1e-9
        assert outline[:, 1].max() <= sheet[1] - 5.0 + 1e-9
        by_sheet.setdefault(pl.sheet, []).append(outline)
    for outlines in by_sheet.values():
        for i, a in enumerate(outlines):
            for b in outlines[i + 1 :]:
                assert not polygons_meet(a, b)
                assert not point_in_polygon(a[:1], b)[0]
                assert not point_in_polygon(b[:1], a)[0]


def test_a_panel_larger_than_the_sheet_is_refused(box):
    with pytest.raises(InputError, match="does not fit"):
        nest([p.compensated(KERF) for p in box.panels.values()], (250.0, 150.0))


@pytest.mark.parametrize(
    ("material", "kerf", "match"),
    [
        (40.0, 0.15, "too thick"),
        (12.0, 0.15, "too thick"),
        (0.0, 0.15, "positive"),
        (3.0, 2.0, "kerf"),
        (3.0, -0.1, "kerf"),
    ],
)
def test_bad_material_or_kerf_is_refused(design, material, kerf, match):
    with pytest.raises(InputError, match=match):
        build_light_box(design, material_mm=material, kerf_mm=kerf)


@pytest.mark.parametrize("material", [1.0, 3.0, 6.0])
def test_the_kerf_limit_is_half_the_material(design, material):
    """The one kerf limit: below half the material (fingers are ≥ 1.5 material
    thicknesses wide, so no finger check can be stricter). Just below it the box
    is built and every compensated slot stays open; at it, one line refuses."""
    below = material / 2 * (1 - 1e-6)
    box = build_light_box(design, material_mm=material, kerf_mm=below)
    fingers = [s.end - s.start for j in box.joints for s in j.segments]
    assert min(fingers) >= 1.5 * material - 1e-9
    with pytest.raises(InputError) as exc:
        build_light_box(design, material_mm=material, kerf_mm=material / 2)
    msg = str(exc.value)
    assert (
        "\n" not in msg
        and f"below half the material thickness ({material / 2:g} mm" in msg
    )
