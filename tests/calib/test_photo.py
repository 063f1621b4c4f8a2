"""One photo set-up (calib/photo.py): PhotoSetup -> CalibrationOptions, the same
for the command line, the Blender operator and calibrate_photo."""

import argparse
import json

import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions
from focalgrid.calib.camera.distortion import Distortion, DistortionModel
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.photo import (
    MIN_TILT_WITH_DISTORTION_DEG,
    DistortionSetup,
    PhotoSetup,
    photo_options,
)
from focalgrid.cli.calibrate import add_arguments
from focalgrid.cli.views import photo_setup

PP = (330.5, 241.25)


@pytest.fixture
def camera_file(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(
        json.dumps(
            {
                "camera_matrix": [[700.0, 0, PP[0]], [0, 700.0, PP[1]], [0, 0, 1]],
                "dist_coeffs": [-0.15, 0, 0, 0, 0],
                "image_size": [640, 480],
                "covariance": {
                    "parameters": ["cx", "cy", "k1"],
                    "matrix": [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-6]],
                    "dof": 11,
                },
            }
        )
    )
    return path


def test_pinhole_at_the_image_centre():
    o = photo_options(PhotoSetup())
    assert o.principal_point is None and o.lens.distortion is None
    assert o.lens.estimate is None and o.lens.camera_uncertainty is None
    assert o.focal.min_tilt_deg == 0.0


def test_min_tilt_rule_and_an_explicit_value():
    est = photo_options(PhotoSetup(DistortionSetup.ESTIMATED))
    assert est.lens.estimate is DistortionModel.K1
    assert est.focal.min_tilt_deg == MIN_TILT_WITH_DISTORTION_DEG == 20.0
    given = PhotoSetup(DistortionSetup.GIVEN, coefficients=Distortion(-0.1))
    assert photo_options(given).lens.distortion.k1 == -0.1
    assert photo_options(given).focal.min_tilt_deg == 20.0
    assert photo_options(PhotoSetup(min_tilt_deg=5.0)).focal.min_tilt_deg == 5.0
    kept = photo_options(PhotoSetup(DistortionSetup.ESTIMATED, min_tilt_deg=0.0))
    assert kept.focal.min_tilt_deg == 0.0


def test_other_settings_are_kept():
    base = CalibrationOptions(
        angle_deg=90.0, confidence=0.9, detection=DetectionOptions(board=(9, 6))
    )
    o = photo_options(PhotoSetup("estimated", model="k1k2"), base)
    assert (o.angle_deg, o.detection.board, o.confidence) == (90.0, (9, 6), 0.9)
    assert o.lens.estimate is DistortionModel.K1K2


def test_camera_file(camera_file):
    o = photo_options(
        PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=camera_file),
        image_size=(640, 480),
    )
    assert o.principal_point == pytest.approx(PP)
    assert (
        o.lens.distortion.k1 == -0.15 and o.lens.distortion.reference_focal_px == 700.0
    )
    assert o.lens.camera_uncertainty.dof == 11
    assert o.focal.min_tilt_deg == 20.0
    exact = photo_options(
        PhotoSetup(
            DistortionSetup.CAMERA_FILE,
            camera_file=camera_file,
            camera_uncertainty=False,
        )
    )
    assert exact.lens.camera_uncertainty is None
    # a given principal point replaces the file's, and its uncertainty
    moved = photo_options(
        PhotoSetup(
            DistortionSetup.CAMERA_FILE, camera_file=camera_file, principal_point=(1, 2)
        )
    )
    assert moved.principal_point == (1, 2)
    assert list(moved.lens.camera_uncertainty.std()[1:4]) == [
        0.0,
        0.0,
        pytest.approx(1e-3),
    ]
    with pytest.raises(InputError, match="640x480 px images, the photo is 64x48"):
        photo_options(
            PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=camera_file),
            image_size=(64, 48),
        )


def test_bad_setups():
    with pytest.raises(InputError, match="coefficients"):
        photo_options(PhotoSetup(DistortionSetup.GIVEN))
    with pytest.raises(InputError, match="camera file"):
        photo_options(PhotoSetup(DistortionSetup.CAMERA_FILE))
    with pytest.raises(InputError):
        photo_options(PhotoSetup("fisheye"))


def _cli(argv):
    p = argparse.ArgumentParser()
    add_arguments(p)
    return photo_setup(p.parse_args(["photo.png", *argv]), estimate_by_default=True)


def test_the_command_line_maps_onto_the_same_setup(camera_file):
    setup, label = _cli([])
    assert setup == PhotoSetup(DistortionSetup.ESTIMATED, distortion_required=False)
    assert label == "estimated (k1, default)"
    setup, label = _cli(["--estimate-distortion", "division", "--min-tilt", "3"])
    assert setup == PhotoSetup(
        DistortionSetup.ESTIMATED, model=DistortionModel.DIVISION, min_tilt_deg=3.0
    )
    setup, _ = _cli(["--no-estimate-distortion", "--principal-point", "1,2"])
    assert photo_options(setup).principal_point == (1.0, 2.0)
    assert photo_options(setup).focal.min_tilt_deg == 0.0
    setup, _ = _cli(["--camera-file", str(camera_file), "--no-camera-uncertainty"])
    assert setup == PhotoSetup(
        DistortionSetup.CAMERA_FILE,
        camera_file=str(camera_file),
        camera_uncertainty=False,
    )
    with pytest.raises(InputError, match="not both"):
        _cli(["--camera-file", str(camera_file), "--distortion", "0.1"])
