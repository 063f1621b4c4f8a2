"""A checkerboard in the pose people hold it: the Cycles render of issue 13.

The study's checkerboard rig (9x6 inner corners, rows horizontal, tilted 45 degrees
back, 35 mm on a 36 mm sensor) is rendered here at 960x540, the pose that the
two-family method (`--angle 90`) refused, and calibrated with every corner
(``calib.board``): f within 0.05 % and inside its interval; the rows' vanishing
point at infinity, the columns' finite. (It replaces a test that read a render
left outside the repository and so was skipped on a clean checkout.)
"""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def board_render(tmp_path_factory):
    """(render path, true f in px)."""
    from focalgrid.addon import checkerboard as cb
    from focalgrid.addon import render as rnd
    from focalgrid.addon import scene as rig
    from focalgrid.addon.verify import VerifyParams, setup_scene

    out = tmp_path_factory.mktemp("board") / "checkerboard_45.png"
    sc = setup_scene(
        VerifyParams(lens_mm=35.0, sensor_width_mm=36.0, resolution=(960, 540))
    )
    truth = rig.scene_intrinsics(sc).camera()
    cb.build_checkerboard(
        sc, truth, cb.CheckerboardParams(width_mm=300.0, tilt_deg=45.0)
    )
    rnd.configure_render(sc, rnd.RenderParams(samples=16))
    rnd.render_to_file(sc, str(out))
    return out, truth.focal_length_px


def test_blender_render_natural_pose(board_render):
    path, f_true = board_render
    assert f_true == pytest.approx(35.0 / 36.0 * 960)
    cal = calibrate(path, CalibrationOptions(detection=DetectionOptions(board=(9, 6))))
    lo, hi = cal.ci95_px
    assert lo <= f_true <= hi, (cal.focal_length_px, cal.std_px)
    assert abs(cal.focal_length_px / f_true - 1) < 5e-4
    vp = cal.vanishing_points_px
    assert not np.all(np.abs(vp[0]) < 1e5) and np.all(np.isfinite(vp[1]))


def test_command_line_takes_the_board(board_render):
    """Through the command line, as a user runs it: `--board 9x6` (every corner) on
    a render, with no distortion to estimate, gives the library's f; with the
    photo default (k1 estimated from the corners) the truth stays inside the wider
    interval."""
    import json

    from clirun import run_cli

    path, f_true = board_render

    def cli(*extra):
        p = run_cli("calibrate", str(path), "--board", "9x6", "--json", *extra)
        assert p.returncode == 0, p.stderr
        out = json.loads(p.stdout)
        lo, hi = out["ci95_px"]
        assert lo <= f_true <= hi, out
        return out

    out = cli("--no-estimate-distortion")
    cal = calibrate(path, CalibrationOptions(detection=DetectionOptions(board=(9, 6))))
    assert out["focal_length_px"] == pytest.approx(cal.focal_length_px, rel=1e-9)
    cli()
