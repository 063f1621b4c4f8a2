"""calib/grid/sampling.py: the vectorised sampling of the lines' profiles (the
strips across each line, their centroids, the samples inside the frame and away
from crossings, runs of samples per line) against their plain definitions."""

import cv2
import numpy as np
import pytest

from focalgrid.calib.grid import sampling as sp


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
        got = sp.near_crossings(s_c, margin, valid, n_i, start, step, ext)
        assert np.array_equal(got, want)


def test_line_strips_sample_the_profile_points():
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.random((300, 400)).astype(np.float32), (0, 0), 2.0)
    cur = np.array([[[30.5, 40.2], [350.0, 260.7]], [[380.0, 20.0], [25.3, 280.1]]])
    d = cur[:, 1] - cur[:, 0]
    t_l = d / np.linalg.norm(d, axis=1)[:, None]
    h, step, ext = 5, 2.0, 20.0
    n_i = np.array([150, 170])
    got = sp.line_strips(img, cur, t_l, n_i, h, step, ext)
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


@pytest.mark.parametrize("dark", [False, True])
def test_column_and_strip_centroids_equal_the_profile_centroids(dark):
    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(rng.random((300, 400)).astype(np.float32), (0, 0), 1.5)
    cur = np.array(
        [
            [[30.5, 40.2], [350.0, 260.7]],
            [[380.0, 20.0], [25.3, 280.1]],
            [[10.0, 150.0], [390.0, 151.0]],
        ]
    )
    d = cur[:, 1] - cur[:, 0]
    t_l = d / np.linalg.norm(d, axis=1)[:, None]
    h, step = 5, 2.0
    n_i = np.array([150, 0, 190])
    offs = np.arange(-h, h + 1, dtype=np.float32)
    prof = sp.line_strips(img, cur, t_l, n_i, h, step, 0.0)
    wts, tot, ok, centre = sp.profile_centroids(prof, offs, dark)
    want = (tot, wts.max(axis=0), ok, centre)
    got = sp.column_centroids(prof.copy(), offs, dark)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and np.array_equal(g, w)
    # a few lines at a time, into one buffer: the same columns
    for chunk in (1, 100, 10**6):
        got = sp.strip_centroids(img, cur, t_l, n_i, h, step, offs, dark, chunk)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and np.array_equal(g, w)


def test_runs_of_counts_and_masked_counts():
    rng = np.random.default_rng(4)
    counts = rng.integers(0, 5, 30)
    counts[:3] = 0
    gid = np.repeat(np.arange(30), counts)
    a, b = sp.Runs(gid, 30), sp.Runs.of_counts(counts)
    for name in ("n", "starts", "ids", "sizes"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    mask = rng.random(len(gid)) < 0.5
    assert np.array_equal(b.count(mask), np.bincount(gid[mask], minlength=30))
    assert np.array_equal(b.count(), counts)


def test_inside_samples_are_the_inside_profiles():
    rng = np.random.default_rng(5)
    L = 12
    origin = rng.uniform(-50, 450, (L, 2))
    ang = rng.uniform(0, 2 * np.pi, L)
    t_l = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    n_i = rng.integers(0, 200, L)
    n_i[0] = 0
    h, step, size = 5, 2.0, (400, 300)
    s_c = rng.uniform(0, 400, (L, 3))
    margin = rng.uniform(1, 20, (L, 3))
    valid = rng.random((L, 3)) < 0.5
    j, bx, by, n_in = sp.inside_samples(
        origin, t_l, n_i, size, h, step, (s_c, margin, valid)
    )
    # the plain definition, sample by sample
    gid = np.repeat(np.arange(L), n_i)
    jj = np.arange(len(gid)) - (np.cumsum(n_i) - n_i)[gid]
    base = origin[gid] + (jj * step)[:, None] * t_l[gid]
    inside = np.all((base > h) & (base < np.array(size) - 1 - h), axis=1)
    inside &= ~np.any(
        valid[gid] & (np.abs((jj * step)[:, None] - s_c[gid]) < margin[gid]), axis=1
    )
    cnt = np.bincount(gid[inside], minlength=L)
    inside &= (cnt >= 5)[gid]
    assert np.array_equal(n_in, np.where(cnt >= 5, cnt, 0))
    assert np.array_equal(j, jj[inside])
    assert np.array_equal(bx, base[inside, 0]) and np.array_equal(by, base[inside, 1])
