"""calib/core/imageio.py: 8-bit images become float32 grey with the values of dividing
by 255 (grey bit for bit; BGR, BGRA within 2e-7; strided); float images are
clipped, and their NaN and inf replaced (only then is the replacing pass run)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from focalgrid.calib.core.imageio import to_grey


def _reference(img: np.ndarray) -> np.ndarray:
    f = np.divide(img, np.float32(255.0), dtype=np.float32)
    if f.ndim == 3:
        f = cv2.cvtColor(np.ascontiguousarray(f[..., :3]), cv2.COLOR_BGR2GRAY)
    return f


@pytest.mark.parametrize("shape", [(270, 480), (271, 483, 3), (270, 480, 4)])
def test_uint8_is_the_division_bit_for_bit(shape):
    img = np.random.default_rng(5).integers(0, 256, shape, dtype=np.uint8)
    got = to_grey(img)
    assert got.dtype == np.float32 and got.flags.c_contiguous
    if img.ndim == 2:
        np.testing.assert_array_equal(
            got.view(np.uint32), _reference(img).view(np.uint32)
        )
    else:  # colour: weighted straight into float32 (imageio._grey_from_bgr8)
        np.testing.assert_allclose(got, _reference(img), rtol=0, atol=2e-7)
    strided = img[::2, ::3]
    np.testing.assert_allclose(to_grey(strided), _reference(strided), rtol=0, atol=2e-7)
    full = np.full((64, 64, *shape[2:]), 255, np.uint8)
    assert to_grey(full).max() == np.float32(1.0)


def test_float_images_clipped_and_non_finite_replaced():
    img = np.array([[0.5, np.nan], [np.inf, -np.inf]], np.float64)
    img = np.pad(img, ((0, 62), (0, 62)), constant_values=2.0)
    got = to_grey(img)
    assert got.dtype == np.float32
    assert got[0, 0] == np.float32(0.5) and got[0, 1] == 0 and got[1, 0] == 1
    assert got[1, 1] == 0 and got[-1, -1] == 1
    clean = np.random.default_rng(1).random((64, 64)) * 1.2 - 0.1
    np.testing.assert_array_equal(
        to_grey(clean), np.clip(clean.astype(np.float32), 0, 1)
    )


def test_colour_to_grey_in_bands_is_the_whole_image_conversion(monkeypatch):
    """8-bit colour is converted a band of rows at a time (issue 25: the peak
    memory of a photo), with the values of the whole-image conversion, bit for
    bit, whatever the band's size."""
    import cv2

    from focalgrid.calib.core import imageio

    img = np.random.default_rng(3).integers(0, 256, (301, 517, 4), dtype=np.uint8)
    b, g, r = cv2.split(img)[:3]
    whole = np.empty(img.shape[:2], np.float32)
    cv2.addWeighted(b, 0.114 / 255, g, 0.587 / 255, 0.0, dst=whole, dtype=cv2.CV_32F)
    cv2.addWeighted(whole, 1.0, r, 0.299 / 255, 0.0, dst=whole, dtype=cv2.CV_32F)
    for band_pixels in (1, 517 * 7, 517 * 300, 1 << 20):
        monkeypatch.setattr(imageio, "_BAND_PIXELS", band_pixels)
        assert np.array_equal(imageio.to_grey(img), whole)


@pytest.mark.parametrize("band_pixels", [517, 517 * 7, 517 * 300, 1 << 20])
def test_split_image_in_bands_decides_and_converts_as_the_whole_image(
    monkeypatch, band_pixels
):
    """split_image compares and converts 8-bit colour a band of rows at a time:
    a grey image written as RGB (channels within the tolerance) comes out as
    to_grey's grey, bit for bit; a difference beyond it anywhere, even in the
    last pixel only, makes it colour, its planes the whole image's."""
    from focalgrid.calib.core import imageio

    monkeypatch.setattr(imageio, "_BAND_PIXELS", band_pixels)
    rng = np.random.default_rng(4)
    base = rng.integers(3, 253, (301, 517), dtype=np.uint8)
    grey_rgb = cv2.cvtColor(base, cv2.COLOR_GRAY2BGR)
    for img in (grey_rgb, cv2.cvtColor(grey_rgb, cv2.COLOR_BGR2BGRA)):
        g, planes = imageio.split_image(img)
        assert planes is None and np.array_equal(g, to_grey(img))
    near = grey_rgb.copy()
    near[..., 2] += rng.integers(0, 3, base.shape, dtype=np.uint8)  # <= 2 levels
    g, planes = imageio.split_image(near)
    assert planes is None and np.array_equal(g, to_grey(near))
    for y, x in ((300, 516), (0, 0), (150, 3)):
        far = grey_rgb.copy()
        far[y, x, 0] += 3
        g, planes = imageio.split_image(far)
        assert g is None and len(planes) == 3
        for got, want in zip(planes, cv2.split(far), strict=True):
            assert got.flags.c_contiguous and np.array_equal(got, want)
