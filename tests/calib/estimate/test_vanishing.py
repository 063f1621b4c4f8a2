"""Renormalization (appendix 4.1-4.6) and V[m] (eq. 8)."""

import numpy as np
import pytest

from focalgrid.calib.estimate.nvector import (
    CovarianceModel,
    line_covariances,
    point_nvectors,
    segment_nvectors,
)
from focalgrid.calib.estimate.vanishing import renormalize, vanishing_point_px

PP = (639.5, 479.5)
F = 900.0


def _family(vp, rng, n=9, noise=0.0, offset=0.0, trials=None):
    ang = np.linspace(-0.5, 0.5, n) + np.pi / 2
    d = np.stack([np.cos(ang), np.sin(ang)], -1)
    mids = vp + 700 * d
    dirs = -d
    if trials:
        dirs = dirs + rng.normal(0, noise, (trials, n, 2))
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
        nrm = np.stack([-dirs[..., 1], dirs[..., 0]], -1)
        mids = mids + rng.normal(0, offset, (trials, n, 1)) * nrm
    return mids, dirs, np.full(dirs.shape[:-1], 300.0)


def test_exact_lines_give_the_exact_vanishing_point():
    rng = np.random.default_rng(0)
    vp = np.array([200.0, -800.0])
    mids, dirs, w = _family(vp, rng)
    n = segment_nvectors(mids, dirs, F, PP)
    V = line_covariances(mids, dirs, w, F, PP, 1.0)
    res = renormalize(n, V)
    np.testing.assert_allclose(res.m, point_nvectors(vp, F, PP), atol=1e-9)
    np.testing.assert_allclose(vanishing_point_px(res.m, F, PP), vp, atol=1e-5)
    assert res.m[2] > 0
    np.testing.assert_allclose(res.cov @ res.m, 0, atol=1e-12)


def test_batched_noisy_vanishing_points_scatter_as_predicted():
    rng = np.random.default_rng(1)
    vp = np.array([900.0, -600.0])
    kappa, w = 0.5, 300.0
    sd = np.sqrt(6 * kappa / w**3)  # angular noise of eq. 2's first term
    sd_offset = np.sqrt(kappa / (2 * w))  # offset noise of eq. 2's second term
    mids, dirs, lens = _family(vp, rng, noise=sd, offset=sd_offset, trials=4000)
    n = segment_nvectors(mids, dirs, F, PP)
    V = line_covariances(mids, dirs, lens, F, PP, kappa, model=CovarianceModel.EXACT)
    res = renormalize(n, V)
    m0 = point_nvectors(vp, F, PP)
    dm = res.m - m0
    emp = np.cov(dm.T)
    pred = res.cov.mean(axis=0)
    # compare along the dominant direction of V[m]
    ev, evec = np.linalg.eigh(pred)
    e = evec[:, 2]
    assert abs(e @ emp @ e / ev[2] - 1) < 0.1
    # c estimates the noise level: E[c] = (N - 2) / N for N lines, 2 dof fitted
    assert abs(np.mean(res.c) - 7 / 9) < 0.03


def test_c_is_not_swamped_by_eigenvalue_round_off():
    # M's smallest eigenvalue is ~1e-10 of its largest for long, sharp lines; c
    # comes from it, so it must not move with a round-off change of the inputs
    rng = np.random.default_rng(2)
    vp = np.array([900.0, -600.0])
    kappa, w = 0.01, 1500.0
    sd = np.sqrt(6 * kappa / w**3)
    sd_offset = np.sqrt(kappa / (2 * w))
    mids, dirs, lens = _family(vp, rng, n=40, noise=sd, offset=sd_offset, trials=1)
    mids, dirs, lens = mids[0], dirs[0], np.full(40, w)
    n = segment_nvectors(mids, dirs, F, PP)
    V = line_covariances(mids, dirs, lens, F, PP, kappa)
    c = float(renormalize(n, V).c)
    for _ in range(5):
        tiny = 1 + 1e-15 * rng.standard_normal(40)
        assert float(renormalize(n, V * tiny[:, None, None]).c) == pytest.approx(
            c, rel=1e-9
        )
