"""Vanishing point of concurrent lines by renormalization, and its covariance (eq. 8).

Kanatani & Maruyama, section 4 and appendix steps 4.1-4.6: minimise
sum W_a (m, n_a)^2 with W_a = 1 / (m, V[n_a] m); renormalization removes the
statistical bias of the plain eigenvector solution. Every function broadcasts over
leading (batch) axes so that Monte Carlo trials run as one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VanishingPoint:
    """Result of :func:`renormalize`.

    Attributes:
        m (ndarray (..., 3)): unit N-vector of the vanishing point, oriented so that
            m_3 >= 0 (the scene direction pointing away from the camera).
        cov (ndarray (..., 3, 3)): V[m] by eq. 8.
        c (ndarray (...)): the final renormalization constant (estimates the noise
            level relative to the assumed kappa: c ~ 1 when kappa is right).
        weights (ndarray (..., N)): the final optimal weights W_a.
        iterations (int): renormalization iterations used.
    """

    m: np.ndarray
    cov: np.ndarray
    c: np.ndarray
    weights: np.ndarray
    iterations: int


def renormalize(
    n: np.ndarray,
    cov_n: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    max_iterations: int = 30,
    tolerance: float = 1e-5,
    start: VanishingPoint | None = None,
) -> VanishingPoint:
    """Optimal vanishing point of concurrent lines (appendix 4.1-4.6).

    Args:
        n (ndarray (..., N, 3)): N-vectors of the lines.
        cov_n (ndarray (..., N, 3, 3)): their covariances V[n_a].
        mask (ndarray (..., N) of bool | None): lines to use (padding for ragged
            batches). Defaults to all.
        max_iterations (int): renormalization iterations at most. Defaults to 30.
        tolerance (float): stop when the change of c relative to max(c, 1e-3)
            drops below this. Defaults to 1e-5.
        start (VanishingPoint | None): warm start from a previous solution's c and
            weights (same lines, slightly different V[n]). Defaults to c = 0, W = 1.

    Returns:
        VanishingPoint: m, V[m] and the renormalization state.
    """
    n = np.asarray(n, dtype=float)
    cov_n = np.asarray(cov_n, dtype=float)
    use = np.ones(n.shape[:-1]) if mask is None else np.asarray(mask, dtype=float)
    lead = n.shape[:-1]
    # per line, the entries of n n^T and of V[n] side by side: the moment matrix
    # M = sum_a W_a (n_a n_a^T - c V[n_a]) is one product with the weights
    rows = np.concatenate(
        [
            (n[..., :, None] * n[..., None, :]).reshape(*lead, 9),
            cov_n.reshape(*lead, 9),
        ],
        axis=-1,
    )
    if start is not None and np.shape(start.weights) == use.shape:
        c = np.array(start.c, dtype=float)
        w = np.asarray(start.weights, dtype=float) * use
    else:
        c = np.zeros(n.shape[:-2])
        w = use.copy()
    # a fit of the batch that has settled keeps its c and W (as if alone)
    done = np.zeros(c.shape, dtype=bool)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        m = np.linalg.eigh(_moment(w, rows, c))[1][..., :, 0]
        mvm = (rows[..., 9:] @ _outer9(m))[..., 0]  # (m, V[n_a] m)
        if mask is not None:
            mvm = np.where(use > 0, mvm, 1.0)
        mvm = np.maximum(mvm, 1e-300)
        # M's smallest eigenvalue (m, M m) summed line by line: the terms are
        # small, so it keeps its digits (an eigenvalue solver's is off by
        # ~1e-16 of the largest one, much of the smallest)
        nm = (n @ m[..., :, None])[..., 0]
        lam = np.sum(w * (nm * nm - c[..., None] * mvm), axis=-1)
        dc = lam / np.sum(w * mvm, axis=-1)
        if done.ndim:
            c = np.where(done, c, c + dc)
            w = np.where(done[..., None], w, use / mvm)
        else:
            c, w = c + dc, use / mvm
        done = done | (np.abs(dc) <= tolerance * np.maximum(np.abs(c), 1e-3))
        if np.all(done):
            break
    big_n = _moment(w, rows, c)
    lam, vec = np.linalg.eigh(big_n)
    m = vec[..., :, 0]
    m = np.where(m[..., 2:3] < 0, -m, m)
    u, v = vec[..., :, 2], vec[..., :, 1]
    lam_u = np.maximum(lam[..., 2], 1e-300)
    lam_v = np.maximum(lam[..., 1], 1e-300)
    cov = (u[..., :, None] * u[..., None, :]) / lam_u[..., None, None] + (
        v[..., :, None] * v[..., None, :]
    ) / lam_v[..., None, None]
    return VanishingPoint(m=m, cov=cov, c=c, weights=w, iterations=it)


def _moment(w: np.ndarray, rows: np.ndarray, c: np.ndarray) -> np.ndarray:
    """sum_a W_a (n_a n_a^T - c V[n_a]) (..., 3, 3) from the rows (..., N, 18)."""
    s = (w[..., None, :] @ rows)[..., 0, :]
    return (s[..., :9] - c[..., None] * s[..., 9:]).reshape(*s.shape[:-1], 3, 3)


def _outer9(m: np.ndarray) -> np.ndarray:
    """m m^T as a column of its 9 entries (..., 9, 1)."""
    return (m[..., :, None] * m[..., None, :]).reshape(*m.shape[:-1], 9, 1)


def vanishing_point_px(m: np.ndarray, focal_length_px, principal_point) -> np.ndarray:
    """Pixel position of a vanishing point (inf where m_3 = 0).

    Args:
        m (ndarray (..., 3)): N-vector.
        focal_length_px (float | ndarray): focal length used to define m.
        principal_point (array-like (2,)): (cx, cy).

    Returns:
        ndarray (..., 2): (x, y) pixels.
    """
    m = np.asarray(m, dtype=float)
    f = np.asarray(focal_length_px, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = f[..., None] * m[..., :2] / m[..., 2:3]
    return xy + np.asarray(principal_point, dtype=float)
