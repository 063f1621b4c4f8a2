"""calib/options.py: the options of every stage, their defaults and their checks."""

import dataclasses
import math

import pytest

from focalgrid.calib import (
    CalibrationOptions,
    DetectionOptions,
    FocalOptions,
    LensOptions,
    Target,
)
from focalgrid.calib.camera import Distortion
from focalgrid.calib.core import InputError
from focalgrid.calib.estimate import ALPHA_STAR_DEG, CovarianceModel, KappaMethod

W, H = 960, 540


def test_defaults():
    o = CalibrationOptions()
    assert o.angle_deg == ALPHA_STAR_DEG and o.confidence == 0.95
    assert o.focal.kappa_method is KappaMethod.RENORMALIZATION
    assert o.detection.target is Target.GRID and o.focal.min_tilt_deg == 0.0
    assert o.lens == LensOptions() and not o.lens.removes_distortion
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.angle_deg = 90.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.detection.board = (9, 6)


def test_check_normalises():
    o = CalibrationOptions(
        angle_deg="90",
        focal=FocalOptions(kappa_method="Half-Width", covariance_model="paper"),
        lens=LensOptions(estimate="K1"),
        detection=DetectionOptions(board="9x6", cell="25,20"),
    ).check((W, H))
    assert o.angle_deg == 90.0 and o.principal_point == ((W - 1) / 2, (H - 1) / 2)
    assert o.focal.kappa_method is KappaMethod.HALF_WIDTH
    assert o.focal.covariance_model is CovarianceModel("paper")
    assert o.lens.estimate == "k1" and o.detection.board == (9, 6)
    assert o.detection.cell == (25.0, 20.0)
    assert o.detection.target is Target.CHECKERBOARD  # implied by the board
    assert o.lens.removes_distortion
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
        ({"detection": DetectionOptions(target="hexagons")}, "hexagons"),
        ({"detection": DetectionOptions(board="2x2")}, "3x3"),
        ({"detection": DetectionOptions(cell="1,0")}, "two positive numbers"),
        ({"lens": LensOptions(estimate="k9")}, "k9"),
        (
            {"lens": LensOptions(estimate="k1", distortion=Distortion(0.1))},
            "give a distortion or estimate it, not both",
        ),
        ({"focal": FocalOptions(kappa_method="guess")}, "guess"),
        ({"focal": FocalOptions(covariance_model="magic")}, "magic"),
    ],
)
def test_check_raises_the_input_errors(kw, match):
    with pytest.raises(InputError, match=match):
        CalibrationOptions(**kw).check((W, H))


def test_the_pattern_is_exact_by_default_and_its_directions_checked():
    """The library's default is the design itself (renders: no pattern part);
    directions must make the angle."""
    from focalgrid.calib import PatternOptions
    from focalgrid.calib.pattern import PrintShape

    o = CalibrationOptions().check((W, H))
    assert o.pattern.source == "exact" and o.pattern.shape.is_exact
    assert o.pattern.directions(o.angle_deg) == pytest.approx(
        (90 - ALPHA_STAR_DEG / 2, 90 + ALPHA_STAR_DEG / 2)
    )
    assert o.pattern.directions(90.0, checkerboard=True) == (0.0, 90.0)
    good = PatternOptions(PrintShape.process_default(), (10.0, 10.0 + ALPHA_STAR_DEG))
    assert CalibrationOptions(pattern=good).check((W, H)).pattern.directions_deg
    for bad in ((10.0, 80.0), ("a", 1.0), (1.0,)):
        with pytest.raises(InputError):
            CalibrationOptions(pattern=PatternOptions(directions_deg=bad)).check((W, H))
    with pytest.raises(InputError, match="PrintShape"):
        CalibrationOptions(pattern=PatternOptions(shape="print")).check((W, H))


def test_verify_and_the_study_calibrate_renders_as_exact(monkeypatch):
    """focalgrid verify (addon.verify_steps.calibrate_render) and the study's
    trials (study.trials.focalgrid_trial) build CalibrationOptions whose pattern
    is exact: their renders' print is the design."""
    import focalgrid.calib.pipeline as pipeline
    from focalgrid.addon.verify_steps import calibrate_render
    from focalgrid.study.trials import focalgrid_trial

    seen = []

    class Stop(Exception):
        pass

    def fake(image, options=None):
        seen.append(options)
        raise Stop

    monkeypatch.setattr(pipeline, "calibrate", fake)
    with pytest.raises(Stop):
        calibrate_render(
            {
                "render": "x.png",
                "alpha_deg": ALPHA_STAR_DEG,
                "principal_point_px": [479.5, 269.5],
                "confidence": 0.95,
            }
        )
    with pytest.raises(Stop):
        focalgrid_trial(fake, "x.png", alpha_deg=ALPHA_STAR_DEG, principal_point=(1, 2))
    assert len(seen) == 2
    assert all(o.pattern.source == "exact" for o in seen)
