"""The print's error model and the reference square (calib/pattern/asmade.py)."""

import math

import numpy as np
import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern import (
    DesignParams,
    PrintError,
    default_camera,
    design_pattern,
    print_points,
    print_points_many,
    reference_square,
)
from focalgrid.calib.pattern.asmade import MAX_SQUARE_MM, plate_centre


@pytest.fixture(scope="module")
def design():
    cam, lens, sensor = default_camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )


def test_exact_print_is_the_design(design):
    p = np.random.default_rng(1).uniform(-100, 100, (50, 2))
    q = print_points(design.plate, PrintError(), p)
    assert q.shape == (50, 3)
    np.testing.assert_array_equal(q[:, :2], p)
    np.testing.assert_array_equal(q[:, 2], 0.0)
    assert PrintError().is_exact and PrintError().label() == "exact"


def test_affine_about_the_plate_centre(design):
    c = plate_centre(design.plate)
    e = PrintError(scale_x=1.01, scale_y=0.98)
    q = print_points(
        design.plate, e, c + np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    )
    np.testing.assert_allclose(q[0, :2], c, atol=1e-12)
    np.testing.assert_allclose(q[1, :2] - c, [10.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(q[2, :2] - c, [0.0, 9.8], atol=1e-12)


def test_skew_leans_y_toward_x_and_keeps_its_length(design):
    c = plate_centre(design.plate)
    e = PrintError(skew_deg=1.0)
    q = print_points(design.plate, e, c + np.array([[0.0, 10.0]]))[0, :2] - c
    assert np.linalg.norm(q) == pytest.approx(10.0, rel=1e-12)
    # the printed y axis leans toward +x: the angle to the printed x axis is 89°
    assert math.degrees(math.atan2(q[1], q[0])) == pytest.approx(89.0, abs=1e-9)


def test_bed_angle_turns_the_machine_axes(design):
    # the plate turned 90° on the bed: its x axis is the machine's y axis
    e = PrintError(scale_x=1.01, scale_y=0.98, bed_angle_deg=90.0)
    np.testing.assert_allclose(e.affine(), np.diag([0.98, 1.01]), atol=1e-12)


def test_bow_shapes(design):
    pl = design.plate
    c = plate_centre(pl)
    e = PrintError(bow_x_mm=0.5, bow_y_mm=-0.2)
    pts = np.array(
        [
            c,
            [pl.x_min_mm, c[1]],
            [pl.x_max_mm, c[1]],
            [c[0], pl.y_min_mm],
            [c[0], pl.y_max_mm],
        ]
    )
    z = print_points(pl, e, pts)[:, 2]
    np.testing.assert_allclose(z, [0.3, -0.2, -0.2, 0.5, 0.5], atol=1e-12)


def test_many_prints_at_once_equal_one_by_one(design):
    errs = [PrintError(), PrintError(1.002, 0.998, 0.1, 0.3, -0.2, 30.0)]
    p = np.random.default_rng(2).uniform(-100, 100, (2, 7, 5, 2))
    many = print_points_many(design.plate, errs, p)
    for i, e in enumerate(errs):
        np.testing.assert_allclose(many[i], print_points(design.plate, e, p[i]))


@pytest.mark.parametrize(
    "kwargs",
    [{"scale_x": 0.0}, {"skew_deg": 45.0}, {"bow_x_mm": math.nan}, {"scale_y": -1}],
)
def test_bad_print_errors_are_refused(kwargs):
    with pytest.raises(InputError):
        PrintError(**kwargs)


def test_round_trip():
    e = PrintError(1.003, 0.998, 0.1, 0.3, -0.25, 45.0)
    assert PrintError.from_dict(e.to_dict()) == e
    assert PrintError.from_dict(None) == PrintError()
    with pytest.raises(InputError):
        PrintError.from_dict({"scale": 1.0})


# ----------------------------------------------------------- the reference square
def test_default_square_in_the_border_strips(design):
    sq = reference_square(design)
    pl, rg = design.plate, design.region_mm
    assert sq.side_mm == 185.0  # (196.4 - 10 mm between the strips' middles)
    a, b, c, d = sq.corners_mm
    np.testing.assert_allclose(b - a, [185.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(d - a, [0.0, 185.0], atol=1e-9)
    np.testing.assert_allclose(c - a, [185.0, 185.0], atol=1e-9)
    # A is lower-left as the camera sees it: near (small y), left (small x)
    assert a[0] < 0 and a[1] < rg[:, 1].min()
    assert c[1] > rg[:, 1].max()
    lo, hi = sq.extent_mm()
    # every mark inside the plate, and 1 mm clear of the grid region in y
    assert lo[0] > pl.x_min_mm and hi[0] < pl.x_max_mm
    assert lo[1] > pl.y_min_mm and hi[1] < pl.y_max_mm
    for poly in sq.polygons():
        y = poly[:, 1]
        assert y.max() < rg[:, 1].min() - 1.0 or y.min() > rg[:, 1].max() + 1.0
    assert sq.diagonal_mm == pytest.approx(185.0 * math.sqrt(2))
    assert sq.nominal_readings() == pytest.approx(
        (185.0, 185.0, 261.63, 261.63), abs=0.01
    )


def test_square_is_capped_and_rounded():
    cam = default_camera()[0]
    # a wider plate: its strips farther apart than 200 mm, so a rectangle whose x
    # side is capped at 200 and whose y side is the strips' spacing
    wide = design_pattern(DesignParams(camera=cam, plate_width_mm=600))
    big = reference_square(wide)
    ny = 5 * math.floor((wide.plate.length_mm - wide.plate.border_mm) / 5)
    assert big.side_x_mm == MAX_SQUARE_MM and big.side_y_mm == ny > MAX_SQUARE_MM
    assert not big.is_square and big.side_mm is None
    assert big.nominal_spec() == f"200,{ny:g}"
    assert big.diagonal_mm == pytest.approx(math.hypot(200, ny))
    assert f"reference rectangle 200.0 x {ny:.1f} mm" in big.description()
    small = design_pattern(DesignParams(camera=cam, plate_width_mm=150.0))
    sq = reference_square(small)
    assert sq.is_square and sq.nominal_spec() == f"{sq.side_mm:g}"
    assert sq.side_mm % 5 == 0
    assert sq.side_mm <= small.plate.length_mm - small.plate.border_mm
    # the rows stay in the strips whatever the size: never over the grid
    for d, s in ((wide, big), (small, sq)):
        ys, rg = s.corners_mm[:, 1], d.region_mm[:, 1]
        assert ys.min() < rg.min() - s.arm_mm and ys.max() > rg.max() + s.arm_mm


def test_readings_of_a_misprint(design):
    sq = reference_square(design)
    n = sq.side_mm
    X, Y, D1, D2 = sq.readings(PrintError(scale_x=1.002, scale_y=0.998, skew_deg=0.1))
    assert X == pytest.approx(1.002 * n, rel=1e-12)
    assert Y == pytest.approx(0.998 * n, rel=1e-12)
    assert D1 > D2  # skew > 0: acute at A
    # the parallelogram law, exactly (an affine print keeps parallelograms)
    assert D1**2 + D2**2 == pytest.approx(2 * (X**2 + Y**2), rel=1e-12)


def test_letters_and_crosses(design):
    sq = reference_square(design)
    crosses = sq.cross_polygons()
    assert len(crosses) == 8
    letters = sq.letter_polygons()
    assert [n for n, _ in letters] == list("ABCD")
    for (_, segs), corner, side in zip(
        letters, sq.corners_mm, (-1, 1, 1, -1), strict=True
    ):
        pts = np.vstack(segs)
        # outward of its cross along x, at its height
        assert np.all(side * (pts[:, 0] - corner[0]) > sq.arm_mm)
        assert abs(pts[:, 1].mean() - corner[1]) < sq.letter_mm
    # every mark is a convex quadrilateral of the line width
    for p in sq.polygons():
        w = min(np.linalg.norm(p[1] - p[2]), np.linalg.norm(p[0] - p[1]))
        assert w == pytest.approx(sq.line_width_mm, rel=1e-9)


def test_square_in_the_design_json(design):
    d = design.to_dict()["reference_square"]
    assert d["side_mm"] == 185.0
    assert set(d["corners_mm"]) == set("ABCD")
    assert d["corners_mm"]["C"][1] - d["corners_mm"]["B"][1] == pytest.approx(185.0)
