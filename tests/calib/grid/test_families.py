"""calib.families: the split of the coarse lines into the two families, and its
confirmation from a known split (a video's previous frame)."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.grid.families import confirm_split, split_families
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540


@pytest.fixture(scope="module")
def lines():
    """The detected lines of a render (both families, the first family first)
    and the search's split of them."""
    d = design_pattern(DesignParams(camera=Camera(700.0, W, H), stroke_width_px=3.0))
    si = sy.render_design(
        d, roll_deg=7.0, noise=0.02, blur_px=0.5, rng=np.random.default_rng(5)
    )
    cal = calibrate(si.image, CalibrationOptions(angle_deg=d.alpha_deg))
    seg = cal.detected_segments
    return seg, split_families(seg, image_size=(W, H))


def test_the_searched_split_is_confirmed_as_it_is(lines):
    seg, split = lines
    got = confirm_split(seg, split.families, image_size=(W, H))
    assert got is not None
    for a, b in zip(got.families, split.families, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(got.rejected, split.rejected)
    for a, b in zip(got.vanishing_h, split.vanishing_h, strict=True):
        # the same point (homogeneous: up to sign)
        assert (
            abs(abs(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b) - 1) < 1e-12
        )


def test_the_longer_family_comes_first_whatever_the_order_given(lines):
    seg, split = lines
    got = confirm_split(seg, split.families[::-1], image_size=(W, H))
    assert got is not None
    np.testing.assert_array_equal(got.families[0], split.families[0])


def test_a_line_in_the_wrong_family_is_not_confirmed(lines):
    seg, split = lines
    a, b = split.families
    moved = (np.append(a, b[0]), b[1:])
    assert confirm_split(seg, moved, image_size=(W, H)) is None


def test_a_line_of_neither_family_is_not_confirmed(lines):
    """A stray line labelled as one of the family's: its least-squares vanishing
    point is off, or the stray line does not support it."""
    seg, split = lines
    a, _ = split.families
    stray = np.array([[[100.0, 100.0], [300.0, 420.0]]])
    seg2 = np.concatenate([seg, stray])
    fams = (np.append(a, len(seg)), split.families[1])
    assert confirm_split(seg2, fams, image_size=(W, H)) is None


def test_too_few_lines_in_a_family_are_not_confirmed(lines):
    seg, split = lines
    a, b = split.families
    assert confirm_split(seg, (a, b[:2]), image_size=(W, H)) is None
