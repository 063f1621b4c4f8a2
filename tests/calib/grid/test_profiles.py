"""calib/grid/profiles.py: the second moment across a stroke. A box stroke of
width w blurred by a Gaussian of sigma has variance w^2/12 + sigma^2 (the two
convolved); two blurs of the same stroke differ by the difference of their
sigma^2, on a stroke at any angle; the ink is the dip's area."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erf

from focalgrid.calib.grid.profiles import profile_variances, sample_image

PAPER, INK = 0.9, 0.1


def _stroke(shape, centre, direction, width, sigma):
    """A dark box stroke of ``width`` through ``centre`` blurred by a Gaussian of
    ``sigma``, evaluated exactly at the pixel centres (linear light)."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    u = np.asarray(direction, float) / np.hypot(*direction)
    d = (xx - centre[0]) * -u[1] + (yy - centre[1]) * u[0]
    r = sigma * math.sqrt(2.0)
    covered = 0.5 * (erf((d + width / 2) / r) - erf((d - width / 2) / r))
    return (PAPER - (PAPER - INK) * covered).astype(np.float32)


def _variance(img, centre, direction, half, **kw):
    return profile_variances(
        img, np.array([centre]), np.array([direction]), np.array([half]), **kw
    )


def test_a_wide_blurred_box_has_the_convolved_variance():
    """Large in pixels (w = 24, sigma = 12), so that the bilinear sampling's own
    spread (1/6 px^2) is 0.1 % of the answer."""
    w, sigma = 24.0, 12.0
    img = _stroke((200, 260), (130.3, 100.0), (0.0, 1.0), w, sigma)
    var, ink = _variance(img, (130.3, 100.0), (0.0, 1.0), 80.0, with_ink=True)
    assert var[0] == pytest.approx(w**2 / 12 + sigma**2, rel=2e-3)
    assert ink[0] == pytest.approx((PAPER - INK) * w, rel=2e-3)


@pytest.mark.parametrize("angle_deg", [0.0, 23.0, 66.4, 90.0, 135.0])
def test_two_blurs_differ_by_their_sigma_squared(angle_deg):
    """A 4 px stroke at sigma 1 and 2 px: the difference of the variances is
    4 - 1 = 3 px^2 (width and sampling cancel), whatever the stroke's angle. Each
    is w^2/12 + sigma^2 plus the bilinear sampling's own 1/6 px^2 (a linear
    interpolant through unit-spaced samples has the samples' second moment plus
    that of the unit hat function)."""
    a = math.radians(angle_deg)
    u, c = (math.cos(a), math.sin(a)), (80.4, 70.7)
    var = [
        _variance(_stroke((150, 160), c, u, 4.0, s), c, u, 14.0)[0] for s in (1.0, 2.0)
    ]
    assert var[1] - var[0] == pytest.approx(3.0, rel=2e-3)
    for v, s in zip(var, (1.0, 2.0), strict=True):
        assert v == pytest.approx(4.0**2 / 12 + s**2 + 1 / 6, rel=2e-3)


def test_srgb_levels_are_decoded_first():
    """The same stroke stored as sRGB levels in [0, 1] and measured with
    ``srgb=True`` gives the linear image's variance (to the small bias of
    interpolating encoded levels)."""
    lin = _stroke((120, 120), (60.0, 60.0), (1.0, 1.0), 5.0, 1.5)
    enc = np.where(
        lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055
    )
    args = ((60.0, 60.0), (1.0, 1.0), 15.0)
    want = _variance(lin, *args)[0]
    assert _variance(enc.astype(np.float32), *args, srgb=True)[0] == pytest.approx(
        want, rel=0.02
    )
    # not decoded, the encoded levels give another (wrong) spread
    assert abs(_variance(enc.astype(np.float32), *args)[0] / want - 1) > 0.05


def test_no_dip_is_nan_and_many_profiles_at_once():
    flat = np.full((60, 60), 0.5, np.float32)
    assert np.isnan(_variance(flat, (30.0, 30.0), (0.0, 1.0), 8.0)[0])
    img = _stroke((100, 200), (0.0, 50.0), (1.0, 0.0), 3.0, 1.0)
    centres = np.array([[40.0, 50.0], [100.0, 50.0], [160.0, 50.0]])
    dirs = np.tile([1.0, 0.0], (3, 1))
    many = profile_variances(img, centres, dirs, np.full(3, 10.0))
    one = [_variance(img, c, (1.0, 0.0), 10.0)[0] for c in centres]
    np.testing.assert_allclose(many, one, rtol=1e-6)


def test_sample_image_is_bilinear_with_the_border_replicated():
    img = np.arange(12, dtype=np.float32).reshape(3, 4)  # value = 4 y + x
    pts = np.array([[[0.5, 0.0], [1.25, 1.5], [-3.0, 0.0], [2.0, 7.0]]])
    got = sample_image(img, pts)
    assert got.shape == (1, 4)
    np.testing.assert_allclose(got[0], [0.5, 7.25, 0.0, 10.0], atol=1e-2)
