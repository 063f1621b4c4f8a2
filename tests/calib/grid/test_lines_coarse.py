"""The coarse search on a copy of at most ~1000 px (calib.detection.SEARCH_MAX_PX):
which copy each frame size is searched on, that the quarter-size search at
3840x2160 still puts a coarse line on every stroke within the centring pass's
reach, and a seeded Monte Carlo of f's interval at 3840x2160 (no other test
calibrates a 4K frame)."""

from __future__ import annotations

import numpy as np
import pytest
from mcstats import coverage_bounds, std_ratio_bounds

from focalgrid.calib import CalibrationOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.grid import detection
from focalgrid.calib.grid import lines as ln
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy


def _still(w, h, seed, *, f_mm=35.0, roll_deg=5.0, clutter=2):
    d = design_pattern(DesignParams(camera=Camera(35 / 36 * w, w, h)))
    cam = Camera(f_mm / 36 * w, w, h)
    si = sy.render_design(
        d,
        camera=cam,
        noise=0.02,
        blur_px=0.5,
        roll_deg=roll_deg,
        clutter=clutter,
        rng=np.random.default_rng(seed),
    )
    return d, si


@pytest.fixture(scope="module")
def still_4k():
    return _still(3840, 2160, 7)


@pytest.mark.parametrize(
    ("size", "shape", "scale"),
    [
        ((960, 540), (540, 960), 1.0),
        ((1920, 1080), (540, 960), 0.5),
        ((2560, 1440), (360, 640), 0.25),  # the 0.5 copy, 1280 px, is over 1100
        ((3840, 2160), (540, 960), 0.25),
    ],
    ids=lambda v: "x".join(map(str, v)) if isinstance(v, tuple) else str(v),
)
def test_search_runs_on_a_copy_of_at_most_1100_px(monkeypatch, size, shape, scale):
    seen = []
    real = ln.coarse_lines

    def spy(response, threshold, **kw):
        seen.append((response.shape, kw["response_scale"]))
        return real(response, threshold, **kw)

    monkeypatch.setattr(ln, "coarse_lines", spy)
    d, si = _still(*size, 3, clutter=0)
    det = detection.detect_grid_lines(si.image.astype(np.float32) / 255.0)
    assert seen == [(shape, scale)]
    assert max(shape) <= detection.SEARCH_MAX_PX
    # every line of the design found (one at the frame's edge may be lost)
    assert min(len(f) for f in det.families) >= d.lines_per_family - 1


def _offsets(coarse, true_lines):
    """Per true centre line: the largest normal distance of the end points of the
    nearest coarse line within 3 degrees of its direction (full-image pixels)."""
    out = []
    for a, b in true_lines:
        t = (b - a) / np.linalg.norm(b - a)
        nrm = np.array([-t[1], t[0]])
        d = coarse[:, 1] - coarse[:, 0]
        par = np.abs(d @ t) / np.linalg.norm(d, axis=1) > np.cos(np.radians(3.0))
        dn = np.abs((coarse - a) @ nrm).max(axis=1)
        out.append(np.where(par, dn, np.inf).min())
    return np.array(out)


def test_quarter_copy_lines_lie_on_every_stroke_4k(still_4k):
    """At 3840x2160 the search runs at 0.25, where one pixel is 4 of the frame's.
    The coarse lines must still start the centring pass (on the 0.5 copy, profile
    half-length at least 3 px there, i.e. 6 px of the frame) on the stroke: every
    true centre line has a coarse line within 3 px (half that reach, the rest left
    for the stroke's own half width)."""
    d, si = still_4k
    det = detection.detect_grid_lines(si.image.astype(np.float32) / 255.0)
    true_lines = np.concatenate(si.segments)
    assert len(true_lines) == 2 * d.lines_per_family
    off = _offsets(det.coarse, true_lines)
    assert np.all(off <= 3.0), np.sort(off)[-5:]


@pytest.mark.slow
def test_interval_holds_at_4k_monte_carlo():
    """16 seeded 3840x2160 stills (f 33-40 mm, roll within 10 degrees, clutter):
    the 95 % interval's coverage and the spread of z = (f - truth) / sigma within
    the bounds the trial count allows (tests/mcstats.py), both sides."""
    rng = np.random.default_rng(2024)
    z, inside = [], 0
    n = 16
    for k in range(n):
        f_mm = float(rng.uniform(33.0, 40.0))
        d, si = _still(
            3840,
            2160,
            500 + k,
            f_mm=f_mm,
            roll_deg=float(rng.uniform(-10, 10)),
            clutter=int(rng.integers(0, 4)),
        )
        cal = calibrate(si.image, CalibrationOptions(angle_deg=d.alpha_deg))
        truth = si.camera.focal_length_px
        lo, hi = cal.ci95_px
        inside += lo <= truth <= hi
        z.append((cal.focal_length_px - truth) / cal.std_px)
    clo, chi = coverage_bounds(n)
    assert clo <= inside / n <= chi, (inside, np.round(z, 2))
    slo, shi = std_ratio_bounds(n)
    assert slo <= float(np.std(z, ddof=1)) <= shi, np.round(z, 2)


def test_split_from_the_longest_lines_pairs_equals_all_pairs(still_4k, monkeypatch):
    """split_families proposes vanishing points from the pairs of the
    MAX_PAIR_LINES longest lines only: on a 4K still's ~100 coarse lines (more
    than that) the split is the one every pair gives."""
    from focalgrid.calib.grid import families as fm

    _, si = still_4k
    coarse = detection.detect_grid_lines(si.image.astype(np.float32) / 255.0).coarse
    assert len(coarse) > fm.MAX_PAIR_LINES
    size = si.image.shape[::-1]
    fast = fm.split_families(coarse, image_size=size)
    monkeypatch.setattr(fm, "MAX_PAIR_LINES", 10**6)
    full = fm.split_families(coarse, image_size=size)
    for a, b in zip(fast.families, full.families, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast.rejected, full.rejected)
    np.testing.assert_allclose(fast.vanishing_h, full.vanishing_h)
