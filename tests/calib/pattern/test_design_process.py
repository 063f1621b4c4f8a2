"""The maker's limits in the design: the smallest feature of each process, refusing
a stroke under it, and adapting by a larger plate or wider strokes."""

from __future__ import annotations

import json

import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import (
    Adapt,
    Design,
    DesignParams,
    MakerLimits,
    Process,
    default_camera,
    design_pattern,
    fit_to_limits,
    narrowest_stroke_mm,
    params_of,
)


@pytest.fixture(scope="module")
def camera():
    return default_camera()[0]


@pytest.fixture(scope="module")
def default(camera):
    return design_pattern(DesignParams(camera=camera))


def _widths(design):
    return [
        w
        for f in design.families
        for s in f.strokes
        for w in (s.width0_mm, s.width1_mm)
    ]


def test_smallest_features():
    assert MakerLimits("fdm").min_feature_mm == 0.4
    assert MakerLimits("fdm", nozzle_mm=0.25).min_feature_mm == 0.25
    assert MakerLimits("laser").min_feature_mm == 0.15
    assert MakerLimits(Process.PRINT).min_feature_mm == pytest.approx(2 * 25.4 / 300)
    assert MakerLimits("print", dpi=600).min_feature_mm == pytest.approx(25.4 / 300)
    with pytest.raises(InputError, match="unknown process"):
        MakerLimits("cnc")
    with pytest.raises(InputError, match="positive"):
        MakerLimits("fdm", nozzle_mm=0)


def test_the_default_design_is_under_an_fdm_nozzle_and_is_refused(camera, default):
    assert 0.35 < narrowest_stroke_mm(default) < 0.4
    with pytest.raises(InputError) as exc:
        design_pattern(DesignParams(camera=camera, limits=MakerLimits("fdm")))
    msg = str(exc.value)
    assert "\n" not in msg and "0.351 mm" in msg and "0.4 mm FDM nozzle" in msg
    assert "--adapt plate" in msg and "--adapt strokes" in msg


@pytest.mark.parametrize("adapt", list(Adapt))
def test_adapting_to_fdm_leaves_no_stroke_under_the_nozzle(camera, default, adapt):
    d = design_pattern(
        DesignParams(camera=camera, limits=MakerLimits("fdm"), adapt=adapt)
    )
    assert min(_widths(d)) >= 0.4
    # every stroke quadrilateral is at least 0.4 mm across at both ends
    for fam in d.families:
        for s in fam.strokes:
            q = s.polygon()
            assert ((q[3] - q[0]) ** 2).sum() ** 0.5 >= 0.4 - 1e-12
            assert ((q[2] - q[1]) ** 2).sum() ** 0.5 >= 0.4 - 1e-12
    fab = d.extra["fabrication"]
    assert fab["adapted"] == adapt.value and fab["min_feature_mm"] == 0.4
    assert fab["narrowest_before_mm"] == pytest.approx(narrowest_stroke_mm(default))
    assert fab["narrowest_stroke_mm"] < 0.4 * 1.01  # not more than needed
    if adapt is Adapt.PLATE:
        assert d.stroke_width_px == default.stroke_width_px
        assert d.plate.width_mm > default.plate.width_mm
        assert d.distance_mm > default.distance_mm
    else:
        assert d.plate.width_mm == pytest.approx(default.plate.width_mm)
        assert d.stroke_width_px > default.stroke_width_px
    assert d.lines_per_family == default.lines_per_family
    # the record survives the JSON
    assert Design.from_json(d.to_json()).extra["fabrication"] == fab


def test_a_process_the_design_meets_changes_nothing_but_the_record(camera, default):
    d = design_pattern(DesignParams(camera=camera, limits=MakerLimits("laser")))
    assert d.extra["fabrication"]["adapted"] is None
    a, b = d.to_dict(), default.to_dict()
    a.pop("extra")
    assert json.dumps(a) == json.dumps(b)
    assert "extra" not in b  # the default design JSON has no new key


def test_fit_to_limits_on_a_loaded_design_re_derives_it(camera, default):
    assert design_pattern(params_of(default)).to_json() == default.to_json()
    loaded = Design.from_json(default.to_json())
    for adapt in Adapt:
        a = fit_to_limits(loaded, MakerLimits("fdm"), adapt)
        assert min(_widths(a)) >= 0.4
    with pytest.raises(InputError, match="under"):
        fit_to_limits(loaded, MakerLimits("print", dpi=100))


def test_a_hand_edited_design_is_not_adapted(default):
    d = json.loads(default.to_json())
    d["families"][0]["strokes"][0]["width0_mm"] *= 0.5
    with pytest.raises(InputError, match="cannot be re-derived"):
        fit_to_limits(Design.from_dict(d), MakerLimits("fdm"), "plate")


def test_adapt_needs_a_process_and_strokes_need_room(camera):
    with pytest.raises(InputError, match="needs the process"):
        design_pattern(DesignParams(camera=camera, adapt=Adapt.PLATE))
    with pytest.raises(InputError, match="cannot adapt the strokes"):
        design_pattern(
            DesignParams(
                camera=camera,
                limits=MakerLimits("fdm", nozzle_mm=4.0),
                adapt=Adapt.STROKES,
            )
        )


def test_a_fitted_design_keeps_its_record(camera):
    d = design_pattern(
        DesignParams(camera=camera, limits=MakerLimits("fdm"), adapt=Adapt.PLATE)
    )
    again = fit_to_limits(Design.from_json(d.to_json()), MakerLimits("fdm"))
    assert again.extra["fabrication"]["adapted"] == "plate"
    other = fit_to_limits(d, MakerLimits("laser"))
    assert other.extra["fabrication"]["process"] == "laser"
