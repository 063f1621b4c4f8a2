"""The paper's optimality theory (sections 6-8) against its published numbers and a
brute-force minimisation of eq. 31."""

import json
import math

import numpy as np
import pytest
from clirun import run_cli
from scipy.optimize import minimize

from focalgrid.calib.estimate import theory

TOL = 1e-8  # the paper prints 8-10 digits, truncated


def test_theorem2_numbers():
    assert theory.ALPHA_STAR_DEG == pytest.approx(66.42182152, abs=TOL)
    assert theory.THETA_STAR_DEG == pytest.approx(50.76847951, abs=TOL)
    # β* is printed with 7 decimals only: compare at that precision, and with the
    # closed form acos √(3/7) at 1e-8 via eq. 53 from θ*.
    assert theory.BETA_STAR_DEG == pytest.approx(49.1066053, abs=1e-7)
    beta53 = theory.beta_for_theta(theory.ALPHA_STAR, theory.THETA_STAR)
    assert math.degrees(beta53) == pytest.approx(theory.BETA_STAR_DEG, abs=TOL)
    assert theory.normalised_variance(theory.ALPHA_STAR) == pytest.approx(
        0.78196029, abs=TOL
    )


def test_theorem1_at_alpha_star_agrees_with_theorem2():
    assert math.degrees(theory.optimal_theta(theory.ALPHA_STAR)) == pytest.approx(
        theory.THETA_STAR_DEG, abs=1e-10
    )
    assert math.degrees(theory.optimal_beta(theory.ALPHA_STAR)) == pytest.approx(
        theory.BETA_STAR_DEG, abs=1e-10
    )
    assert math.degrees(
        theory.image_angle(theory.ALPHA_STAR, theory.THETA_STAR)
    ) == pytest.approx(90.0, abs=1e-9)


def test_square_grid_numbers():
    s = theory.optimal_grid_summary()
    assert s["square_theta_deg"] == pytest.approx(58.6106, abs=1e-4)
    assert s["square_beta_deg"] == pytest.approx(47.4422, abs=1e-4)
    assert s["std_ratio"] == pytest.approx(0.8843, abs=1e-4)


@pytest.mark.parametrize("alpha_deg", [30.0, 50.0, theory.ALPHA_STAR_DEG, 90.0, 120.0])
def test_theorem1_matches_brute_force_minimum_of_eq31(alpha_deg):
    alpha = math.radians(alpha_deg)
    # Coarse grid over (θ, θ'), then a local polish: no use of Theorem 1.
    ts = np.radians(np.linspace(0.5, 89.5, 180))
    vals = np.array([[theory.variance_eq31(a, b, alpha) for b in ts] for a in ts])
    i, j = np.unravel_index(np.argmin(vals), vals.shape)
    res = minimize(
        lambda x: theory.variance_eq31(x[0], x[1], alpha),
        x0=[ts[i], ts[j]],
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000},
    )
    th = theory.optimal_theta(alpha)
    assert res.x[0] == pytest.approx(th, abs=1e-5)
    assert res.x[1] == pytest.approx(th, abs=1e-5)
    assert res.fun == pytest.approx(theory.variance_eq31(th, th, alpha), rel=1e-9)


@pytest.mark.parametrize("alpha_deg", [40.0, 66.0, 90.0, 140.0])
def test_eq31_on_the_diagonal_is_eq45(alpha_deg):
    """Eq. 31 with θ = θ' reduces to eq. 45: 9/(N(N²−1)) F(sin²(α/2), sin θ)."""
    alpha = math.radians(alpha_deg)
    a = math.sin(alpha / 2) ** 2
    lo = math.degrees(math.asin(math.sqrt(a)))
    for th in np.radians(np.linspace(lo + 0.5, 89.0, 5)):
        v31 = theory.variance_eq31(th, th, alpha, n_lines=3)
        v45 = 9.0 / (3 * 8) * theory.F_eq47(a, math.sin(th))
        assert v31 == pytest.approx(v45, rel=1e-12)


def test_beta_from_eq53_matches_standard_pose_geometry():
    # Standard pose: directions m = cos(α/2) s ± sin(α/2) t with s receding at β.
    for alpha_deg, beta_deg in [(66.4, 49.1), (90.0, 30.0), (50.0, 60.0)]:
        alpha, beta = math.radians(alpha_deg), math.radians(beta_deg)
        s = np.array([0.0, -math.cos(beta), math.sin(beta)])
        t = np.array([1.0, 0.0, 0.0])
        m = math.cos(alpha / 2) * s + math.sin(alpha / 2) * t
        theta = math.acos(m[2])
        assert theory.theta_for_beta(alpha, beta) == pytest.approx(theta, abs=1e-12)
        assert theory.beta_for_theta(alpha, theta) == pytest.approx(beta, abs=1e-12)


def test_variance_curve_minimum_is_at_alpha_star():
    alphas = np.radians(np.linspace(10, 170, 16001))
    v = theory.variance_curve(alphas)
    k = int(np.argmin(v))
    assert math.degrees(alphas[k]) == pytest.approx(theory.ALPHA_STAR_DEG, abs=0.02)
    assert theory.normalised_variance(math.pi / 2) == pytest.approx(1.0)


def test_bad_alpha_raises():
    for bad in (0.0, math.pi, -0.1, float("nan")):
        with pytest.raises(ValueError):
            theory.optimal_theta(bad)


def test_cli_theory_json_and_plots(tmp_path):
    r = run_cli("theory", "--json", "--plot", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in (
        "alpha_deg",
        "theta_deg",
        "beta_deg",
        "gamma_deg",
        "min_variance_ratio",
        "std_ratio",
        "square_theta_deg",
        "square_beta_deg",
    ):
        assert key in d
    assert d["alpha_deg"] == pytest.approx(66.42182152, abs=TOL)
    for name in ("fig8a_variance_vs_alpha", "fig8b_inverse_variance_contours"):
        for ext in ("png", "svg"):
            p = tmp_path / f"{name}.{ext}"
            assert p.stat().st_size > 5000
    assert (tmp_path / "fig8a_variance_vs_alpha.png").read_bytes()[:4] == b"\x89PNG"
