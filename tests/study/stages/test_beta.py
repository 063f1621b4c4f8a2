"""study/stages/beta.py: the minimum of the error curve against beta (a
parabola's vertex, None where it opens downward, nothing from fewer than three
usable rows), and the stage with the synthetic renderer: the pattern redesigned
at each beta with the same N and distance, the beta* pattern turned to each
beta, and the theory's variance (eq. 31) lowest at beta*."""

from __future__ import annotations

import pytest

from focalgrid.calib.estimate import BETA_STAR_DEG
from focalgrid.study.stages.beta import fixed_fit, redesigned_fit, stage_beta

BETAS = (40.0, 44.0, 49.1066053, 54.0, 58.0)


def _rows(vertex=47.0, curve=0.01, n=5):
    return [
        {
            "beta_deg": b,
            "n": n,
            "std_px": curve * (b - vertex) ** 2 + 1.0,
            "mean_sigma_px": 0.02 * (b - 50.0) ** 2 + 1.0,
        }
        for b in BETAS
    ]


def test_the_fits_find_the_vertex():
    fixed = fixed_fit(_rows())
    assert fixed["fixed_parabola_min_beta_deg"] == pytest.approx(47.0, abs=1e-9)
    assert fixed["fixed_argmin_measured_std_beta_deg"] == 49.1066053  # the nearest
    fit = redesigned_fit(_rows(vertex=52.0))
    assert fit["parabola_min_beta_deg"] == pytest.approx(52.0, abs=1e-9)
    assert fit["argmin_measured_std_beta_deg"] == 54.0
    assert fit["argmin_predicted_sigma_beta_deg"] == 49.1066053


def test_the_fits_refuse_what_has_no_minimum():
    down = fixed_fit(_rows(curve=-0.01))
    assert down["fixed_parabola_min_beta_deg"] is None
    assert redesigned_fit(_rows(curve=-0.01))["parabola_min_beta_deg"] is None
    few = _rows()
    for r in few[2:]:
        r["n"] = 2  # two results or fewer do not count
    assert fixed_fit(few) == {} and redesigned_fit(few) == {}
    assert fixed_fit(_rows()[:2]) == {}


def test_the_stage(small_config, synthetic_renderer):
    betas = (40.0, 49.1066053, 58.0)
    cfg = small_config(betas_deg=betas, beta_trials=3)
    res = stage_beta(cfg, synthetic_renderer)
    calls = synthetic_renderer.grid_calls
    base = calls[0]
    assert base["beta_deg"] is None and base["tilt_deg"] is None
    redesigned = [c for c in calls if c["beta_deg"] is not None]
    turned = [c for c in calls if c["tilt_deg"] is not None]
    # beta* is the base design itself, rendered once; the others redesigned with
    # its N and distance, and the base pattern turned to them
    assert [c["beta_deg"] for c in redesigned] == [40.0, 58.0]
    assert [c["tilt_deg"] for c in turned] == [40.0, 58.0]
    assert len(calls) == 5
    d = res.to_dict()
    assert [r["beta_deg"] for r in d["rows"]] == list(betas)
    assert [r["beta_deg"] for r in d["fixed_pattern_rows"]] == list(betas)
    for r in d["rows"] + d["fixed_pattern_rows"]:
        assert r["n"] + r["failures"] == 3
    theory = [r["theory_var_eq31"] for r in d["rows"]]
    assert min(theory) == theory[1]  # the optimum, beta* = 49.11 degrees
    assert d["beta_star_deg"] == pytest.approx(BETA_STAR_DEG)
    assert "parabola_min_beta_deg" in d and "fixed_parabola_min_beta_deg" in d
    # the beta* rows are the same renders and draws in both sweeps
    assert d["rows"][1]["std_px"] == d["fixed_pattern_rows"][1]["std_px"]
