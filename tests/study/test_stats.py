"""study/stats.py: the Wilson interval, trial statistics and the ratio interval,
against hand computations and seeded Monte Carlos."""

from __future__ import annotations

import math

import numpy as np
import pytest

from focalgrid.study.stats import ratio_ci, stats, summarise, wilson


def test_wilson_by_hand():
    # k = 8 of n = 10, z = 1.96: centre (0.8 + 0.19208) / 1.38416, half-width
    # 1.96 sqrt(0.016 + 0.0009604) / 1.38416
    lo, hi = wilson(8, 10)
    c = (0.8 + 1.96**2 / 20) / (1 + 1.96**2 / 10)
    h = 1.96 * math.sqrt(0.8 * 0.2 / 10 + 1.96**2 / 400) / (1 + 1.96**2 / 10)
    assert (lo, hi) == pytest.approx((c - h, c + h), abs=1e-12)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)  # tables


def test_wilson_edges_are_clipped_and_not_degenerate():
    lo, hi = wilson(0, 20)
    assert lo == 0.0 and 0.0 < hi < 0.2
    lo, hi = wilson(20, 20)
    assert hi == 1.0 and 0.8 < lo < 1.0


def test_wilson_covers_at_its_level():
    """A seeded Monte Carlo: the 95 % interval of p = 0.9 from n = 50 draws holds
    p in about 95 % of M = 4000 repetitions; the tolerance is 4 binomial standard
    errors of the measured coverage, sqrt(0.95 * 0.05 / M) ≈ 0.0034."""
    rng = np.random.default_rng(7)
    m, n, p = 4000, 50, 0.9
    ks = rng.binomial(n, p, size=m)
    hits = sum(lo <= p <= hi for lo, hi in (wilson(int(k), n) for k in ks))
    tol = 4 * math.sqrt(0.95 * 0.05 / m)
    # Wilson's coverage at n = 50, p = 0.9 is about 0.94 (it oscillates around
    # the nominal level); 0.02 allows for that oscillation.
    assert abs(hits / m - 0.95) <= tol + 0.02


def test_stats_by_hand():
    s = stats([1.0, -1.0, 2.0], [1.0, 2.0, 3.0], [True, False, True])
    assert s["n"] == 3
    assert s["bias_px"] == pytest.approx(2 / 3)
    assert s["std_px"] == pytest.approx(
        math.sqrt(((1 / 3) ** 2 + (5 / 3) ** 2 + (4 / 3) ** 2) / 2)
    )
    assert s["rms_px"] == pytest.approx(math.sqrt(2.0))
    assert s["mean_sigma_px"] == pytest.approx(2.0)
    assert s["rms_over_sigma"] == pytest.approx(math.sqrt(2.0) / 2)
    assert s["coverage"] == pytest.approx(2 / 3)
    assert s["coverage_ci95"] == pytest.approx(list(wilson(2, 3)))


def test_stats_empty_and_single():
    assert stats([], None, None) == {"n": 0}
    s = stats([0.5], None, None)
    assert s["std_px"] == 0.0 and "coverage" not in s and "mean_sigma_px" not in s


def test_stats_gaussian_monte_carlo():
    """n = 20000 seeded N(0.1, 0.5²) errors: bias within 4 σ/√n, std within
    4 σ/√(2n), and RMS/σ ≈ sqrt(1 + (0.1/0.5)²)."""
    rng = np.random.default_rng(2026)
    n, mu, sd = 20000, 0.1, 0.5
    e = rng.normal(mu, sd, n)
    s = stats(e, np.full(n, sd), None)
    assert abs(s["bias_px"] - mu) <= 4 * sd / math.sqrt(n)
    assert abs(s["std_px"] - sd) <= 4 * sd / math.sqrt(2 * n)
    assert s["rms_over_sigma"] == pytest.approx(math.sqrt(1 + 0.04), abs=0.02)


def test_summarise_counts_failures_apart():
    records = [
        {"ok": True, "err": 1.0, "std": 1.0, "inside": True, "seconds": 0.1},
        {"ok": True, "err": -1.0, "std": 1.0, "inside": True, "seconds": 0.3},
        {"ok": False, "error": "no lines", "seconds": 0.2},
        {"ok": False, "error": "no lines", "seconds": 0.5},
    ]
    s = summarise(records)
    assert s["n"] == 2 and s["failures"] == 2
    assert s["bias_px"] == 0.0 and s["coverage"] == 1.0
    assert s["seconds_per_image"] == pytest.approx(0.25)  # median of all four
    assert s["failure_messages"] == ["no lines"]
    o = summarise(records, with_sigma=False)
    assert "coverage" not in o and "mean_sigma_px" not in o


def test_ratio_ci_by_hand_and_by_monte_carlo():
    from scipy.stats import f as fdist

    lo, hi = ratio_ci(1.0, 11, 2.0, 21)
    assert lo == pytest.approx(math.sqrt(0.25 / fdist.ppf(0.975, 10, 20)))
    assert hi == pytest.approx(math.sqrt(0.25 / fdist.ppf(0.025, 10, 20)))
    assert lo < 0.5 < hi
    # Coverage of the true ratio 0.8 over M = 2000 seeded pairs of samples (n = 30
    # each); 4 binomial standard errors of the measured coverage.
    rng = np.random.default_rng(11)
    m, n = 2000, 30
    hits = 0
    for _ in range(m):
        a = rng.normal(0, 0.8, n).std(ddof=1)
        b = rng.normal(0, 1.0, n).std(ddof=1)
        lo, hi = ratio_ci(a, n, b, n)
        hits += lo <= 0.8 <= hi
    assert abs(hits / m - 0.95) <= 4 * math.sqrt(0.95 * 0.05 / m)
