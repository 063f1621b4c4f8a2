"""Image-level tests: synthetic images drawn here by exact projection of the design
(analytic anti-aliased strokes), calibrated at several lenses, rolls and principal
points; f must lie in its 95 % interval and within 0.1 % of the truth."""

import json
import math

import numpy as np
import pytest
from scipy.stats import t as student_t

from focalgrid.calib import Calibration, CalibrationOptions, FocalOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.estimate.kappa import KappaMethod
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

W, H = 960, 540


def _image(lens_mm=35.0, roll_deg=0.0, pp_offset=(0.0, 0.0), seed=0, **kw):
    f = lens_mm / 36.0 * W
    pp = ((W - 1) / 2 + pp_offset[0], (H - 1) / 2 + pp_offset[1])
    cam = Camera(f, W, H, pp)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    kw.setdefault("noise", 0.02)
    kw.setdefault("blur_px", 0.5)
    return sy.render_design(
        design, roll_deg=roll_deg, rng=np.random.default_rng(seed), **kw
    )


CASES = [
    dict(lens_mm=35.0),
    dict(lens_mm=24.0, roll_deg=12.0),
    dict(lens_mm=50.0, roll_deg=-20.0),
    dict(lens_mm=35.0, pp_offset=(30.0, -20.0)),
    dict(lens_mm=28.0, roll_deg=35.0, pp_offset=(-25.0, 15.0)),
    dict(lens_mm=35.0, roll_deg=90.0),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(map(str, c.values())))
def test_recovers_focal_length_within_interval(case):
    si = _image(seed=len(str(case)), clutter=4, **case)
    pp = si.camera.principal_point_px if "pp_offset" in case else None
    cal = calibrate(si.image, CalibrationOptions(principal_point=pp))
    f_true = si.camera.focal_length_px
    # one seed per case: a sanity bound of 4 sigma (a 95 % interval misses one
    # case in twenty by chance; coverage itself is the Monte Carlo claim of
    # test_pipeline_coverage.py)
    z = (cal.focal_length_px - f_true) / cal.std_px
    assert abs(z) <= 4.0, (cal.focal_length_px, cal.std_px, f_true)
    assert abs(cal.focal_length_px / f_true - 1) < 1e-3
    assert cal.kappa_method is KappaMethod.RENORMALIZATION
    n = len(si.segments[0])
    assert cal.n_lines[0] >= n - 2 and cal.n_lines[1] >= n - 2
    # vanishing points where the design puts them (to within a few sigma-ish px)
    got = np.sort(np.asarray(cal.vanishing_points_px), axis=0)
    want = np.sort(si.vanishing_points_px, axis=0)
    np.testing.assert_allclose(got, want, rtol=2e-3, atol=2.0)


def test_answer_does_not_depend_on_starting_guess_and_16_bit_and_colour():
    si = _image(seed=3, bit_depth=16)
    a = calibrate(
        si.image, CalibrationOptions(focal=FocalOptions(initial_focal_px=200.0))
    )
    b = calibrate(
        si.image, CalibrationOptions(focal=FocalOptions(initial_focal_px=20000.0))
    )
    assert a.focal_length_px == pytest.approx(b.focal_length_px, rel=1e-8)
    assert a.iterations >= 1
    rgb = np.repeat(si.image[..., None], 3, axis=2)
    c = calibrate(rgb, CalibrationOptions(focal=FocalOptions(initial_focal_px=900.0)))
    assert c.focal_length_px == pytest.approx(a.focal_length_px, rel=1e-6)


def test_half_width_kappa_is_the_pessimistic_rule_and_confidence_scales_interval():
    si = _image(seed=4)
    res = calibrate(si.image)
    hw = calibrate(
        si.image, CalibrationOptions(focal=FocalOptions(kappa_method="half-width"))
    )
    assert hw.kappa_method is KappaMethod.HALF_WIDTH
    assert hw.kappa > 10 * res.kappa  # eps = half the stroke width: far too safe
    assert hw.epsilon_px == pytest.approx(1.5, rel=0.25)  # 3 px strokes
    c90 = calibrate(si.image, CalibrationOptions(confidence=0.90))
    w95 = res.ci_px[1] - res.ci_px[0]
    w90 = c90.ci_px[1] - c90.ci_px[0]
    # Student's t on the noise level's degrees of freedom (about 2 (N - 2))
    t = student_t(res.dof)
    assert w90 / w95 == pytest.approx(t.ppf(0.95) / t.ppf(0.975), rel=1e-6)
    assert w95 == pytest.approx(2 * t.ppf(0.975) * res.std_px, rel=1e-9)
    assert t.ppf(0.975) > 1.96
    # kappa known (the residual rule alone): the normal quantile
    r90 = calibrate(
        si.image,
        CalibrationOptions(
            confidence=0.90, focal=FocalOptions(kappa_method="residual")
        ),
    )
    r95 = calibrate(
        si.image, CalibrationOptions(focal=FocalOptions(kappa_method="residual"))
    )
    assert math.isinf(r95.dof)
    assert (r90.ci_px[1] - r90.ci_px[0]) / (r95.ci_px[1] - r95.ci_px[0]) == (
        pytest.approx(1.6448536 / 1.9599640, rel=1e-6)
    )


def test_cli_json_and_overlay(tmp_path, capsys):
    import cv2

    si = _image(seed=5)
    path = tmp_path / "grid.png"
    cv2.imwrite(str(path), si.image)
    out_png = tmp_path / "overlay.png"
    rc = main(
        [
            "calibrate",
            str(path),
            "--json",
            "--sensor-width",
            "36",
            "--overlay",
            str(out_png),
        ]
    )
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for key in (
        "focal_length_px",
        "std_px",
        "ci95_px",
        "confidence",
        "kappa",
        "kappa_method",
        "epsilon_px",
        "n_lines",
        "vanishing_points_px",
        "principal_point_px",
        "angle_deg",
        "iterations",
        "focal_length_mm",
    ):
        assert key in d
    assert d["focal_length_mm"] == pytest.approx(35.0, rel=1e-3)
    assert d["ci95_px"][0] < d["focal_length_px"] < d["ci95_px"][1]
    pic = cv2.imread(str(out_png))
    assert pic.shape == (H, W, 3)
    # both family colours are present
    for colour in ((40, 40, 230), (230, 120, 20)):
        assert np.any(np.all(np.abs(pic.astype(int) - colour) < 30, axis=2))


def test_calibration_to_dict_is_plain_json():
    si = _image(seed=6)
    cal = calibrate(si.image)
    assert isinstance(cal, Calibration)
    text = json.dumps(cal.to_dict())
    assert json.loads(text)["n_lines"] == list(cal.n_lines)
    assert math.isfinite(cal.std_px) and cal.std_px > 0


def test_package_level_calibrate_is_callable_even_after_importing_the_module():
    import focalgrid.calib as calib
    import focalgrid.calib.pipeline  # noqa: F401  (the module has its own name)

    si = _image(seed=7)
    cal = calib.calibrate(si.image)
    assert isinstance(cal, calib.Calibration)
    assert abs(cal.focal_length_px / si.camera.focal_length_px - 1) < 1e-3
