"""Line-level Monte Carlo: the predicted sqrt(V[f]) (eq. 2 -> 8 -> 14) must match the
spread of f over seeded trials, the 95 % interval must cover ~95 % of them, and the
optimal grid must beat the square grid by the predicted variance ratio (~0.78)."""

import math

import numpy as np
import pytest
from mcstats import (
    coverage_bounds,
    mean_bound,
    std_ratio_bounds,
    variance_ratio_bounds,
    within,
)

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.estimate.focal import estimate_focal, predict_focal_std
from focalgrid.calib.estimate.nvector import CovarianceModel
from focalgrid.calib.synth import synthetic as sy

ALPHA_STAR = math.radians(66.42182152)
THETA_STAR = math.radians(50.76847951)
THETA_SQUARE = math.radians(58.6106)
CAM = Camera(1000.0, 1280, 960)


def eq31_variance(alpha: float, theta: float) -> float:
    """Eq. 31 (theta = theta') without the factor 72 kappa r^5/(N(N^2-1)fd^2l^3)."""
    ca, c, s = math.cos(alpha), math.cos(theta), math.sin(theta)
    b = c - c * ca
    mmk2 = (math.sin(alpha) ** 4 - 2 * b * b - 2 * b * b * ca) / math.sin(alpha) ** 2
    return 2 * s * b * b / ((2 * c * c - 2 * c * c * ca) ** 2 * mmk2)


def run(
    alpha,
    theta,
    *,
    trials,
    seed,
    density=0.5,
    length=400.0,
    n_lines=11,
    model=CovarianceModel.PAPER,
    f0=700.0,
):
    beta = sy.beta_for_theta(alpha, theta)
    segs = sy.lattice_segments(
        CAM,
        alpha_rad=alpha,
        beta_rad=beta,
        n_lines=n_lines,
        spacing=length / (n_lines - 1),
        length=length,
        distance=1000.0,
    )
    rng = np.random.default_rng(seed)
    fs, ss = [], []
    chunk = 2000
    for start in range(0, trials, chunk):
        sim = sy.simulate_line_fits(
            segs,
            epsilon_px=1.0,
            density=density,
            trials=min(chunk, trials - start),
            rng=rng,
        )
        est = estimate_focal(
            sim.families,
            angle_rad=alpha,
            principal_point=CAM.principal_point_px,
            kappa=sim.kappa,
            initial_focal_px=np.full(min(chunk, trials - start), f0),
            covariance_model=model,
        )
        assert np.all(est.converged)
        fs.append(est.focal_length_px)
        ss.append(est.std_px)
    pred = predict_focal_std(
        segs,
        focal_length_px=CAM.focal_length_px,
        principal_point=CAM.principal_point_px,
        angle_deg=math.degrees(alpha),
        kappa=1.0 / density,
        covariance_model=model,
    )
    return np.concatenate(fs), np.concatenate(ss), pred


@pytest.mark.parametrize("model", list(CovarianceModel))
def test_predicted_std_and_coverage_optimal_grid(model):
    f, s, pred = run(ALPHA_STAR, THETA_STAR, trials=2000, seed=11, model=model)
    emp = f.std(ddof=1)
    # sqrt(V[f]) is first order in the noise: allow 2 % of model error on top of
    # the sampling bounds of 2000 trials (~5 %)
    assert within(emp / pred, std_ratio_bounds(len(f)), allowance=0.02), (emp, pred)
    assert abs(np.mean(s) / pred - 1) < 0.05  # per-trial sigma agrees with prediction
    coverage = np.mean(np.abs(f - CAM.focal_length_px) <= 1.96 * s)
    assert within(coverage, coverage_bounds(len(f))), coverage
    assert abs(np.mean(f) - CAM.focal_length_px) < mean_bound(len(f), emp)


def test_square_grid_coverage_and_start_independence():
    f1, s1, pred = run(math.pi / 2, THETA_SQUARE, trials=1000, seed=5, f0=300.0)
    f2, _, _ = run(math.pi / 2, THETA_SQUARE, trials=1000, seed=5, f0=3000.0)
    np.testing.assert_allclose(f1, f2, rtol=1e-7)
    assert within(f1.std(ddof=1) / pred, std_ratio_bounds(len(f1)), allowance=0.02)
    coverage = np.mean(np.abs(f1 - CAM.focal_length_px) <= 1.96 * s1)
    assert within(coverage, coverage_bounds(len(f1))), coverage


def test_optimal_vs_square_variance_ratio():
    predicted = eq31_variance(ALPHA_STAR, THETA_STAR) / eq31_variance(
        math.pi / 2, THETA_SQUARE
    )
    assert predicted == pytest.approx(0.78196029, abs=1e-6)
    # same N, d, l, r; each grid at its own optimal pose; small l / r
    opt, _, p_opt = run(
        ALPHA_STAR, THETA_STAR, trials=8000, seed=21, density=0.25, length=200.0
    )
    sq, _, p_sq = run(
        math.pi / 2, THETA_SQUARE, trials=8000, seed=22, density=0.25, length=200.0
    )
    ratio = opt.var(ddof=1) / sq.var(ddof=1)
    # two independent samples of 8000: the F distribution's tails (~ +-7 %)
    assert within(ratio / predicted, variance_ratio_bounds(len(opt), len(sq))), ratio
    assert abs((p_opt / p_sq) ** 2 - predicted) < 0.02
