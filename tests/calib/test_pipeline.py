"""The pipeline (calib/pipeline.py): CalibrationOptions and its checks, and
calibrate(image, options) with the typed budget it carries."""

import importlib
import importlib.util

import numpy as np
import pytest

import focalgrid.calib as calib
from focalgrid.calib import (
    Calibration,
    CalibrationOptions,
    calibrate,
)
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540


def test_the_module_and_the_function_have_different_names():
    assert importlib.util.find_spec("focalgrid.calib.calibrate") is None
    assert calib.calibrate is calibrate
    assert calib.CalibrationOptions is CalibrationOptions
    assert not callable(importlib.import_module("focalgrid.calib.pipeline"))


@pytest.fixture(scope="module")
def image():
    cam = Camera(35.0 / 36.0 * W, W, H, ((W - 1) / 2, (H - 1) / 2))
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    return sy.render_design(
        design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(11)
    )


def test_calibrate_carries_its_budget(image):
    cal = calibrate(image.image)
    assert isinstance(cal, Calibration)
    assert cal.to_dict() == calibrate(image.image, CalibrationOptions()).to_dict()
    b = cal.budget
    assert b.std_px == cal.std_px and b.dof == cal.dof
    assert b.std_lines_px == cal.std_lines_px
    assert b.variance_inflation == cal.variance_inflation
    lo, hi = cal.ci_px
    assert lo < image.camera.focal_length_px < hi
    f_mm = cal.with_sensor_width(36.0).focal_length_mm
    assert f_mm == pytest.approx(35.0, rel=3e-3)
