"""calib/checkerboard/corners.py: the edge response, the board size's parsing,
the corners OpenCV finds (against the true corners, the crossings of the true
corner lines of a synthetic board), the lines through them, the board size found
without being told, and the edge method's lines."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.checkerboard.corners import (
    corner_line,
    detect_board_lines,
    detect_checkerboard_lines,
    edge_response,
    find_board_corners,
    find_board_size,
    parse_board,
)
from focalgrid.calib.core.errors import InputError, PatternNotFoundError
from focalgrid.calib.core.imageio import load_image
from focalgrid.calib.synth import synthetic as sy

CAM = Camera(900.0, 960, 720)
#: 9 x 7 squares: 8 x 6 inner corners (cols, rows).
BOARD = (8, 6)


def _render(camera: Camera):
    sc = sy.render_checkerboard(
        camera,
        rows=BOARD[1] + 1,
        cols=BOARD[0] + 1,
        square_mm=25.0,
        distance_mm=450.0,
        beta_deg=40.0,
        board_yaw_deg=25.0,
        noise=0.01,
        blur_px=0.5,
        rng=np.random.default_rng(0),
    )
    return sc, load_image(sc.image)


@pytest.fixture(scope="module")
def board():
    return _render(CAM)


def _homogeneous_line(seg: np.ndarray) -> np.ndarray:
    a, b = np.append(seg[0], 1.0), np.append(seg[1], 1.0)
    return np.cross(a, b)


def _true_corners(sc) -> np.ndarray:
    """(rows, cols, 2): the crossings of the true row and column lines."""
    rows = [_homogeneous_line(s) for s in sc.segments[0]]
    cols = [_homogeneous_line(s) for s in sc.segments[1]]
    x = np.array([[np.cross(r, c) for c in cols] for r in rows])
    return x[..., :2] / x[..., 2:]


def _distance_to_line(points: np.ndarray, seg: np.ndarray) -> np.ndarray:
    d = (seg[1] - seg[0]) / np.linalg.norm(seg[1] - seg[0])
    q = points - seg[0]
    return np.abs(q[:, 0] * d[1] - q[:, 1] * d[0])


def test_edge_response_of_a_ramp_is_its_slope():
    yy, xx = np.mgrid[0:80, 0:100].astype(np.float32)
    ramp = 0.003 * xx - 0.004 * yy + 0.5
    for sigma in (0.0, 1.0, 2.0):
        r = edge_response(ramp, sigma_px=sigma)
        assert r.dtype == np.float32 and r.shape == ramp.shape
        np.testing.assert_allclose(r[10:-10, 10:-10], 0.005, rtol=1e-4)


@pytest.mark.parametrize(
    ("text", "want"), [("9x6", (9, 6)), ("7×5", (7, 5)), ((3, 3), (3, 3))]
)
def test_parse_board(text, want):
    assert parse_board(text) == want


@pytest.mark.parametrize(
    ("text", "match"),
    [("2x6", ">= 3x3"), ("9x2", ">= 3x3"), ("9", "COLSxROWS"), ("axb", "COLSxROWS")],
)
def test_parse_board_refuses(text, match):
    with pytest.raises(InputError, match=match):
        parse_board(text)


def test_corners_are_the_true_corners(board):
    sc, grey = board
    found = find_board_corners(grey, BOARD)
    assert found.shape == (BOARD[0] * BOARD[1], 2)
    truth = _true_corners(sc).reshape(-1, 2)
    d = np.linalg.norm(found[:, None] - truth[None], axis=-1)
    assert sorted(d.argmin(axis=1)) == list(range(len(truth)))  # one to one
    assert d.min(axis=1).max() < 0.1


def test_no_board_is_pattern_not_found():
    blank = np.full((240, 320), 0.8, np.float32)
    with pytest.raises(PatternNotFoundError, match="8x6"):
        find_board_corners(blank, BOARD)
    assert find_board_size(blank) is None


def test_corner_line_fits_every_corner():
    rng = np.random.default_rng(1)
    s = np.arange(7) * 30.0
    d = np.array([0.8, 0.6])
    pts = np.array([100.0, 50.0]) + s[:, None] * d + rng.normal(0, 0.05, (7, 2))
    line = corner_line(pts)
    assert abs(abs(line.direction @ d) - 1) < 1e-5
    np.testing.assert_allclose(line.midpoint, pts.mean(axis=0), atol=1e-9)
    assert line.index.tolist() == list(range(7)) and not line.robust
    np.testing.assert_array_equal(line.points, pts)
    spacing = np.mean(np.linalg.norm(np.diff(pts, axis=0), axis=1))
    assert line.density == pytest.approx(1 / spacing)
    nrm = np.array([-line.direction[1], line.direction[0]])
    np.testing.assert_allclose(
        np.abs(line.residuals), np.abs((pts - line.midpoint) @ nrm), atol=1e-9
    )
    with warnings.catch_warnings():  # the mean spacing of one point: numpy warns
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(InputError, match="at least 2"):
            corner_line(pts[:1])


def test_board_lines_are_the_rows_and_columns(board):
    sc, grey = board
    det = detect_board_lines(grey, BOARD)
    rows, cols = det.families
    assert (len(rows), len(cols)) == (BOARD[1], BOARD[0])
    assert det.rejected.shape == (0, 2, 2)
    for fam, true in ((rows, sc.segments[0]), (cols, sc.segments[1])):
        for line in fam:
            # on one of the true lines of its family, to a tenth of a pixel
            best = min(_distance_to_line(line.points, s).max() for s in true)
            assert best < 0.1


def test_board_size_is_found():
    """On a small frame (the search tries many sizes with OpenCV's exhaustive
    detector: ~3 s at 480x360, ~9 s at 960x720)."""
    _, grey = _render(Camera(450.0, 480, 360))
    assert find_board_size(grey) == BOARD


def test_edge_lines_follow_the_true_corner_lines(board):
    """The edge method's lines (no board size): every true inner line of both
    families is found, its fitted line within 0.1 px of the true one over the
    detected extent."""
    sc, grey = board
    det = detect_checkerboard_lines(grey)
    lines = [ln for fam in det.families for ln in fam]
    for fam_true in sc.segments:
        for seg in fam_true:
            err = []
            for ln in lines:
                if ln.extent is None:
                    continue
                err.append(_distance_to_line(np.asarray(ln.extent), seg).max())
            assert min(err) < 0.03, seg
