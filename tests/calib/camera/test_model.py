"""calib/camera/model.py: the pinhole camera (projection and back-projection, the
frame, its JSON) and Blender's camera settings in pixels, checked against the
formula of docs (f_px = lens / sensor x the fitted frame side; the shift in units
of that side) and Blender's own angle of view, 2 atan(sensor / 2 / lens)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from focalgrid.calib.camera.model import (
    Camera,
    SensorFit,
    blender_intrinsics,
    image_centre,
    lens_mm_from_focal_px,
)
from focalgrid.calib.core.errors import InputError

CAM = Camera(1234.5, 1920, 1080, (950.25, 541.75))


def test_the_default_principal_point_is_the_centre_of_the_frame():
    cam = Camera(800.0, 640, 481)
    assert cam.principal_point_px == image_centre(640, 481) == (319.5, 240.0)
    assert cam.K.tolist() == [[800.0, 0.0, 319.5], [0.0, 800.0, 240.0], [0, 0, 1]]


def test_project_is_the_intrinsic_matrix():
    pts = np.random.default_rng(0).uniform([-500, -300, 200], [500, 300, 3000], (50, 3))
    h = pts @ CAM.K.T
    np.testing.assert_allclose(CAM.project(pts), h[:, :2] / h[:, 2:], atol=1e-9)
    # any leading shape
    assert CAM.project(pts.reshape(5, 10, 3)).shape == (5, 10, 2)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-0.5, 1919.5),
    st.floats(-0.5, 1079.5),
    st.floats(0.01, 1e4),
)
def test_rays_back_project_to_the_same_pixel(x, y, depth):
    ray = CAM.rays(np.array([x, y]))
    assert ray[2] == CAM.focal_length_px
    np.testing.assert_allclose(CAM.project(depth * ray), [x, y], atol=1e-9)


def test_frame_corners_order_and_margin():
    c = CAM.frame_corners(10.0)
    assert c.tolist() == [[9.5, 1069.5], [1909.5, 1069.5], [1909.5, 9.5], [9.5, 9.5]]


def test_dict_round_trip_and_a_broken_entry():
    assert Camera.from_dict({**CAM.to_dict(), "extra": 1}) == CAM
    with pytest.raises(InputError, match="incomplete"):
        Camera.from_dict({"focal_length_px": 1.0, "width_px": 2})


@pytest.mark.parametrize(
    "args",
    [
        (0.0, 640, 480),
        (math.nan, 640, 480),
        (-5.0, 640, 480),
        (800.0, 640.5, 480),
        (800.0, 640, 0),
        (800.0, 640, 480, (1.0, 2.0, 3.0)),
        (800.0, 640, 480, (1.0, math.inf)),
    ],
)
def test_a_bad_camera_is_an_input_error(args):
    with pytest.raises(InputError):
        Camera(*args)


@pytest.mark.parametrize(
    ("res", "fit", "sensor_side"),
    [
        ((1920, 1080), "AUTO", "width"),  # landscape: the width spans the sensor
        ((1080, 1920), "AUTO", "height"),  # portrait: the longer side, the height
        ((1080, 1920), "HORIZONTAL", "width"),
        ((1920, 1080), "VERTICAL", "height"),
    ],
)
@pytest.mark.parametrize("pct", [100.0, 50.0])
def test_focal_length_and_shift_in_pixels(res, fit, sensor_side, pct):
    lens, sw, sh, sx, sy = 50.0, 36.0, 24.0, 0.1, -0.05
    bi = blender_intrinsics(
        lens,
        sw,
        *res,
        sensor_height_mm=sh,
        sensor_fit=fit,
        resolution_percentage=pct,
        shift_x=sx,
        shift_y=sy,
    )
    w, h = int(res[0] * pct / 100), int(res[1] * pct / 100)
    assert (bi.width_px, bi.height_px) == (w, h)
    # the sensor's mm span the fitted side: the width with HORIZONTAL, the height
    # with VERTICAL, the longer side with AUTO (with the sensor *width*)
    side = w if sensor_side == "width" else h
    sensor = sw if fit in ("AUTO", "HORIZONTAL") else sh
    assert bi.fx == pytest.approx(lens / sensor * side, rel=1e-12)
    assert bi.fy == bi.fx and bi.square_pixels
    # the shift is a fraction of the fitted side, y up in Blender, down in pixels
    assert bi.cx == pytest.approx((w - 1) / 2 - sx * side, abs=1e-9)
    assert bi.cy == pytest.approx((h - 1) / 2 + sy * side, abs=1e-9)
    assert bi.sensor_fit is (
        SensorFit.HORIZONTAL if sensor_side == "width" else SensorFit.VERTICAL
    )


@pytest.mark.parametrize("res", [(1920, 1080), (800, 1200)])
def test_the_angle_of_view_is_blenders(res):
    """Unshifted, the frame's outer edges (at -0.5 and W - 0.5) are seen at
    Blender's ``Camera.angle``: 2 atan(sensor / 2 / lens) across the fitted side."""
    lens, sw = 35.0, 36.0
    cam = blender_intrinsics(lens, sw, *res).camera()
    corners = cam.frame_corners()
    long_axis = 0 if res[0] >= res[1] else 1
    lo, hi = corners[:, long_axis].min(), corners[:, long_axis].max()
    centre = cam.principal_point_px[long_axis]
    half = [math.atan((hi - centre) / cam.focal_length_px)] * 2
    half[0] = math.atan((centre - lo) / cam.focal_length_px)
    assert half == pytest.approx([math.atan(sw / 2 / lens)] * 2, rel=1e-12)


def test_pixel_aspect():
    """Pixels twice as tall as wide: fy is half fx (y counted in tall pixels), and
    AUTO fits the sensor width to the longer side in square units."""
    bi = blender_intrinsics(50.0, 36.0, 1000, 400, pixel_aspect_y=2.0)
    assert bi.sensor_fit is SensorFit.HORIZONTAL  # 1000 x 800 square units
    assert bi.fx == pytest.approx(50 / 36 * 1000)
    assert bi.fy == pytest.approx(bi.fx / 2)
    assert not bi.square_pixels
    with pytest.raises(InputError, match="square pixels"):
        bi.camera()
    tall = blender_intrinsics(50.0, 36.0, 1000, 600, pixel_aspect_y=2.0)
    assert tall.sensor_fit is SensorFit.VERTICAL  # 1000 x 1200 square units
    assert tall.fx == pytest.approx(50 / 36 * 1200)
    assert tall.fy == pytest.approx(tall.fx / 2)


@pytest.mark.parametrize("fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
@pytest.mark.parametrize("res", [(1920, 1080), (1080, 1920)])
def test_lens_from_focal_length_is_the_inverse(fit, res):
    kw = dict(sensor_height_mm=20.0, sensor_fit=fit, resolution_percentage=75.0)
    for lens in (12.0, 35.0, 200.0):
        f = blender_intrinsics(lens, 36.0, *res, **kw).fx
        assert lens_mm_from_focal_px(f, 36.0, *res, **kw) == pytest.approx(lens)


@pytest.mark.parametrize(
    "kw",
    [
        {"lens_mm": 0.0},
        {"sensor_width_mm": -1.0},
        {"resolution_x": 0},
        {"resolution_percentage": 0.01},  # under one pixel
        {"sensor_fit": "DIAGONAL"},
    ],
)
def test_bad_blender_settings(kw):
    args = {
        "lens_mm": 50.0,
        "sensor_width_mm": 36.0,
        "resolution_x": 64,
        "resolution_y": 48,
    }
    args.update(kw)
    with pytest.raises((InputError, ValueError)):
        blender_intrinsics(**args)
