"""kappa from the ridge residuals (calib/estimate/kappa.py)."""

import numpy as np
import pytest

from focalgrid.calib.estimate.kappa import _autocovariances, residual_kappa
from focalgrid.calib.grid.lines import RidgeLine


def _line(rng, n, gaps=(), start=0, density=1.0, corr=0.0):
    index = np.arange(start, start + n)
    for g0, g1 in gaps:
        index = index[(index < g0) | (index >= g1)]
    e = rng.normal(0.0, 0.1, len(index) + 1)
    residuals = e[1:] + corr * e[:-1]  # MA(1): correlated neighbours
    z = np.zeros(2)
    return RidgeLine(
        z,
        np.array([1.0, 0.0]),
        float(n),
        np.zeros((2, 2)),
        np.zeros((len(index), 2)),
        index,
        residuals,
        3.0,
        density,
    )


def _autocovariances_by_line(lines, max_lag):
    """The definition, line by line: mean product of the residuals k samples
    apart over the pairs that are both there."""
    out = []
    for ln in lines:
        pos = dict(zip(ln.index.tolist(), ln.residuals.tolist(), strict=True))
        row = []
        for k in range(max_lag + 1):
            pairs = [pos[i] * pos[i + k] for i in pos if i + k in pos]
            row.append(sum(pairs) / max(len(pairs), 1))
        out.append(row)
    return np.array(out)


def test_autocovariances_follow_their_definition_across_gaps():
    rng = np.random.default_rng(0)
    lines = [
        _line(rng, 40, gaps=[(10, 14), (25, 27)], start=5),
        _line(rng, 7, start=100),
        _line(rng, 60, gaps=[(3, 4)], start=-20),
        _line(rng, 12, gaps=[(2, 9)]),
    ]
    lines[1].residuals[3] = 0.0  # a residual of 0 is a sample that is there
    np.testing.assert_allclose(
        _autocovariances(lines, 6),
        _autocovariances_by_line(lines, 6),
        rtol=1e-12,
        atol=1e-15,
    )


def test_residual_kappa_corrects_for_correlated_neighbours():
    rng = np.random.default_rng(1)
    # MA(1) with coefficient 1: long-run variance 4 sigma^2, lag-0 2 sigma^2
    lines = [_line(rng, 3000, gaps=[(500, 505)], corr=1.0) for _ in range(6)]
    est = residual_kappa(lines)
    assert est.kappa == pytest.approx(2 * 4 * 0.01, rel=0.1)
    assert est.epsilon_px == pytest.approx(np.sqrt(2 * 2 * 0.01), rel=0.05)
