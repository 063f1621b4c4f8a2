"""The vectorised pieces of calib.lines against their plain definitions."""

import math
from dataclasses import replace

import numpy as np

from focalgrid.calib.grid import lines as ln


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
