"""The vectorised pieces of calib.lines against their plain definitions."""

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from focalgrid.calib.grid import lines as ln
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


def test_refit_lines_flat_equals_refit_lines():
    H, W = 300, 400
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    ink = np.zeros((H, W), np.float32)
    ends = [((20.0, 30.0), (380.0, 90.0)), ((50.0, 280.0), (350.0, 20.0))]
    for a, b in ends:
        a, b = np.array(a), np.array(b)
        t = (b - a) / np.linalg.norm(b - a)
        dist = (xx - a[0]) * -t[1] + (yy - a[1]) * t[0]
        ink += np.exp(-0.5 * (dist / 1.2) ** 2).astype(np.float32)
    lines = ln.refine_lines(ink, np.array(ends) + 0.5, passes=2)
    assert all(x is not None for x in lines)
    rng = np.random.default_rng(6)
    moved = [x.points + rng.normal(0, 0.05, x.points.shape) for x in lines]
    moved[1][::7] = np.nan
    want = ln.refit_lines(lines, moved)
    flat = np.concatenate(moved)
    for img in (None, np.concatenate([x.points for x in lines])):
        got = ln.refit_lines_flat(lines, flat[:, 0].copy(), flat[:, 1].copy(), img)
        for g, w in zip(got, want, strict=True):
            for f in ("midpoint", "direction", "extent", "points", "index"):
                assert np.array_equal(getattr(g, f), getattr(w, f))
            assert g.length == w.length
    # the refit points are the unmoved image's, NaN rows dropped
    assert len(want[1].points) < len(lines[1].points)
    # a non-robust line (a checkerboard's corner row) is refitted on its own
    mixed = [replace(lines[0], robust=False), lines[1]]
    got = ln.refit_lines_flat(mixed, flat[:, 0].copy(), flat[:, 1].copy())
    alone = mixed[0].refit(moved[0])
    assert np.array_equal(got[0].midpoint, alone.midpoint)
    assert np.array_equal(got[1].midpoint, want[1].midpoint)


def test_every_pass_samples_on_the_lattice_of_the_image_centre():
    """The profiles of every pass sit every ``step_px`` from the foot of the
    perpendicular from the image's centre (``sampling.lattice``): a line's ridge
    points, projected on the line, are whole steps from that foot. A later pass
    anchored anywhere else (the refinement once anchored its second pass to the
    first elements of the centroid offsets) samples between those places."""
    H, W = 240, 320
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    # a bright ridge 2 px wide along a line at 30 degrees through (150.3, 118.7)
    t = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    n = np.array([-t[1], t[0]])
    p0 = np.array([150.3, 118.7])
    d = (xx - p0[0]) * n[0] + (yy - p0[1]) * n[1]
    response = np.exp(-0.5 * (d / 1.0) ** 2).astype(np.float32)
    coarse = np.array([[p0 - 90 * t + 0.6 * n, p0 + 90 * t + 0.6 * n]])
    step = 2.0
    for passes in (1, 2, 3):
        (line,) = ln.refine_lines(response, coarse, step_px=step, passes=passes)
        centre = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
        u = line.direction / np.linalg.norm(line.direction)
        s = (np.asarray(line.points) - centre) @ u / step
        # whole steps from the centre's foot (the last pass's direction differs
        # from the fitted one by far less than would move them by 1e-3 step)
        off = s - np.round(s)
        assert np.max(np.abs(off)) < 1e-3, (passes, np.max(np.abs(off)))
