"""The pipeline (calib/pipeline.py): CalibrationOptions and its checks, and
calibrate(image, options) with the typed budget it carries."""

import dataclasses
import importlib
import importlib.util
import math

import numpy as np
import pytest

import focalgrid.calib as calib
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.estimate.kappa import KappaMethod
from focalgrid.calib.estimate.nvector import CovarianceModel
from focalgrid.calib.estimate.theory import ALPHA_STAR_DEG
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.pipeline import Calibration, CalibrationOptions, Target, calibrate
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540


def test_defaults():
    o = CalibrationOptions()
    assert o.angle_deg == ALPHA_STAR_DEG and o.confidence == 0.95
    assert o.kappa_method is KappaMethod.RENORMALIZATION
    assert o.target is Target.GRID and o.min_tilt_deg == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.angle_deg = 90.0


def test_check_normalises():
    o = CalibrationOptions(
        angle_deg="90",
        kappa_method="Half-Width",
        covariance_model="paper",
        estimate_distortion="K1",
        board="9x6",
    ).check((W, H))
    assert o.angle_deg == 90.0 and o.principal_point == ((W - 1) / 2, (H - 1) / 2)
    assert o.kappa_method is KappaMethod.HALF_WIDTH
    assert o.covariance_model is CovarianceModel("paper")
    assert o.estimate_distortion == "k1" and o.board == (9, 6)
    assert o.target is Target.CHECKERBOARD  # implied by the board
    assert o.check((W, H)) == o  # idempotent


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"angle_deg": 180.0}, r"in \(0, 180\) degrees, got 180"),
        ({"angle_deg": "wide"}, "the angle must be a number, got 'wide'"),
        ({"confidence": 1.5}, r"confidence must be in \(0, 1\), got 1.5"),
        ({"confidence": None}, "confidence must be a number, got None"),
        ({"principal_point": (1.0, math.nan)}, "principal point must be two numbers"),
        ({"principal_point": "centre"}, "principal point must be two numbers"),
        ({"target": "hexagons"}, "hexagons"),
        ({"estimate_distortion": "k9"}, "k9"),
        (
            {"estimate_distortion": "k1", "distortion": object()},
            "give a distortion or estimate it, not both",
        ),
        ({"board": "2x2"}, "3x3"),
    ],
)
def test_check_raises_the_same_input_errors(kw, match):
    with pytest.raises(InputError, match=match):
        CalibrationOptions(**kw).check((W, H))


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
