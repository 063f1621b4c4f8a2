"""The pattern design (section 9), checked by projection rather than by its formulas."""

import json
import math

import numpy as np
import pytest
from clirun import run_cli

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.estimate import theory
from focalgrid.calib.pattern.design import (
    SCHEMA,
    Design,
    DesignParams,
    crossings_eq65,
    design_pattern,
    image_to_plate,
    plate_to_image,
    pose_matrix,
    trapezoid_eq62_64,
)

CAMERAS = {
    "35mm-1080p": Camera(1866.67, 1920, 1080),
    "square": Camera(1000.0, 1000, 1000),
    "portrait": Camera(1500.0, 1080, 1920),
    "shifted": Camera(1200.0, 1280, 960, (700.0, 420.0)),
    "tele": Camera(6000.0, 1920, 1080),
}


@pytest.fixture(scope="module", params=list(CAMERAS))
def design(request):
    return design_pattern(DesignParams(camera=CAMERAS[request.param]))


def _line_dist(p, a, b):
    """Distance of points p (n, 2) from the line through a and b."""
    d = (b - a) / np.linalg.norm(b - a)
    q = p - a
    return np.abs(q[:, 0] * d[1] - q[:, 1] * d[0])


def test_region_images_onto_frame_less_margin(design):
    cam = design.camera
    px = plate_to_image(cam, design.T_cam_plate, design.region_mm)
    assert np.max(np.abs(px - cam.frame_corners(design.margin_px))) <= 0.01


def test_stroke_images_have_one_width(design):
    w = design.stroke_width_px
    all_w = []
    for polys in design.stroke_polygons():
        for q in polys:
            im = design.to_image(q)  # p0-, p1-, p1+, p0+
            centre = design.to_image(np.array([(q[0] + q[3]) / 2, (q[1] + q[2]) / 2]))
            ts = np.linspace(0, 1, 9)[:, None]
            pts = centre[0] + ts * (centre[1] - centre[0])
            width = _line_dist(pts, im[0], im[1]) + _line_dist(pts, im[3], im[2])
            all_w.append(width)
    all_w = np.concatenate(all_w)
    assert (all_w.max() - all_w.min()) / all_w.mean() <= 0.02
    assert all_w.mean() == pytest.approx(w, rel=0.01)


def test_crossings_are_equidistant_on_the_image_centre_line(design):
    cam = design.camera
    c = plate_to_image(cam, design.T_cam_plate, design.crossings_mm)
    assert np.max(np.abs(c[:, 0] - cam.cx)) < 1e-6
    steps = np.diff(c[:, 1])
    assert np.ptp(steps) / abs(steps.mean()) <= 0.005


def test_strokes_pass_through_crossings_and_are_parallel(design):
    for fam in design.families:
        d = fam.direction
        for s in fam.strokes:
            p0, p1 = np.array(s.p0_mm), np.array(s.p1_mm)
            u = (p1 - p0) / np.linalg.norm(p1 - p0)
            assert abs(u @ d) == pytest.approx(1.0, abs=1e-12)
            dist = np.abs((design.crossings_mm - p0) @ np.array([-d[1], d[0]]))
            assert dist.min() < 1e-9
    dirs = [f.direction for f in design.families]
    assert math.degrees(math.acos(dirs[0] @ dirs[1])) == pytest.approx(
        design.alpha_deg, abs=1e-9
    )


def test_plate_normal_makes_angle_beta_with_optical_axis(design):
    n = design.T_cam_plate[:3, 2]
    assert math.degrees(math.acos(abs(n[2]))) == pytest.approx(
        design.beta_deg, abs=1e-9
    )


def test_default_vanishing_points_and_right_angle_in_image():
    cam = CAMERAS["35mm-1080p"]
    d = design_pattern(DesignParams(camera=cam))
    f = cam.focal_length_px
    vp = d.vanishing_points_px() - [cam.cx, cam.cy]
    expect = f * np.array([[math.sqrt(3) / 2, -math.sqrt(3) / 2]] * 2)
    expect[1, 0] *= -1
    assert np.allclose(vp, expect, atol=1e-6 * f)
    # The image lines through the centre: directions towards the vanishing points.
    u, v = vp[0] / np.linalg.norm(vp[0]), vp[1] / np.linalg.norm(vp[1])
    assert math.degrees(math.acos(u @ v)) == pytest.approx(90.0, abs=1e-7)
    # And the projected strokes really point at them.
    for seg, p in zip(d.image_segments_px(), d.vanishing_points_px(), strict=True):
        for a, b in seg:
            assert _line_dist(p[None], a, b)[0] < 1e-6 * f


