"""A colour photo's plane flat-fielded before its lines are found (docs/colour.md,
"Vignetting").

The ridge estimator's clipped weights take the brighter end of each window as
the baseline, so a smooth fall-off of the light across a stroke (vignetting: a
radial one) leaves a ramp in the ink that pulls every ridge point the same way
about the principal point: a magnification, f biased high. Dividing the plane by
the backlight's own smooth illumination, in linear light, takes the ramp out
before the lines are refined.

The illumination is estimated on a reduced copy (OpenCV throughout): a grey-level
closing with an elliptical kernel wider than twice the widest stroke (the dark
strokes vanish, the plate between them stays), a light blur, and a smooth
surface fitted to it over the plate only (regions far below the plate's level,
the dark surround, are left out so that dividing by them does not blow them up).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["DEGREE", "FLAT_REDUCE", "backlight", "flat_field"]

#: The reduced copy's scale: 1/4 (the fall-off is smooth at the image's scale).
FLAT_REDUCE = 4
#: Linear light below this fraction of the plate's level is not plate (the dark
#: surround; chosen as half the darkest plate the benchmark's widest lens shows,
#: cos^4 at the 18 mm design's corners: 19 %).
_PLATE_FRACTION = 0.1
#: ... nor is anything below this fraction of the fitted surface.
_PLATE_FRACTION_OF_FIT = 0.5
#: The illumination surface's degree in x and y.
DEGREE = 4
#: Refits of the surface, and the points left out: more than this many robust σ
#: below it (strokes the closing kept) or twice as many above.
_ITERATIONS = 6
_REJECT_SIGMAS = 2.5


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ik,kj->ij", a, b)


def backlight(plane: np.ndarray, max_stroke_width_px: float = 10.0) -> np.ndarray:
    """The plane's smooth illumination B (H, W) float32, normalised to 1 at the
    plate's level (its 99th percentile on the plate).

    The closing removes every stroke narrower than its kernel, but not a bundle
    of strokes closer together than it (where the families converge): a blur of
    the closing dips there by several per cent, which the division would turn
    into a bias of its own. So B is a smooth surface fitted to the closing over
    the plate (:data:`DEGREE` in x and y, least squares, refitted
    :data:`_ITERATIONS` times without the points more than :data:`_REJECT_SIGMAS`
    robust σ below it: the bundles and the surround's edge), evaluated at full
    size.

    Args:
        plane (ndarray (H, W) float32): the plane, values in [0, 1].
        max_stroke_width_px (float): the widest stroke looked for (px): the
            closing's kernel is wider than twice it.
    """
    g = np.asarray(plane, np.float32)
    H, W = g.shape
    s = FLAT_REDUCE
    h, w = max(8, H // s), max(8, W // s)
    small = cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA)
    sx, sy = W / w, H / h
    k = 2 * math.ceil((2.0 * max_stroke_width_px + 1.0) / min(sx, sy) / 2.0) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    closed = cv2.morphologyEx(
        small, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE
    )
    # a light blur for the noise the closing's max keeps (a kernel's width)
    closed = cv2.GaussianBlur(closed, (0, 0), k / 2.0, borderType=cv2.BORDER_REFLECT)
    level = float(np.percentile(closed, 99.0))
    if not (math.isfinite(level) and level > 0):
        return np.ones_like(g)
    # the reduced pixels' centres in full-size coordinates, normalised by W/2
    half = W / 2.0
    ys = ((np.arange(h) + 0.5) * sy - 0.5 - H / 2.0) / half
    xs = ((np.arange(w) + 0.5) * sx - 0.5 - W / 2.0) / half
    D = DEGREE
    # the surface sum_ij c_ij u^i v^j on the grid is Pv C Pu^T, and the normal
    # equations' sums are moments of the grid's weights: all separable, small
    pu = xs[:, None] ** np.arange(2 * D + 1)[None, :]  # (w, 2D+1)
    pv = ys[:, None] ** np.arange(2 * D + 1)[None, :]  # (h, 2D+1)
    terms = [(i, j) for i in range(D + 1) for j in range(D + 1 - i)]
    ii = np.array([t[0] for t in terms])
    jj = np.array([t[1] for t in terms])
    keep = closed > _PLATE_FRACTION * level
    if keep.sum() < 4 * len(terms):
        return np.ones_like(g)
    y = np.log(np.maximum(closed.astype(np.float64), 1e-4 * level))
    kept = keep
    coef = None
    for _ in range(_ITERATIONS):
        wgt = kept.astype(np.float64)
        # (einsum, not BLAS: a threaded matrix product stalls on a loaded machine)
        M = _mm(pv.T, _mm(wgt, pu))  # M[b, a] = sum w u^a v^b
        R = _mm(pv[:, : D + 1].T, _mm(wgt * y, pu[:, : D + 1]))
        ata = M[jj[:, None] + jj[None, :], ii[:, None] + ii[None, :]]
        coef = np.linalg.solve(ata, R[jj, ii])
        C = np.zeros((D + 1, D + 1))
        C[jj, ii] = coef
        fit = _mm(pv[:, : D + 1], _mm(C, pu[:, : D + 1].T))
        r = y - fit
        sig = 1.4826 * float(np.median(np.abs(r[kept]))) + 1e-6
        # not plate: far below the surface (under half of it: a surround
        # brighter than the darkest plate), or strokes the closing kept
        kept = (
            keep
            & (r > math.log(_PLATE_FRACTION_OF_FIT))
            & (r > -_REJECT_SIGMAS * sig)
            & (r < 2 * _REJECT_SIGMAS * sig)
        )
        if kept.sum() < 4 * len(terms):
            return np.ones_like(g)
    plate = float(np.percentile(fit[kept], 99.0))  # (logs)
    floor = float(fit[kept].min())
    # off the plate the surface is an extrapolation: never below the plate's
    # darkest fitted level (the surround is divided by no less); full size by
    # interpolating the reduced grid's surface (smooth at that scale)
    surf = np.exp(np.maximum(fit, floor) - plate).astype(np.float32)
    return cv2.resize(surf, (W, H), interpolation=cv2.INTER_LINEAR)


def _decode(v: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear light (float32; OpenCV's pow, the
    same curve as :func:`.core.srgb_to_linear`)."""
    v = np.asarray(v, np.float32)
    hi = cv2.pow((v + np.float32(0.055)) / np.float32(1.055), 2.4)
    return np.where(v <= 0.04045, v / np.float32(12.92), hi).astype(np.float32)


def _encode(v: np.ndarray) -> np.ndarray:
    """Linear light to sRGB-encoded values, in float32 (not clipped above 1)."""
    v = np.maximum(np.asarray(v, np.float32), np.float32(0.0))
    hi = np.float32(1.055) * cv2.pow(v, 1 / 2.4) - np.float32(0.055)
    return np.where(v <= 0.0031308, np.float32(12.92) * v, hi).astype(np.float32)


def flat_field(
    plane: np.ndarray, max_stroke_width_px: float = 10.0, *, srgb: bool = True
) -> np.ndarray:
    """The plane divided by its illumination (:func:`backlight`), in linear light:
    the plate at its brightest level everywhere, the strokes' contrast kept.

    A fall-off of the light multiplies linear light; an sRGB-encoded plane (a
    camera's photo: ``srgb``) is decoded first and encoded again after, so that
    the ink, the plate and the strokes' edges are all divided by the same
    factor (dividing the encoded values would divide the plate by V^(1/2.4) and
    the ink, where sRGB is linear, by V). float32, the plane's shape.
    """
    g = np.asarray(plane, np.float32)
    lin = _decode(g) if srgb else g
    b = backlight(lin, max_stroke_width_px)
    flat = np.divide(lin, np.maximum(b, 1e-3), dtype=np.float32)
    return _encode(flat) if srgb else flat
