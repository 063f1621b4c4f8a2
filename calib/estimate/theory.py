"""The paper's optimality theory (sections 6-8): how reliable f is for a pattern pose.

All angles in radians unless the name says ``_deg``. θ, θ' are the angles between the
optical axis k and the two families' 3-D directions m, m' (their vanishing points'
disparities); α is the angle between the families on the plate.
"""

from __future__ import annotations

import math

import numpy as np

#: Theorem 2 (eq. 54): the optimal angle between the families, 2 asin √(3/10).
ALPHA_STAR = 2.0 * math.asin(math.sqrt(3.0 / 10.0))
#: Theorem 2 (eq. 55): the optimal θ = θ' = asin √(3/5).
THETA_STAR = math.asin(math.sqrt(3.0 / 5.0))
#: Corollary 2 (eq. 59): the optimal plate inclination acos √(3/7).
BETA_STAR = math.acos(math.sqrt(3.0 / 7.0))
ALPHA_STAR_DEG = math.degrees(ALPHA_STAR)
THETA_STAR_DEG = math.degrees(THETA_STAR)
BETA_STAR_DEG = math.degrees(BETA_STAR)


def _check_alpha(alpha: float) -> float:
    alpha = float(alpha)
    if not (0.0 < alpha < math.pi) or not math.isfinite(alpha):
        raise ValueError(f"alpha must be in (0°, 180°), got {math.degrees(alpha):g}°")
    return alpha


def triple_product_sq(theta: float, theta_p: float, alpha: float) -> float:
    """|m, m', k|² of Proposition 3 (eq. 32).

    Args:
        theta (float): angle between m and k.
        theta_p (float): angle between m' and k.
        alpha (float): angle between m and m'.

    Returns:
        float: the squared triple product; ≤ 0 where no such configuration exists.
    """
    ca = math.cos(alpha)
    A = math.cos(theta) - math.cos(theta_p) * ca
    B = math.cos(theta_p) - math.cos(theta) * ca
    return (math.sin(alpha) ** 4 - A**2 - B**2 - 2.0 * A * B * ca) / math.sin(
        alpha
    ) ** 2


def variance_eq31(
    theta: float,
    theta_p: float,
    alpha: float,
    *,
    kappa: float = 1.0,
    r: float = 1.0,
    n_lines: int = 3,
    f: float = 1.0,
    d: float = 1.0,
    length: float = 1.0,
) -> float:
    """V[f] of eq. 31 for a grid of N lines per family at distance r.

    With the defaults the constant factor is 72 / (N (N² − 1)) = 3; only ratios of
    this function are meaningful unless all of κ, r, N, f, d, l are given.

    Args:
        theta (float): angle between the first family's direction and the axis.
        theta_p (float): the same for the second family.
        alpha (float): angle between the families.
        kappa (float): image resolution κ = ε²/ρ (px²). Defaults to 1.
        r (float): distance to the pattern centre. Defaults to 1.
        n_lines (int): lines per family N. Defaults to 3.
        f (float): focal length (px). Defaults to 1.
        d (float): spacing of the lines (same unit as r). Defaults to 1.
        length (float): size l of the pattern (same unit as r). Defaults to 1.

    Returns:
        float: V[f]; ``inf`` outside the domain (|m, m', k|² ≤ 0 or a zero
        denominator).
    """
    ca = math.cos(alpha)
    ct, ctp = math.cos(theta), math.cos(theta_p)
    num = (
        math.sin(theta) * (ctp - ct * ca) ** 2
        + math.sin(theta_p) * (ct - ctp * ca) ** 2
    )
    den = (2.0 * ct * ctp - (ct**2 + ctp**2) * ca) ** 2 * triple_product_sq(
        theta, theta_p, alpha
    )
    if not den > 0.0:
        return math.inf
    const = 72.0 * kappa * r**5 / (n_lines * (n_lines**2 - 1) * f * d**2 * length**3)
    return const * num / den


def F_eq47(a: float, x: float) -> float:
    """F(a, x) = x / (a (1 − x²)(x² − a)) of eq. 47 (V[f] at θ = θ', up to a factor)."""
    return x / (a * (1.0 - x * x) * (x * x - a))


def optimal_sin_theta(alpha: float) -> float:
    """Theorem 1 (eq. 40/48): sin θ = √((1 + a + √(a² + 14a + 1)) / 6), a = sin²(α/2).

    Returns:
        float: the optimal sin θ (= sin θ').
    """
    a = math.sin(_check_alpha(alpha) / 2.0) ** 2
    return math.sqrt((1.0 + a + math.sqrt(a * a + 14.0 * a + 1.0)) / 6.0)


def optimal_theta(alpha: float) -> float:
    """Theorem 1 (eq. 40): the optimal θ = θ' for a given α (radians)."""
    return math.asin(optimal_sin_theta(alpha))