def test_trapezoid_matches_eq64_on_a_square_frame():
    cam = Camera(1000.0, 1001, 1001)  # odd size: the centre is a pixel centre
    d = design_pattern(DesignParams(camera=cam, margin_frac=0.0))
    half_frame = 1001 / 2
    omega = math.atan(half_frame / cam.focal_length_px)
    ref = trapezoid_eq62_64(omega, math.radians(d.beta_deg), d.distance_mm)
    r = d.region_mm
    assert (r[1, 0] - r[0, 0]) / 2 == pytest.approx(ref["a"], rel=1e-9)
    assert (r[2, 0] - r[3, 0]) / 2 == pytest.approx(ref["b"], rel=1e-9)
    assert r[2, 1] - r[1, 1] == pytest.approx(ref["l"], rel=1e-9)
    # 9.3: near:far stroke width = cos(Ω+β) : cos(Ω−β) on the centre line.
    centre = [
        s
        for fam in d.families
        for s in fam.strokes
        if abs(s.p0_mm[0]) < 1e-9 and abs(s.p0_mm[1] - r[0, 1]) < 1e-9
    ]
    assert centre, "a stroke starts at the near edge's midpoint"
    z = lambda p: (d.T_cam_plate @ [p[0], p[1], 0, 1])[2]  # noqa: E731
    far_on_axis = np.array([0.0, r[2, 1]])
    assert z(centre[0].p0_mm) / z(far_on_axis) == pytest.approx(
        ref["near_far_width_ratio"], rel=1e-9
    )


def test_eq65_is_equidistant_only_to_first_order():
    """paper-notes: eq. 65 agrees with exact back-projection at k = 0, N/2, N and is
    off by a few per cent of a step in between (here Ω ≈ 21.8°, β*)."""
    f = 1000.0
    size = round(2 * f * math.tan(math.radians(21.8)))
    cam = Camera(f, size, size)
    n_steps = 10
    d = design_pattern(
        DesignParams(camera=cam, margin_frac=0.0, lines_per_family=n_steps + 1)
    )
    omega = math.atan((size / 2) / f)
    y = d.crossings_mm[:, 1]
    exact = y - y[0]
    eq65 = crossings_eq65(omega, math.radians(d.beta_deg), n_steps, exact[-1])
    step = exact[-1] / n_steps
    err = np.abs(eq65 - exact) / step
    assert err[0] < 1e-9 and err[n_steps // 2] < 1e-9 and err[-1] < 1e-9
    assert 0.02 < err.max() < 0.15  # noticeably off in between, as the notes say


def test_pose_and_light_box_are_consistent(design):
    T_wc = design.T_world_cam
    # Optical axis horizontal along world +y, camera x = world x.
    assert np.allclose(T_wc[:3, 2], [0, 1, 0], atol=1e-12)
    assert np.allclose(T_wc[:3, 0], [1, 0, 0], atol=1e-12)
    box = design.light_box
    assert T_wc[2, 3] == pytest.approx(box.camera_height_mm)
    assert -T_wc[1, 3] == pytest.approx(box.camera_distance_mm)
    # The plate's near-edge underside sits on the box's front-top edge (world y=0).
    pl = design.plate
    Twp = design.T_world_plate
    for x in (pl.x_min_mm, pl.x_max_mm):
        p = Twp @ [x, pl.y_min_mm, -pl.thickness_mm, 1]
        assert p[1] == pytest.approx(0.0, abs=1e-9)
        assert p[2] == pytest.approx(box.front_height_mm, abs=1e-9)
        q = Twp @ [x, pl.y_max_mm, -pl.thickness_mm, 1]
        assert q[1] == pytest.approx(box.depth_mm, abs=1e-9)
        assert q[2] == pytest.approx(box.back_height_mm, abs=1e-9)
    assert (
        abs((Twp @ [pl.x_min_mm, 0, 0, 1])[0] + (Twp @ [pl.x_max_mm, 0, 0, 1])[0])
        < 1e-9
    )
    top = Twp[:3, 1]  # up the slope
    assert math.degrees(math.acos(top @ [0, 0, 1])) == pytest.approx(box.incline_deg)


def test_back_projection_round_trip():
    cam = CAMERAS["shifted"]
    T = pose_matrix(math.radians(40), 500.0)
    px = np.array([[10.0, 900.0], [640.0, 480.0], [1200.0, 300.0]])
    assert np.allclose(
        plate_to_image(cam, T, image_to_plate(cam, T, px)), px, atol=1e-9
    )


def test_default_line_count_is_odd_and_keeps_strokes_apart(design):
    n = design.lines_per_family
    assert n % 2 == 1 and n >= 3
    # Neighbouring strokes of a family: clear gap ≥ 4 px measured in the image.
    for seg in design.image_segments_px():
        mids = seg.mean(axis=1)
        a, b = seg[len(seg) // 2]
        gaps = np.sort(_line_dist(mids, a, b))[1:2]
        assert gaps[0] - design.stroke_width_px >= 4.0


def test_distance_and_plate_width_options():
    cam = CAMERAS["35mm-1080p"]
    a = design_pattern(DesignParams(camera=cam, distance_mm=600.0))
    assert a.distance_mm == 600.0
    b = design_pattern(DesignParams(camera=cam, plate_width_mm=a.plate.width_mm))
    assert b.distance_mm == pytest.approx(600.0, rel=1e-12)
    c = design_pattern(DesignParams(camera=cam))
    assert c.plate.width_mm == pytest.approx(300.0)


def test_json_round_trip_and_schema(tmp_path):
    d = design_pattern(DesignParams(camera=CAMERAS["shifted"], lens_mm=30.0))
    p = d.save(tmp_path / "sub" / "design.json")
    obj = json.loads(p.read_text())
    assert obj["schema"] == SCHEMA
    for key in (
        "camera",
        "alpha_deg",
        "beta_deg",
        "T_cam_plate",
        "region_mm",
        "families",
    ):
        assert key in obj
    assert set(obj["camera"]) >= {
        "focal_length_px",
        "width_px",
        "height_px",
        "principal_point_px",
    }
    s = obj["families"][0]["strokes"][0]
    assert set(s) == {"p0_mm", "p1_mm", "width0_mm", "width1_mm"}
    assert np.array(obj["T_cam_plate"]).shape == (4, 4)
    e = Design.load(p)
    assert e.to_json() == d.to_json()
    assert [x.name for x in tmp_path.joinpath("sub").iterdir()] == ["design.json"]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha_deg=0.0), "α"),
        (dict(alpha_deg=180.0), "α"),
        (dict(beta_deg=0.0), "β"),
        (dict(beta_deg=-5.0), "β"),
        (dict(beta_deg=85.0), "horizon"),
        (dict(distance_mm=-1.0), "distance"),
        (dict(plate_width_mm=0.0), "plate"),
        (dict(distance_mm=500.0, plate_width_mm=300.0), "not both"),
        (dict(stroke_width_px=0.0), "stroke"),
        (dict(lines_per_family=2), "lines"),
        (dict(lines_per_family=301), "apart"),
        (dict(margin_frac=0.6), "margin"),
    ],
)
def test_bad_input_raises_clear_errors(kwargs, match):
    with pytest.raises(InputError, match=match):
        design_pattern(DesignParams(camera=CAMERAS["35mm-1080p"], **kwargs))


