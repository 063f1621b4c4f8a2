"""Whether a colour image was ever a JPEG, from its pixels: the 8×8 block grid
of the DCT quantisation (issue 24; docs/colour.md, "Ridge weights by the
photo's history").

A JPEG quantises the DCT of every 8×8 block of its luma, aligned to a grid;
the high frequencies of a camera photo's blocks mostly quantise to 0, so the
decoded image, transformed on the same grid, has a spike of near-zero high
frequencies that no other grid shows. A lossless photo (PNG, TIFF, a render)
has the same statistics on every grid. :func:`jpeg_trace` measures the spike:
the fraction of near-zero high-frequency coefficients on the most-zero of the
64 grid offsets (so that an image cropped after it was compressed is still
found) less that of grids half a block away, on central crops of the luma.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["TRACE_THRESHOLD", "jpeg_trace", "was_jpeg"]

#: Side of the central crop (px, a multiple of 8) whose blocks are transformed
#: at each of the 64 offsets (16 × 16 blocks each) to find the grid.
CROP_PX = 128
#: Side of the crop (px, at most) the found grid is confirmed on.
CONFIRM_PX = 384
#: A coefficient counts as zero below this (8-bit levels): above the rounding
#: of a decoded JPEG's three 8-bit planes (σ ≈ 0.2 in the luma), below a
#: camera's noise.
ZERO_LEVELS = 0.35
#: The high frequencies: u + v at least this (43 of the 64).
HIGH_FROM = 6
#: A trace above this is a JPEG's. Lossless images (cameras of 1000-50 000 e-
#: full well, 8 and 16 bit, noiseless renders with CA, 1280×720) gave at most
#: 0.013, JPEGs at quality 80-99 at least 0.097 (quality 99) and 0.15-0.5 below
#: 97, cropped or not (tests/calib/grid/test_jpegtrace.py); between the two by
#: a factor of 3 and 2.4. Quality 100 (0.00) is not found: its chroma is
#: quantised by 1 and its blocks leave no trace.
TRACE_THRESHOLD = 0.04


@functools.cache
def _dct_matrix(n: int = 8) -> np.ndarray:
    """The orthonormal DCT-II matrix (made once)."""
    k = np.arange(n)
    c = np.cos(math.pi * (2 * k[None, :] + 1) * k[:, None] / (2 * n))
    c *= math.sqrt(2.0 / n)
    c[0] /= math.sqrt(2.0)
    return c


def jpeg_trace(planes) -> float:
    """The block-grid trace (see the module docstring) of a colour image's
    (B, G, R) planes, 8- or 16-bit (16-bit levels taken /257); 0.0 for an
    image smaller than the crop plus 8 px, or of float planes.

    The grid is found on a :data:`CROP_PX` crop at all 64 offsets; the trace is
    then measured on a :data:`CONFIRM_PX` crop, the found grid against four
    offsets half a block away (a structured, noiseless render's own phase
    effects average out over the larger crop)."""
    lum = _luma(planes)
    if lum is None or min(lum.shape) < CROP_PX + 8:
        return 0.0
    small = _centre(lum, CROP_PX + 8)
    fractions = np.array(
        [_zero_fraction(small, *divmod(k, 8), CROP_PX) for k in range(64)]
    )
    dy, dx = divmod(int(np.argmax(fractions)), 8)
    n = min(CONFIRM_PX, (min(lum.shape) - 8) // 8 * 8)
    big = _centre(lum, n + 8)
    found = _zero_fraction(big, dy, dx, n)
    others = [
        _zero_fraction(big, (dy + ey) % 8, (dx + ex) % 8, n)
        for ey, ex in ((4, 4), (0, 4), (4, 0), (2, 6))
    ]
    return float(found - np.median(others))


def _luma(planes) -> np.ndarray | None:
    b, g, r = planes[:3]
    dtype = np.asarray(g).dtype
    if dtype not in (np.uint8, np.uint16):
        return None
    scale = 1.0 / 257.0 if dtype == np.uint16 else 1.0
    return (
        0.299 * np.asarray(r, np.float64)
        + 0.587 * np.asarray(g, np.float64)
        + 0.114 * np.asarray(b, np.float64)
    ) * scale


def _centre(img: np.ndarray, n: int) -> np.ndarray:
    """The central n × n crop, its corner on the image's 8-px grid."""
    H, W = img.shape
    y0, x0 = (H - n) // 2 // 8 * 8, (W - n) // 2 // 8 * 8
    return img[y0 : y0 + n, x0 : x0 + n]


def _zero_fraction(img: np.ndarray, dy: int, dx: int, n: int) -> float:
    """The fraction of near-zero high-frequency DCT coefficients of the n × n
    blocks' grid at offset (dy, dx)."""
    c = _dct_matrix()
    blk = img[dy : dy + n, dx : dx + n].reshape(n // 8, 8, n // 8, 8)
    coef = np.einsum("ij,ajbk,lk->abil", c, blk, c, optimize=True)
    return float(np.mean(np.abs(coef[..., _high_frequencies()]) < ZERO_LEVELS))


@functools.cache
def _high_frequencies() -> np.ndarray:
    """(8, 8) bool: the coefficients with u + v >= :data:`HIGH_FROM` (made once)."""
    u, v = np.meshgrid(np.arange(8), np.arange(8), indexing="ij")
    return (u + v) >= HIGH_FROM


def was_jpeg(planes) -> bool:
    """Whether the planes carry a JPEG's block grid (:data:`TRACE_THRESHOLD`)."""
    return jpeg_trace(planes) > TRACE_THRESHOLD