def image_angle(alpha: float, theta: float) -> float:
    """Eq. 41/49: the angle γ at which the projected families meet, for θ = θ'."""
    a = math.sin(_check_alpha(alpha) / 2.0) ** 2
    s2 = math.sin(theta) ** 2
    return math.pi - math.acos(max(-1.0, min(1.0, (2.0 * a - s2) / s2)))


def beta_for_theta(alpha: float, theta: float) -> float:
    """Eq. 53: the plate inclination β for θ = θ': cos²β = (sin²θ − a) / cos²(α/2)."""
    a = math.sin(_check_alpha(alpha) / 2.0) ** 2
    c2 = (math.sin(theta) ** 2 - a) / (1.0 - a)
    if not 0.0 <= c2 <= 1.0:
        raise ValueError("no plate inclination gives this θ for this α")
    return math.acos(math.sqrt(c2))


def optimal_beta(alpha: float) -> float:
    """Corollary 1 (eq. 50): the optimal inclination of the plate to the image plane."""
    a = math.sin(_check_alpha(alpha) / 2.0) ** 2
    c2 = (1.0 - 5.0 * a + math.sqrt(a * a + 14.0 * a + 1.0)) / (6.0 * (1.0 - a))
    return math.acos(math.sqrt(c2))


def theta_for_beta(alpha: float, beta: float) -> float:
    """Inverse of eq. 53 for the standard pose: cos θ = cos(α/2) sin β."""
    return math.acos(math.cos(_check_alpha(alpha) / 2.0) * math.sin(beta))


def variance_at_optimum(alpha: float) -> float:
    """min over θ, θ' of eq. 31 for this α, up to the constant factor (Theorem 1).

    Equals ``F_eq47(sin²(α/2), optimal_sin_theta(α))``; the constant 9κr⁵/(N(N²−1)fd²l³)
    of eq. 46 is left out.
    """
    a = math.sin(_check_alpha(alpha) / 2.0) ** 2
    return F_eq47(a, optimal_sin_theta(alpha))


def normalised_variance(alpha: float) -> float:
    """V(α) of figure 8a: the optimal V[f] for α, scaled so that V(π/2) = 1."""
    return variance_at_optimum(alpha) / variance_at_optimum(math.pi / 2.0)


def optimal_grid_summary() -> dict[str, float]:
    """The optimal pattern and the square-grid comparison (the ``theory`` command).

    Returns:
        dict: ``alpha_deg``, ``theta_deg``, ``beta_deg``, ``gamma_deg`` (Theorem 2),
        ``min_variance_ratio`` (min V(α)), ``std_ratio`` (its square root),
        ``square_theta_deg``, ``square_beta_deg``, ``square_gamma_deg`` (Theorem 1 at
        α = 90°), and the same quantities computed from the closed forms of
        Theorem 1 at α* as a cross-check (``theorem1_*``).
    """
    theta1 = optimal_theta(ALPHA_STAR)
    sq_theta = optimal_theta(math.pi / 2.0)
    ratio = normalised_variance(ALPHA_STAR)
    return {
        "alpha_deg": ALPHA_STAR_DEG,
        "theta_deg": THETA_STAR_DEG,
        "beta_deg": BETA_STAR_DEG,
        "gamma_deg": math.degrees(image_angle(ALPHA_STAR, THETA_STAR)),
        "min_variance_ratio": ratio,
        "std_ratio": math.sqrt(ratio),
        "square_theta_deg": math.degrees(sq_theta),
        "square_beta_deg": math.degrees(optimal_beta(math.pi / 2.0)),
        "square_gamma_deg": math.degrees(image_angle(math.pi / 2.0, sq_theta)),
        "theorem1_theta_deg": math.degrees(theta1),
        "theorem1_beta_deg": math.degrees(optimal_beta(ALPHA_STAR)),
    }


def variance_curve(alphas: np.ndarray) -> np.ndarray:
    """V(α) (figure 8a) on an array of angles (radians, in (0, π))."""
    return np.array([normalised_variance(a) for a in np.ravel(alphas)]).reshape(
        np.shape(alphas)
    )


def inverse_variance_grid(
    thetas: np.ndarray, thetas_p: np.ndarray, alpha: float = ALPHA_STAR
) -> np.ndarray:
    """1/V(θ, θ', α) (figure 8b) on a grid, scaled so its maximum at the optimum is 1.

    Args:
        thetas (ndarray (n,)): θ values (radians).
        thetas_p (ndarray (m,)): θ' values (radians).
        alpha (float): the angle between the families. Defaults to α*.

    Returns:
        ndarray (m, n): 1/V, 0 outside the domain.
    """
    best = variance_eq31(optimal_theta(alpha), optimal_theta(alpha), alpha)
    out = np.zeros((len(thetas_p), len(thetas)))
    for i, tp in enumerate(thetas_p):
        for j, t in enumerate(thetas):
            v = variance_eq31(t, tp, alpha)
            out[i, j] = best / v if math.isfinite(v) and v > 0 else 0.0
    return out
