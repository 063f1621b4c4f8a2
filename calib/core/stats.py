"""Small statistics shared by the estimators and the camera files: the interval's
quantile (normal or Student's t) and first-order propagation of a covariance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from statistics import NormalDist

import numpy as np


def quantile(confidence: float, dof: float) -> float:
    """Two-sided quantile: Student's t with ``dof`` degrees of freedom (normal
    for dof = inf).

    Args:
        confidence (float): the interval's level, in (0, 1).
        dof (float): degrees of freedom (inf: the normal quantile; below 1: 1).

    Returns:
        float: z such that f_hat -+ z sigma covers with ``confidence``.
    """
    p = 0.5 + confidence / 2
    if not math.isfinite(dof):
        return NormalDist().inv_cdf(p)
    from scipy.stats import t

    return float(t.ppf(p, max(dof, 1.0)))


def propagate_variance(
    fn: Callable[[np.ndarray], float],
    x0,
    cov,
    *,
    step: float = 1.0,
    at_x0: float | None = None,
) -> tuple[float, np.ndarray]:
    """First-order variance of ``fn(x)`` for x with mean ``x0`` and covariance
    ``cov``: g^T Σ g, each derivative g_i by a finite difference with a step of
    ``step`` standard deviations of x_i (the scale x_i is uncertain on). Central
    differences (2 calls per uncertain parameter), or one-sided ones from
    ``at_x0 = fn(x0)`` when it is given (1 call each).

    Returns:
        tuple[float, ndarray]: the variance and g (0 where x_i is exact).
    """
    x0 = np.asarray(x0, dtype=float)
    cov = np.asarray(cov, dtype=float)
    g = np.zeros(len(x0))
    for i in np.flatnonzero(np.diag(cov) > 0):
        h = step * math.sqrt(cov[i, i])
        hi = x0.copy()
        hi[i] += h
        if at_x0 is None:
            lo = x0.copy()
            lo[i] -= h
            g[i] = (fn(hi) - fn(lo)) / (2 * h)
        else:
            g[i] = (fn(hi) - float(at_x0)) / h
    free = np.diag(cov) > 0
    var = float(g[free] @ cov[np.ix_(free, free)] @ g[free]) if free.any() else 0.0
    return var, g