def test_wide_angle_frame_the_pattern_cannot_fill():
    with pytest.raises(InputError):
        design_pattern(DesignParams(camera=Camera(300.0, 1920, 1080)))
    with pytest.raises(InputError):
        Camera(-5.0, 100, 100)


def test_cli_design_writes_json_and_plot(tmp_path):
    out, plot = tmp_path / "d.json", tmp_path / "d.png"
    r = run_cli(
        "design",
        "--lens",
        "50",
        "--sensor-width",
        "36",
        "--resolution",
        "1280x720",
        "--lines",
        "9",
        "--out",
        str(out),
        "--plot",
        str(plot),
    )
    assert r.returncode == 0, r.stderr
    assert "β = 49.1066°" in r.stdout and "plate" in r.stdout
    d = Design.load(out)
    assert d.lines_per_family == 9
    assert d.camera.focal_length_px == pytest.approx(50 / 36 * 1280)
    assert plot.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "args",
    [
        ["--alpha", "190"],
        ["--beta", "0"],
        ["--lens", "-3"],
        ["--resolution", "0x10"],
        ["--distance-mm", "0"],
        ["--focal-px", "100", "--resolution", "1920x1080"],
    ],
)
def test_cli_design_bad_input_exits_2_with_one_line(args, tmp_path):
    out = tmp_path / "d.json"
    r = run_cli("design", *args, "--out", str(out))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 or r.stderr.startswith("usage")
    assert not out.exists()


def test_square_grid_design_uses_its_own_optimum():
    d = design_pattern(DesignParams(camera=CAMERAS["square"], alpha_deg=90.0))
    assert d.beta_deg == pytest.approx(
        math.degrees(theory.optimal_beta(math.pi / 2)), abs=1e-12
    )
