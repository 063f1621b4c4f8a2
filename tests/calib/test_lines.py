"""The vectorised pieces of calib.lines against their plain definitions."""

import cv2
import numpy as np
import pytest

from focalgrid.calib import lines as ln


@pytest.mark.parametrize("seed", range(5))
def test_near_crossings_matches_the_pairwise_test(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        L, K = int(rng.integers(1, 30)), int(rng.integers(1, 40))
        n_i = rng.integers(0, 300, L)
        n_i[rng.random(L) < 0.1] = 0
        start = np.cumsum(n_i) - n_i
        gid = np.repeat(np.arange(L), n_i)
        step, ext = float(rng.choice([2.0, 4.0])), 20.0
        s = (np.arange(len(gid)) - start[gid]) * step - ext
        s_c = rng.uniform(-100, 700, (L, K))
        margin = rng.uniform(0.5, 30, (L, K))
        exact = rng.random((L, K)) < 0.3  # crossings on sample boundaries
        s_c[exact] = np.round(s_c[exact])
        margin[exact] = np.round(margin[exact])
        valid = rng.random((L, K)) < 0.5
        want = np.any(
            valid[gid] & (np.abs(s[:, None] - s_c[gid]) < margin[gid]), axis=1
        )
        got = ln._near_crossings(s_c, margin, valid, n_i, start, step, ext)
        assert np.array_equal(got, want)


def test_line_strips_sample_the_profile_points():
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.random((300, 400)).astype(np.float32), (0, 0), 2.0)
    cur = np.array([[[30.5, 40.2], [350.0, 260.7]], [[380.0, 20.0], [25.3, 280.1]]])
    d = cur[:, 1] - cur[:, 0]
    t_l = d / np.linalg.norm(d, axis=1)[:, None]
    h, step, ext = 5, 2.0, 20.0
    n_i = np.array([150, 170])
    got = ln._line_strips(img, cur, t_l, n_i, h, step, ext)
    assert got.shape == (2 * h + 1, n_i.sum())
    gid = np.repeat([0, 1], n_i)
    s = np.r_[np.arange(n_i[0]), np.arange(n_i[1])] * step - ext
    base = cur[gid, 0] + s[:, None] * t_l[gid]
    nu = np.stack([-t_l[gid, 1], t_l[gid, 0]], axis=1)
    o = np.arange(-h, h + 1)[:, None]
    mx = (base[None, :, 0] + o * nu[None, :, 0]).astype(np.float32)
    my = (base[None, :, 1] + o * nu[None, :, 1]).astype(np.float32)
    want = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderValue=0.0)
    inside = (mx > 1) & (mx < 398) & (my > 1) & (my < 298)
    # both interpolate with 1/32-pixel fixed-point weights
    assert np.max(np.abs(got - want)[inside]) < 1e-3 * float(np.ptp(img))
    assert np.all(got[~((mx > -1) & (mx < 400) & (my > -1) & (my < 300))] == 0)


def test_refine_lines_recovers_a_stroke():
    H, W = 400, 600
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    a, b = np.array([50.3, 70.6]), np.array([540.1, 330.2])
    t = (b - a) / np.linalg.norm(b - a)
    dist = (xx - a[0]) * -t[1] + (yy - a[1]) * t[0]
    ink = np.exp(-0.5 * (dist / 1.2) ** 2).astype(np.float32)
    off = np.array([[0.0, 1.5], [0.0, -1.0]])  # a pixel or two off the stroke
    coarse = (np.stack([a, b]) + off)[None]
    (line,) = ln.refine_lines(ink, coarse, half_window_px=5, passes=2)
    assert line is not None
    nrm = np.array([-t[1], t[0]])
    # each point to a few hundredths (bilinear samples of a 1.2 px stroke), the
    # fitted line to a few thousandths
    assert np.max(np.abs((line.points - a) @ nrm)) < 0.05
    assert abs((line.midpoint - a) @ nrm) < 0.003
    assert abs(abs(line.direction @ t) - 1) < 1e-8


def test_dark_profiles_equal_the_inverted_image():
    rng = np.random.default_rng(2)
    H, W = 300, 400
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    a, b = np.array([30.0, 250.0]), np.array([370.0, 40.0])
    t = (b - a) / np.linalg.norm(b - a)
    dist = (xx - a[0]) * -t[1] + (yy - a[1]) * t[0]
    grey = 0.9 - 0.7 * np.exp(-0.5 * (dist / 1.5) ** 2) + rng.normal(0, 0.02, (H, W))
    grey = grey.astype(np.float32)
    coarse = np.stack([a, b])[None] + 0.7
    (inv,) = ln.refine_lines(1.0 - grey, coarse, passes=2)
    (dark,) = ln.refine_lines(grey, coarse, passes=2, dark=True)
    assert inv is not None and dark is not None
    assert np.array_equal(inv.index, dark.index)
    assert np.max(np.abs(inv.points - dark.points)) < 1e-4
