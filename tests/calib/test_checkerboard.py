"""Checkerboards (fig. 13b): synthetic boards drawn here by exact projection;
f in its interval and within 0.1 % of the truth; --target checkerboard in the CLI."""

import json

import numpy as np
import pytest

from focalgrid.calib import synthetic as sy
from focalgrid.calib.camera import Camera
from focalgrid.calib.pipeline import CalibrationOptions, Target, calibrate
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
        sc.image, CalibrationOptions(target="checkerboard", angle_deg=case["angle_deg"])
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
