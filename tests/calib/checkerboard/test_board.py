"""Checkerboards (fig. 13b): synthetic boards drawn here by exact projection;
f in its interval and within 0.1 % of the truth; --target checkerboard in the CLI."""

import json

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions, Target, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

CAM = Camera(900.0, 960, 720)
CASES = [
    dict(angle_deg=90.0, beta_deg=45.0, board_yaw_deg=30.0, roll_deg=0.0),
    dict(angle_deg=90.0, beta_deg=50.0, board_yaw_deg=20.0, roll_deg=10.0),
    dict(angle_deg=66.42182152, beta_deg=49.1, board_yaw_deg=35.0, roll_deg=-15.0),
    dict(angle_deg=90.0, beta_deg=60.0, board_yaw_deg=25.0, roll_deg=5.0),
]


def _board(seed, **case):
    return sy.render_checkerboard(
        CAM,
        rows=7,
        cols=9,
        square_mm=25.0,
        distance_mm=450.0,
        noise=0.02,
        blur_px=0.5,
        rng=np.random.default_rng(seed),
        **case,
    )


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(map(str, c.values())))
def test_checkerboard_focal_length(case):
    sc = _board(1, **case)
    cal = calibrate(
        sc.image,
        CalibrationOptions(
            angle_deg=case["angle_deg"],
            detection=DetectionOptions(target="checkerboard"),
        ),
    )
    assert cal.target is Target.CHECKERBOARD
    lo, hi = cal.ci95_px
    assert lo <= CAM.focal_length_px <= hi, (cal.focal_length_px, cal.std_px)
    assert abs(cal.focal_length_px / CAM.focal_length_px - 1) < 1e-3
    # at least the inner corner lines of both families
    assert min(cal.n_lines) >= 6


