"""study/checkerboard.py: the OpenCV baseline's board. Laid out to fill the frame
less its margin (every outer corner inside, one on the margin), its corners and
squares where a board's are, and OpenCV's one-view answer on an exact render of
it (calib/synth/synthetic.py) close to the true f."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.synth.synthetic import render_polygons
from focalgrid.study.checkerboard import (
    CheckerboardParams,
    board_geometry,
    object_points,
    opencv_calibrate,
    square_polygons,
)

CAM = Camera(700.0, 640, 480)


def _projected(geo, pts_mm: np.ndarray) -> np.ndarray:
    X = np.column_stack([pts_mm, np.zeros(len(pts_mm)), np.ones(len(pts_mm))])
    return CAM.project((X @ geo.T_cam_board.T)[:, :3])


@pytest.mark.parametrize("tilt", [0.0, 30.0, 60.0])
def test_the_board_fills_the_frame_less_the_margin(tilt):
    params = CheckerboardParams(tilt_deg=tilt)
    geo = board_geometry(CAM, params)
    cols = params.inner_corners[0]  # + 1 squares, + a one-square border each side
    assert geo.square_mm == pytest.approx(params.width_mm / (cols + 3))
    p = _projected(geo, geo.outer_mm)
    m = params.margin_frac * 480
    lo, hi = np.array([-0.5 + m, -0.5 + m]), np.array([639.5 - m, 479.5 - m])
    slack = np.concatenate([p - lo, hi - p], axis=1)  # >= 0 inside the frame
    assert slack.min() > -1e-6
    assert slack.min() < 1e-6 * 640  # and it touches the margin
    # the board's plate is the squares plus a one-square border
    assert np.ptp(geo.outer_mm[:, 0]) == pytest.approx(params.width_mm)


def test_object_points_and_squares():
    params = CheckerboardParams(inner_corners=(5, 3))
    pts = object_points(params, 10.0)
    assert pts.shape == (15, 3) and pts.dtype == np.float32
    np.testing.assert_allclose(pts.mean(axis=0), 0.0, atol=1e-6)
    # OpenCV's order: along a row (x) first, then the next row
    np.testing.assert_allclose(np.diff(pts[:5, 0]), 10.0)
    assert pts[5, 1] - pts[0, 1] == pytest.approx(10.0)
    squares = square_polygons(params, 10.0)
    assert len(squares) == (6 * 4) // 2
    # every inner corner is where two black squares meet, corner to corner
    verts = np.concatenate(squares)
    for c in pts[:, :2]:
        assert np.sum(np.linalg.norm(verts - c, axis=1) < 1e-9) == 2


@pytest.mark.parametrize(
    "params",
    [
        CheckerboardParams(inner_corners=(1, 6)),
        CheckerboardParams(tilt_deg=85.0),
        CheckerboardParams(tilt_deg=-1.0),
        CheckerboardParams(width_mm=0.0),
    ],
)
def test_a_board_that_cannot_be_laid_out(params):
    with pytest.raises(InputError):
        board_geometry(CAM, params)


def test_opencv_one_view_on_an_exact_render():
    """One view pins f down to about a percent for OpenCV (0.3 % here, 0.3-0.7 %
    at 30-60 degrees of tilt on these renders): a wrong corner order or object
    grid would miss by far more, and show in the reprojection RMS."""
    params = CheckerboardParams(tilt_deg=45.0)
    geo = board_geometry(CAM, params)
    img = render_polygons(
        CAM,
        geo.T_cam_board,
        [(0.9, [geo.outer_mm])],
        analytic=[(0.05, square_polygons(params, geo.square_mm))],
        blur_px=0.6,
        noise=0.005,
        rng=np.random.default_rng(0),
    )
    out = opencv_calibrate(img, params, geo.square_mm, CAM.principal_point_px)
    assert out["found"] and out["rms_px"] < 0.2
    assert out["focal_length_px"] == pytest.approx(CAM.focal_length_px, rel=1e-2)
    assert out["seconds"] >= out["find_seconds"] > 0
    blank = np.full((480, 640), 128, np.uint8)
    missed = opencv_calibrate(blank, params, geo.square_mm, CAM.principal_point_px)
    assert not missed["found"] and missed["focal_length_px"] is None
