"""Stroke profiles across the strokes: their second moments (px²), the measure of
blur that the defocus correction (:mod:`.defocus`) and the optics check
(:func:`.optics.measure_defocus_px`) share.
"""

from __future__ import annotations

import math

import numpy as np

from ..core import srgb_to_linear


def sample_image(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``img`` at ``pts`` (..., 2) (x, y pixels; the border
    replicated)."""
    import cv2

    m = pts.astype(np.float32)
    return cv2.remap(
        img, m[..., 0], m[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def profile_variances(
    image: np.ndarray,
    centres_px: np.ndarray,
    directions: np.ndarray,
    half_widths_px: np.ndarray,
    *,
    half_length_px: float = 3.0,
    per_px: float = 4.0,
    step_along_px: float = 0.5,
    srgb: bool = False,
    with_ink: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Second central moments (px²) of the ink across strokes: the grey-level dip
    perpendicular to each stroke at its centre, averaged along it; all profiles in
    one sampling, each ``per_px`` samples per px of its own window (the same
    count for all, so the widest sets it), ``step_along_px`` apart along the
    stroke, its baseline the median of its outer fifths; the ink is not clipped
    at 0, so zero-mean noise adds nothing to the moments on average.

    A stroke of width w imaged through a defocus disc of diameter c (and the pixel)
    has variance w²/12 + c²/16 + …, so the difference between a defocused and a
    sharp render of the same stroke gives c = 4 √(Δvar).

    Args:
        image (ndarray (H, W)): the grey image (linear light for blur).
        centres_px (ndarray (P, 2)): points on the strokes.
        directions (ndarray (P, 2)): the strokes' directions there.
        half_widths_px (ndarray (P,)): the windows' half-widths across.
        half_length_px (float): averaged over this along the stroke. Defaults to 3.
        per_px (float): samples per px across. Defaults to 4.
        step_along_px (float): sample spacing along. Defaults to 0.5.
        srgb (bool): ``image`` holds sRGB-encoded levels in [0, 1]: the samples
            are decoded to linear light (:func:`srgb_to_linear`). Defaults to
            False.
        with_ink (bool): also return each profile's ink (the dip's area, grey
            level × px). Defaults to False.

    Returns:
        ndarray (P,): variances (px²); NaN where the window holds no dip (and the
        ink, with ``with_ink``).
    """
    c = np.asarray(centres_px, float).reshape(-1, 2)
    u = np.asarray(directions, float).reshape(-1, 2)
    u = u / np.hypot(u[:, 0], u[:, 1])[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    half = np.asarray(half_widths_px, float).reshape(-1)
    m = max(2, math.ceil(per_px * half.max()))
    x = np.linspace(-1.0, 1.0, 2 * m + 1, dtype=np.float32)
    t = np.arange(-half_length_px, half_length_px + 1e-9, step_along_px)
    s = half[:, None].astype(np.float32) * x[None, :]  # (P, S)
    # (P, T, S, 2): centre + s normal + t direction
    pts = (c[:, None, :] + t[None, :, None] * u[:, None, :]).astype(np.float32)
    pts = pts[:, :, None, :] + s[:, None, :, None] * nrm[:, None, None, :].astype(
        np.float32
    )
    P, T, S = pts.shape[:3]
    prof = sample_image(np.asarray(image, np.float32), pts.reshape(P * T, S, 2))
    if srgb:
        prof = srgb_to_linear(prof * np.float32(255.0))
    prof = prof.reshape(P, T, S).mean(axis=1)
    k = max(2, S // 5)
    base = 0.5 * (np.median(prof[:, :k], axis=1) + np.median(prof[:, -k:], axis=1))
    ink = base[:, None] - prof
    tot = ink.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (ink * s).sum(axis=1) / tot
        var = (ink * (s - mean[:, None]) ** 2).sum(axis=1) / tot
    var = np.where(tot > 0, var, np.nan)
    if with_ink:
        return var, tot * (2 * half / (S - 1))
    return var


def crossing_midpoints(lines, others, per_line: int):
    """Midpoints between consecutive crossings of each of ``lines`` with the
    ``others`` (all lines at once), about ``per_line`` of them per line, evenly
    spread along it.

    Returns:
        tuple: the lines' indices (n,), and the crossings' positions t0 < t1 (n,)
        along the line from its first end.
    """
    if not lines or not others:
        return np.zeros(0, int), np.zeros(0), np.zeros(0)
    d = np.array([ln.direction for ln in lines])
    a = np.array([ln.extent[0] for ln in lines])
    length = np.hypot(*(np.array([ln.extent[1] for ln in lines]) - a).T)
    e = np.array([ln.direction for ln in others])
    w = np.array([ln.midpoint for ln in others])[None] - a[:, None]
    den = d[:, :1] * e[None, :, 1] - d[:, 1:] * e[None, :, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
    t[~((np.abs(den) > 1e-9) & (t > 0) & (t < length[:, None]))] = np.nan
    t = np.sort(t, axis=1)  # the crossings first, NaN last
    pairs = np.isfinite(t).sum(axis=1) - 1  # consecutive pairs on each line
    step = np.maximum(1, pairs // per_line)
    j = np.arange(t.shape[1] - 1)
    pick = (j < pairs[:, None]) & (j % step[:, None] == 0)
    rows, cols = np.nonzero(pick)
    return rows, t[rows, cols], t[rows, cols + 1]
