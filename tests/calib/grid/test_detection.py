"""Detection stage (calib/grid/detection.py): image -> fitted lines of both families."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import PatternNotFoundError
from focalgrid.calib.core.imageio import load_image
from focalgrid.calib.grid.detection import (
    Detection,
    centre_line_points,
    detect_grid_lines,
    resplit_undistorted,
)
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540


@pytest.fixture(scope="module")
def render():
    cam = Camera(35.0 / 36.0 * W, W, H, ((W - 1) / 2, (H - 1) / 2))
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(3))
    return design, load_image(si.image)


def test_grid_detection_finds_every_stroke_of_both_families(render):
    design, grey = render
    det = detect_grid_lines(grey)
    assert isinstance(det, Detection)
    n = design.lines_per_family
    assert [len(f) for f in det.families] == [n, n]
    assert det.rejected.ndim == 3 and det.rejected.shape[1:] == (2, 2)
    # the coarse lines and the settings a second split needs are kept
    assert det.coarse is not None and det.refine["image_size"] == (W, H)
    for fam in det.families:
        d = np.array([ln.direction for ln in fam])
        # one family's lines converge: their directions differ by < 30 degrees
        assert np.min(np.abs(d @ d[0])) > np.cos(np.radians(30))
    with pytest.raises(dataclasses.FrozenInstanceError):
        det.rejected = np.zeros((0, 2, 2))


def test_no_strokes_is_pattern_not_found():
    with pytest.raises(PatternNotFoundError, match="no dark strokes"):
        detect_grid_lines(np.full((H, W), 0.8, np.float32))


def test_resplit_gains_nothing_without_distortion(render):
    _, grey = render
    det = detect_grid_lines(grey)
    assert resplit_undistorted(det, lambda p: p) is None
    # a detection without coarse lines (a board's corners) cannot be re-split
    bare = Detection(det.families, det.rejected)
    assert resplit_undistorted(bare, lambda p: p) is None


def test_centre_line_points_moves_points_along_the_normal_only(render):
    _, grey = render
    line = detect_grid_lines(grey).families[0][0]
    vp = np.array([1e5, 3e4, 1.0])
    moved = centre_line_points(line, vp)
    shift = moved - line.points
    # every point moves along the line's normal, by a small amount
    assert np.allclose(shift @ line.direction, 0.0, atol=1e-9)
    assert np.all(np.abs(shift @ line.normal) < 0.5)


def test_checkerboard_imports_detection_not_the_pipeline():
    code = (
        "import sys, focalgrid.calib.checkerboard.corners as c; "
        "assert 'focalgrid.calib.grid.detection' in sys.modules; "
        "assert 'focalgrid.calib.pipeline' not in sys.modules, 'pipeline'; "
        "assert c.detect_checkerboard_lines.__annotations__['return'] == 'Detection'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_centre_correction_batched_is_per_line_bit_for_bit():
    """detection._centre_line_points_many (what centroid_corrected uses) gives the
    points of centre_line_points line by line, exactly."""
    from focalgrid.calib.grid.detection import (
        _centre_line_points_many,
        centre_line_points,
        detect_grid_lines,
    )

    d = design_pattern(DesignParams(camera=Camera(622.0, 640, 360)))
    img = sy.render_design(d, noise=0.02, rng=np.random.default_rng(3)).image
    det = detect_grid_lines(img.astype(np.float32) / 255.0)
    for vp in (np.array([1.2e4, -3.4e3, 1.0]), np.array([1.0, 0.2, 0.0])):
        for fam in det.families:
            many = _centre_line_points_many(fam, vp)
            for ln, got in zip(fam, many, strict=True):
                np.testing.assert_array_equal(got, centre_line_points(ln, vp))
    assert _centre_line_points_many([], np.ones(3)) == []