def test_checkerboard_cli(tmp_path, capsys):
    import cv2

    sc = _board(2, **CASES[0])
    p = tmp_path / "board.png"
    cv2.imwrite(str(p), sc.image)
    assert (
        main(
            ["calibrate", str(p), "--target", "checkerboard", "--angle", "90", "--json"]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["target"] == "checkerboard"
    assert d["angle_deg"] == 90.0
    assert abs(d["focal_length_px"] / 900.0 - 1) < 1e-3


# ------------------------------------------------ issue 13: every corner at once
F_HD = 35.0 / 36.0 * 1920  # 35 mm lens on a 36 mm sensor, 1920 px wide
CAM_HD = Camera(F_HD, 1920, 1080)
PP_HD = (959.5, 539.5)
#: rows horizontal (the natural pose: the rows' vanishing point at infinity),
#: turned 45 and 30 degrees in the board's own plane; tilted 45 degrees back
POSES = {"rows horizontal": 0.0, "turned 45": 45.0, "turned 30": 30.0}


def _projected_corners(rng, yaw_deg, *, beta_deg=45.0, cell=(1.0, 1.0), noise=0.1):
    """Exactly projected 9x7 inner corners plus isotropic noise (pixels)."""
    import math

    from focalgrid.calib.checkerboard.board import board_points

    X = board_points((9, 7), cell)
    X = X - X.mean(axis=0)
    t, b = math.radians(yaw_deg), math.radians(beta_deg)
    Rz = np.array(
        [[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]]
    )
    Rx = np.array(
        [[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]]
    )
    Xc = X @ Rz.T @ Rx.T + np.array([0.0, 0.0, 12.0 * max(cell)])
    u = F_HD * Xc[:, :2] / Xc[:, 2:] + PP_HD
    return u + rng.normal(0.0, noise, u.shape)


@pytest.mark.parametrize("cell", [(1.0, 1.0), (25.0, 20.0)])
@pytest.mark.parametrize("pose", list(POSES))
def test_board_fit_coverage(pose, cell):
    """fit_board on exactly projected corners with noise, 60 seeded trials a pose:
    the 95 % intervals' coverage inside the binomial bounds' lower end, and the
    z-scores' spread between a floor and the chi-square upper bound. sigma is the
    larger of two estimates (first-order, jackknife), so it is conservative by
    design: the spread of z is about 0.8, not 1 (allowance: floor 0.6)."""
    from mcstats import coverage_bounds, std_ratio_bounds

    from focalgrid.calib.checkerboard.board import fit_board

    n = 60
    z = []
    for seed in range(n):
        c = _projected_corners(np.random.default_rng(seed), POSES[pose], cell=cell)
        fit = fit_board(c, (9, 7), PP_HD, cell=cell, f0=1920.0)
        z.append((fit.focal_length_px - F_HD) / fit.std_px)
    z = np.array(z)
    from focalgrid.calib.core.stats import quantile

    covered = float(np.mean(np.abs(z) <= quantile(0.95, 5.0)))
    assert covered >= coverage_bounds(n)[0]
    spread = float(np.sqrt(np.mean(z**2)))
    assert 0.6 < spread < std_ratio_bounds(n)[1], spread


def test_board_fit_wrong_aspect_is_biased():
    """--cell matters: corners of a 25 x 20 mm board fitted as square cells give
    an f far outside the interval (so the cell test above can fail)."""
    from focalgrid.calib.checkerboard.board import fit_board

    c = _projected_corners(np.random.default_rng(3), 0.0, cell=(25.0, 20.0))
    fit = fit_board(c, (9, 7), PP_HD, f0=1920.0)
    assert abs(fit.focal_length_px - F_HD) > 5 * fit.std_px


def _hd_board(seed, yaw_deg):
    return sy.render_checkerboard(
        CAM_HD,
        rows=8,
        cols=10,
        square_mm=25.0,
        distance_mm=500.0,
        beta_deg=45.0,
        board_yaw_deg=yaw_deg,
        noise=0.02,
        blur_px=0.5,
        rng=np.random.default_rng(seed),
    )


def _opencv_one_view(corners, board):
    """OpenCV's one-view calibrateCamera: principal point, aspect fixed, no
    distortion, on the same corners (scripts/benchlib.py, the benchmarks' own)."""
    from benchlib import opencv_one_view

    from focalgrid.calib.checkerboard.board import board_points

    X = board_points(board).astype(np.float32)
    c = corners.astype(np.float32)
    return opencv_one_view(X, c, (1920, 1080), 1500.0, PP_HD)[0]


@pytest.mark.parametrize("pose", list(POSES))
def test_issue13_render_poses(pose):
    """Issue 13's proof on renders (9x7 inner corners, 35 mm, 1920x1080, tilted
    45 degrees): f within 0.05 % and inside its interval, for three seeds a pose,
    with --board and without it (the size found); the same f as OpenCV's one-view
    calibrateCamera on the same corners."""
    from focalgrid.calib.checkerboard.corners import find_board_corners
    from focalgrid.calib.core.imageio import load_image

    for seed in range(3):
        sc = _hd_board(seed, POSES[pose])
        for opts in (
            CalibrationOptions(detection=DetectionOptions(board=(9, 7))),
            CalibrationOptions(
                angle_deg=90.0, detection=DetectionOptions(target="checkerboard")
            ),
        ):
            cal = calibrate(sc.image, opts)
            assert cal.board == (9, 7) and "every corner" in cal.method
            lo, hi = cal.ci95_px
            assert lo <= F_HD <= hi, (pose, seed, cal.focal_length_px, cal.std_px)
            assert abs(cal.focal_length_px / F_HD - 1) < 5e-4
        f_cv = _opencv_one_view(
            find_board_corners(load_image(sc.image), (9, 7)), (9, 7)
        )
        assert abs(cal.focal_length_px / f_cv - 1) < 1e-4


def test_pinhole_contradicted_is_refused():
    """Corners of a distorting lens (k1 = -0.2) taken as a pinhole: refused with
    what to supply, not a biased f."""
    from focalgrid.calib.camera.distortion import Distortion
    from focalgrid.calib.checkerboard.board import fit_board
    from focalgrid.calib.core.errors import NotObservableError

    c = _projected_corners(np.random.default_rng(5), 30.0)
    c = Distortion(-0.2).distort_points(c, F_HD, PP_HD)
    with pytest.raises(NotObservableError, match="--camera-file"):
        fit_board(c, (9, 7), PP_HD, f0=1920.0)
    fit = fit_board(c, (9, 7), PP_HD, distortion=Distortion(-0.2), f0=1920.0)
    assert abs(fit.focal_length_px - F_HD) <= 3 * fit.std_px
