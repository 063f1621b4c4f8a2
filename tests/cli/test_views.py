"""cli/views.py: one view's options from the command line's flags."""

from dataclasses import replace

import cv2
import numpy as np
import pytest

from focalgrid.calib.core.errors import InputError

#: OpenCV's sample camera (the real photos' reference calibration).
K = np.array([[536.45, 0.0, 342.05], [0.0, 536.45, 235.98], [0.0, 0.0, 1.0]])
D = np.array([-0.2659, -0.0414, 0.0020, -0.0003, 0.2419])


def test_distortion_flags_resolve_to_the_options(tmp_path):
    import argparse

    from focalgrid.calib.camera.distortion import DistortionModel
    from focalgrid.calib.photo import photo_options
    from focalgrid.cli.calibrate import add_distortion_arguments
    from focalgrid.cli.views import photo_setup

    def distortion_options(args, **kw):
        """The distortion the flags resolve to (the principal point only from
        ``--camera-file``), as one view's options take it."""
        setup, _ = photo_setup(args, **kw)
        return photo_options(replace(setup, principal_point=None))

    p = argparse.ArgumentParser()
    add_distortion_arguments(p)
    # a value starting with "-" needs the "=" form (argparse)
    o = distortion_options(p.parse_args(["--distortion=-0.2659,-0.0414@536.45"]))
    assert (
        o.lens.distortion.k2 == -0.0414
        and o.lens.distortion.reference_focal_px == 536.45
    )
    assert o.lens.estimate is None and o.principal_point is None
    o = distortion_options(p.parse_args(["--estimate-distortion"]))
    assert o.lens.estimate is DistortionModel.K1 and o.lens.distortion is None
    assert (
        distortion_options(
            p.parse_args(["--estimate-distortion", "k1k2"])
        ).lens.estimate
        == "k1k2"
    )
    assert distortion_options(p.parse_args([])).lens.estimate is None
    assert (
        distortion_options(p.parse_args([]), estimate_by_default=True).lens.estimate
        == "k1"
    )
    off = p.parse_args(["--no-estimate-distortion"])
    assert distortion_options(off, estimate_by_default=True).lens.estimate is None
    path = tmp_path / "cam.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", D)
    fs.release()
    o = distortion_options(p.parse_args(["--camera-file", str(path)]))
    assert o.principal_point == pytest.approx((342.05, 235.98))
    assert o.lens.distortion.reference_focal_px == pytest.approx(536.45)
    for bad in (
        ["--distortion", "0.1", "--camera-file", str(path)],
        ["--distortion", "0.1", "--estimate-distortion"],
        ["--no-estimate-distortion", "--estimate-distortion"],
        ["--distortion", "x"],
    ):
        with pytest.raises(InputError):
            distortion_options(p.parse_args(bad))
