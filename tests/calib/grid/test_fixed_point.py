"""calib/grid/fixed_point.py: starts a pixel apart settle onto the same lines, so
that the refinement's decisions (calib/grid/lines.py) are the same from a Hough
search as from a video's previous frame; duplicates of one stroke are one line."""

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.imageio import load_image
from focalgrid.calib.grid.detection import detect_grid_lines, prior_lines
from focalgrid.calib.grid.fixed_point import SETTLED_PX, distinct_lines, settle_lines
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 640, 360


@pytest.fixture(scope="module")
def scene():
    cam = Camera(35 / 36 * W, W, H)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(d, noise=0.05, blur_px=0.5, rng=np.random.default_rng(7))
    grey = load_image(si.image)
    det = detect_grid_lines(grey)
    lines = np.array([ln.extent for f in det.families for ln in f])
    return grey, lines


def _offsets(a, b):
    """The largest distance of b's ends from the lines a (pairwise)."""
    d = a[:, 1] - a[:, 0]
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.linalg.norm(d, axis=1)[:, None]
    return np.abs(np.einsum("lex,lx->le", b - a[:, :1], n)).max()


def test_starts_a_pixel_apart_settle_onto_the_same_lines(scene):
    grey, lines = scene
    rng = np.random.default_rng(3)
    kw = dict(half_window_px=4, stroke_width_px=3.0, dark=True)
    a, ok_a, n_a = settle_lines(grey, lines, **kw)
    moved = lines + rng.uniform(-1.0, 1.0, lines.shape)
    b, ok_b, n_b = settle_lines(grey, moved, **kw)
    assert ok_a.all() and ok_b.all()
    # the starts were ~1 px apart, the settled lines agree to a few SETTLED_PX
    assert _offsets(lines, moved) > 0.5
    assert _offsets(a, b) < 20 * SETTLED_PX
    assert 2 <= n_a <= 10 and 2 <= n_b <= 10
    # on the strokes: within a few hundredths of a pixel of the detection
    assert _offsets(lines, a) < 0.05


def test_a_start_off_every_stroke_does_not_settle(scene):
    grey, _ = scene
    far = np.array([[[5.0, 5.0], [6.0, 300.0]]])  # along the frame's edge
    _, ok, _ = settle_lines(grey, far, half_window_px=4, stroke_width_px=3.0, dark=True)
    assert not ok.any()


def test_distinct_lines_maps_duplicates_to_the_first():
    a = np.array([[0.0, 0.0], [100.0, 0.0]])
    b = a + np.array([0.0, 0.2])  # the same stroke
    c = a + np.array([0.0, 5.0])  # another
    rep = distinct_lines(np.array([a, b, c, b]), np.array([True, True, True, False]))
    assert rep.tolist() == [0, 0, 2, -1]


def test_detection_from_its_own_lines_uses_the_same_profiles(scene):
    grey, lines = scene
    det = detect_grid_lines(grey)
    with prior_lines(lines + 0.3):
        again = detect_grid_lines(grey)
    key = sorted(
        (len(ln.index), round(float(ln.midpoint @ ln.normal), 2))
        for f in det.families
        for ln in f
    )
    key2 = sorted(
        (len(ln.index), round(float(ln.midpoint @ ln.normal), 2))
        for f in again.families
        for ln in f
    )
    assert key == key2
