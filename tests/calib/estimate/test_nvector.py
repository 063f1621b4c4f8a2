"""N-vectors and the covariance of a fitted line (eq. 2)."""

import numpy as np
import pytest

from focalgrid.calib.estimate.nvector import (
    CovarianceModel,
    line_covariances,
    point_nvectors,
    segment_nvectors,
)


# A test-side helper (the product does not need it).
def line_from_nvector(n: np.ndarray, focal_length_px, principal_point) -> np.ndarray:
    """Pixel line coefficients (a, b, c) with a x + b y + c = 0 from an N-vector.

    Args:
        n (ndarray (..., 3)): N-vectors.
        focal_length_px (float): focal length (pixels).
        principal_point (array-like (2,)): (cx, cy).

    Returns:
        ndarray (..., 3): (a, b, c) in absolute pixel coordinates, (a, b) unit.
    """
    n = np.asarray(n, dtype=float)
    cx, cy = principal_point
    a, b = n[..., 0], n[..., 1]
    c = n[..., 2] * np.asarray(focal_length_px, dtype=float)
    c = c - a * cx - b * cy
    out = np.stack([a, b, c], axis=-1)
    return out / np.linalg.norm(out[..., :2], axis=-1, keepdims=True)


PP = (319.5, 239.5)


def test_point_and_line_nvectors_are_consistent():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0, 640, (2, 5, 2))
    d = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
    n = segment_nvectors((a + b) / 2, d, 800.0, PP)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0)
    for p in (a, b):
        m = point_nvectors(p, 800.0, PP)
        np.testing.assert_allclose(np.sum(m * n, axis=-1), 0.0, atol=1e-12)
    abc = line_from_nvector(n, 800.0, PP)
    np.testing.assert_allclose(np.sum(abc[:, :2] * a, -1) + abc[:, 2], 0, atol=1e-9)


@pytest.mark.parametrize("model", list(CovarianceModel))
def test_covariance_is_orthogonal_to_n_and_matches_eq2_at_centre(model):
    G = np.array([[PP[0], PP[1]], [100.0, 50.0]])
    t = np.array([[0.6, 0.8], [1.0, 0.0]])
    w = np.array([200.0, 150.0])
    V = line_covariances(G, t, w, 700.0, PP, 2.0, model=model)
    n = segment_nvectors(G, t, 700.0, PP)
    np.testing.assert_allclose(np.einsum("aij,aj->ai", V, n), 0.0, atol=1e-15)
    # through the principal point both models are eq. 2 exactly
    u = np.array([0.6, 0.8, 0.0])
    expect = 6 * 2 / 200**3 * np.outer(u, u) + 2 / (2 * 700**2 * 200) * np.diag(
        [0, 0, 1.0]
    )
    np.testing.assert_allclose(V[0], expect, rtol=1e-9, atol=1e-18)


def test_exact_covariance_matches_a_least_squares_simulation():
    rng = np.random.default_rng(3)
    f, eps, rho = 600.0, 1.0, 1.0
    a, b = np.array([40.0, 30.0]), np.array([260.0, 120.0])
    w = np.linalg.norm(b - a)
    n_pts = int(rho * w)
    u = (np.arange(n_pts) + 0.5) / n_pts
    pts = a + u[:, None] * (b - a)
    noisy = pts + rng.normal(0, eps / np.sqrt(2), (20000, n_pts, 2))
    c = noisy.mean(1)
    q = noisy - c[:, None]
    cov = np.einsum("tni,tnj->tij", q, q)
    _, vec = np.linalg.eigh(cov)
    d = vec[:, :, 1]
    d *= np.sign(d @ (b - a))[:, None]
    n = segment_nvectors(c, d, f, PP)
    n0 = segment_nvectors((a + b) / 2, (b - a) / w, f, PP)
    n *= np.sign(n @ n0)[:, None]
    emp = np.cov(n.T)
    V = line_covariances(
        (a + b) / 2, (b - a) / w, w, f, PP, eps**2 / rho, model=CovarianceModel.EXACT
    )
    # compare the two nonzero eigen-directions' variances
    ev, evec = np.linalg.eigh(V)
    for k in (1, 2):
        e = evec[:, k]
        assert e @ emp @ e == pytest.approx(ev[k], rel=0.05)
