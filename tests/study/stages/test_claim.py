"""study/stages/claim.py: the measured ratios optimal / square and the std
ratio's 95 % interval (the F distribution's), and the stage with the synthetic
renderer: the square grid at 90 degrees with the optimal pattern's N and
distance, the paper's predicted ratio beside the measured one."""

from __future__ import annotations

import math

import pytest
from scipy.stats import f as fdist

from focalgrid.study.config import GOAL_PREDICTED_STD_RATIO
from focalgrid.study.stages.claim import claim_ratios, held_equal, stage_claim


def _stats(n, std, rms, sigma):
    return {"n": n, "std_px": std, "rms_px": rms, "mean_sigma_px": sigma}


def test_claim_ratios():
    o, s = _stats(40, 0.9, 1.0, 0.8), _stats(30, 1.2, 1.5, 1.0)
    r = claim_ratios(o, s)
    assert r["measured_std_ratio"] == pytest.approx(0.75)
    assert r["measured_rms_ratio"] == pytest.approx(1.0 / 1.5)
    assert r["predicted_sigma_ratio"] == pytest.approx(0.8)
    lo, hi = r["std_ratio_ci95"]
    # var ratio / F quantiles of (39, 29) degrees of freedom, square-rooted
    assert lo == pytest.approx(0.75 / math.sqrt(fdist.ppf(0.975, 39, 29)))
    assert hi == pytest.approx(0.75 / math.sqrt(fdist.ppf(0.025, 39, 29)))
    assert lo < 0.75 < hi


@pytest.mark.parametrize(
    ("o", "s"),
    [
        ({"n": 0}, _stats(30, 1.2, 1.5, 1.0)),
        (_stats(40, 0.9, 1.0, 0.8), {"n": 0}),
        (_stats(40, 0.9, 1.0, 0.8), _stats(30, 0.0, 1.5, 1.0)),
    ],
)
def test_no_ratio_without_results(o, s):
    assert claim_ratios(o, s) == {}


def test_held_equal_names_the_shared_distance_and_n():
    text = held_equal(812.345, 11)
    assert "(812.3 mm)" in text and "(N = 11)" in text


def test_the_stage(small_config, synthetic_renderer):
    cfg = small_config(claim_trials=3)
    d = stage_claim(cfg, synthetic_renderer).to_dict()
    opt_call, sq_call = synthetic_renderer.grid_calls
    assert opt_call["alpha_deg"] is None and sq_call["alpha_deg"] == 90.0
    o, s = d["optimal"], d["square"]
    assert sq_call["lines_per_family"] == o["lines_per_family"] == s["lines_per_family"]
    assert sq_call["distance_mm"] == o["distance_mm"] == s["distance_mm"]
    assert o["alpha_deg"] == pytest.approx(66.42182152, abs=1e-6)
    assert s["alpha_deg"] == 90.0 and s["beta_deg"] != o["beta_deg"]
    assert o["n"] + o["failures"] == s["n"] + s["failures"] == 3
    assert d["predicted_std_ratio"] == pytest.approx(GOAL_PREDICTED_STD_RATIO, abs=1e-4)
    assert d["measured_std_ratio"] == pytest.approx(o["std_px"] / s["std_px"])
    assert f"(N = {o['lines_per_family']})" in d["held_equal"]
