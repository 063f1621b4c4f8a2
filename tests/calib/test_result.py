"""calib/result.py: the Calibration's 95 % interval (Student's t at its degrees
of freedom), f in mm, the copy with a sensor width, and the ``--json`` object
(plain JSON: no NaN or inf, the optional keys only when they apply)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.stats import norm
from scipy.stats import t as student_t

from focalgrid.calib import calibrate
from focalgrid.calib.camera import Distortion
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.estimate import KappaMethod
from focalgrid.calib.options import Target
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.result import Calibration
from focalgrid.calib.synth import synthetic as sy


def _cal(**kw) -> Calibration:
    base = dict(
        focal_length_px=1000.0,
        std_px=2.0,
        ci_px=(996.0, 1004.0),
        confidence=0.95,
        kappa=0.5,
        kappa_method=KappaMethod.RENORMALIZATION,
        epsilon_px=0.1,
        kappa_estimates={"renormalization": 0.5, "residual": 0.6},
        n_lines=(11, 11),
        vanishing_points_px=np.array([[1e4, -200.0], [np.inf, np.inf]]),
        principal_point_px=(959.5, 539.5),
        angle_deg=66.4,
        iterations=3,
        image_size=(1920, 1080),
        target=Target.GRID,
        segments=[np.zeros((11, 2, 2)), np.zeros((11, 2, 2))],
        rejected_segments=np.zeros((2, 2, 2)),
    )
    base.update(kw)
    return Calibration(**base)


@pytest.mark.parametrize("dof", [3.0, 18.5, 200.0, math.inf])
def test_ci95_is_students_t(dof):
    cal = _cal(dof=dof)
    q = norm.ppf(0.975) if math.isinf(dof) else student_t.ppf(0.975, dof)
    lo, hi = cal.ci95_px
    assert lo == pytest.approx(1000.0 - q * 2.0, rel=1e-12)
    assert hi == pytest.approx(1000.0 + q * 2.0, rel=1e-12)


def test_focal_length_in_mm_and_the_sensor_width():
    cal = _cal()
    assert cal.focal_length_mm is None
    mm = cal.with_sensor_width(36.0)
    assert mm.focal_length_mm == pytest.approx(1000.0 * 36.0 / 1920)
    assert mm is not cal and cal.sensor_width_mm is None
    assert mm.with_sensor_width(None).focal_length_mm is None
    for bad in (0.0, -36.0, math.nan, math.inf):
        with pytest.raises(InputError, match="sensor width"):
            cal.with_sensor_width(bad)


def test_to_dict_is_plain_json():
    d = _cal(dof=math.inf, tilt_deg=math.nan, renormalization_c=(0.8, 0.9)).to_dict()
    text = json.dumps(d, allow_nan=False)  # no NaN or inf anywhere
    back = json.loads(text)
    assert back["vanishing_points_px"] == [[1e4, -200.0], [None, None]]
    assert back["dof"] is None and back["tilt_deg"] is None
    assert back["n_rejected"] == 2 and back["kappa_method"] == "renormalization"
    assert back["ci95_px"] == list(_cal().ci95_px) and back["ci_px"] == [996, 1004]
    assert back["distortion"] is None and back["board"] is None
    assert "method" not in back and "sensor_width_mm" not in back
    assert back["conditional_on_principal_point"] is True


def test_to_dict_of_the_defaults_is_plain_json():
    json.dumps(_cal().to_dict(), allow_nan=False)


def test_to_dict_optional_keys():
    d = _cal(
        board=(9, 6),
        method="every corner of the 9x6 board",
        distortion=Distortion(-0.1, reference_focal_px=900.0),
        distortion_source="given",
    ).with_sensor_width(36.0)
    out = d.to_dict()
    assert out["board"] == [9, 6] and out["method"].startswith("every corner")
    assert out["sensor_width_mm"] == 36.0
    assert out["focal_length_mm"] == pytest.approx(1000.0 * 36.0 / 1920)
    # the distortion is reported normalised by the calibrated f
    expected = Distortion(-0.1, reference_focal_px=900.0).to_dict(1000.0)
    assert out["distortion"] == expected and out["distortion_source"] == "given"


def test_a_real_calibrations_dict_repeats_its_fields():
    cam = Camera(600.0, 640, 360)
    design = design_pattern(DesignParams(camera=cam))
    img = sy.render_design(design, noise=0.01, rng=np.random.default_rng(0)).image
    cal = calibrate(img)
    d = json.loads(json.dumps(cal.to_dict(), allow_nan=False))
    assert d["focal_length_px"] == cal.focal_length_px
    assert d["std_px"] == cal.std_px
    assert d["n_lines"] == list(cal.n_lines)
    assert d["image_size_px"] == [640, 360]
    assert d["ci95_px"] == list(cal.ci95_px)
    assert d["ci95_px"][0] <= cam.focal_length_px <= d["ci95_px"][1]
