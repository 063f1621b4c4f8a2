"""calib/overlay.py: the picture of a calibration on its image. Each family's
lines in its colour, the rejects grey, the principal point's marker, the picture
dimmed under them; a lens's curved tracks drawn instead of straight segments; the
file written, or one InputError."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera import Distortion
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.overlay import (
    CENTRE_COLOUR,
    FAMILY_COLOURS,
    REJECTED_COLOUR,
    draw_overlay,
    write_overlay,
)

H, W = 240, 400


def _calibration(**kw):
    base = dict(
        segments=[
            np.array([[[20.0, 180.0], [380.0, 180.0]]]),  # family 1: y = 180
            np.array([[[340.0, 60.0], [340.0, 230.0]]]),  # family 2: x = 340
        ],
        rejected_segments=np.array([[[20.0, 210.0], [200.0, 210.0]]]),
        principal_point_px=(200.0, 120.0),
        vanishing_points_px=np.array([[5000.0, 120.0], [200.0, -4000.0]]),
        ci95_px=(495.0, 505.0),
        focal_length_px=500.0,
        distortion=None,
        tracks=[],
    )
    base.update(kw)
    return SimpleNamespace(**base)


def _is(pixel: np.ndarray, colour) -> bool:
    """The pixel shows ``colour`` (within the antialiasing's blend with the grey
    picture, 180: far closer to the colour than to any other drawn here)."""
    return int(np.abs(pixel.astype(int) - np.array(colour)).max()) <= 30


def _image() -> np.ndarray:
    return np.full((H, W), 200, np.uint8)


def test_lines_in_their_colours_on_the_dimmed_picture():
    out = draw_overlay(_image(), _calibration())
    assert out.shape == (H, W, 3) and out.dtype == np.uint8
    assert _is(out[180, 100], FAMILY_COLOURS[0])
    assert _is(out[150, 340], FAMILY_COLOURS[1])
    assert _is(out[210, 100], REJECTED_COLOUR)
    # away from everything: the grey level dimmed, 200 * 0.6 + 60
    assert out[60, 150].tolist() == [180, 180, 180]
    # the principal point's cross (its left arm, where no arrow goes)
    assert _is(out[120, 197], CENTRE_COLOUR) and _is(out[123, 200], CENTRE_COLOUR)
    # the arrows towards the vanishing points: right of and above the centre
    assert _is(out[120, 200 + 50], FAMILY_COLOURS[0])
    assert _is(out[120 - 50, 200], FAMILY_COLOURS[1])
    # the caption's black box at the top left
    assert out[3, 3].tolist() == [0, 0, 0]


def test_an_infinite_vanishing_point_draws_no_arrow():
    vps = np.array([[np.inf, np.inf], [200.0, -4000.0]])
    out = draw_overlay(_image(), _calibration(vanishing_points_px=vps))
    assert out[120, 200 + 50].tolist() == [180, 180, 180]


def test_with_a_lens_the_tracks_are_drawn_not_the_segments():
    x = np.linspace(20.0, 380.0, 30)
    curve = np.stack([x, 150.0 + 20.0 * ((x - 200.0) / 180.0) ** 2], axis=1)
    cal = _calibration(
        distortion=Distortion(-0.1, reference_focal_px=500.0),
        tracks=[[curve], []],
    )
    out = draw_overlay(_image(), cal)
    assert _is(out[150, 200], FAMILY_COLOURS[0])  # the track's middle
    assert _is(out[170, 21], FAMILY_COLOURS[0])  # its bent end
    assert out[180, 100].tolist() == [180, 180, 180]  # the segment is not drawn


def test_write_overlay(tmp_path):
    cal = _calibration()
    path = tmp_path / "overlay.png"
    write_overlay(_image(), cal, path)
    back = cv2.imread(str(path), cv2.IMREAD_COLOR)
    np.testing.assert_array_equal(back, draw_overlay(_image(), cal))
    with pytest.raises(InputError, match="cannot write the overlay"):
        write_overlay(_image(), cal, tmp_path / "missing" / "o.png")
    with pytest.raises(InputError, match="cannot write the overlay"):
        write_overlay(_image(), cal, tmp_path / "o.unknown")
