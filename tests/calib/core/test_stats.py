"""calib/core/stats.py: the interval's quantile and first-order propagation."""

import math
from statistics import NormalDist

import numpy as np
import pytest
from scipy.stats import t as student_t

from focalgrid.calib.core.stats import propagate_variance, quantile


def test_quantile_is_student_t_or_normal():
    assert quantile(0.95, math.inf) == NormalDist().inv_cdf(0.975)
    assert quantile(0.95, 10.0) == pytest.approx(student_t.ppf(0.975, 10))
    assert quantile(0.90, 4.0) == pytest.approx(student_t.ppf(0.95, 4))
    # fewer than one degree of freedom counts as one
    assert quantile(0.95, 0.3) == quantile(0.95, 1.0) > 12.0


def test_propagated_variance_of_a_linear_function_is_exact():
    """For f(x) = a . x the first-order variance a^T S a is exact, by central or
    one-sided differences; exact parameters (zero variance) get no derivative."""
    a = np.array([2.0, -3.0, 0.5])
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.0]])
    x0 = np.array([1.0, 2.0, 3.0])

    def fn(x):
        return float(a @ x)

    want = float(a[:2] @ cov[:2, :2] @ a[:2])
    var, g = propagate_variance(fn, x0, cov)
    assert var == pytest.approx(want, rel=1e-12)
    assert g[2] == 0.0 and g[:2] == pytest.approx(a[:2], rel=1e-12)
    var1, _ = propagate_variance(fn, x0, cov, at_x0=fn(x0))
    assert var1 == pytest.approx(want, rel=1e-9)


def test_propagated_variance_of_a_curved_function_follows_the_step():
    """f(x) = x^2 at x0 = 1 with sd 0.1: central differences see the slope 2 at
    any step; a one-sided one sees 2 + step * sd (the curvature)."""
    var, _ = propagate_variance(lambda x: float(x[0] ** 2), [1.0], [[0.01]])
    assert math.sqrt(var) == pytest.approx(0.2, rel=1e-12)
    _, g = propagate_variance(lambda x: float(x[0] ** 2), [1.0], [[0.01]], at_x0=1.0)
    assert g[0] == pytest.approx(2.1, rel=1e-12)
