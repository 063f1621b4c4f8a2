"""Colour photos: the sensor's green sites in a demosaiced image, green
re-interpolated from its own sites, and the red and blue strokes' offsets from
green's fitted lines (the lateral chromatic aberration).

A camera's colour image is a Bayer mosaic demosaiced. Every OpenCV demosaic
(bilinear, edge-aware, VNG) keeps each raw sample at its own site; at the other
sites green is interpolated, from green alone (bilinear, edge-aware) or from the
local red and blue (VNG: green = red + a smooth colour difference), which mixes
the red and blue magnifications into green's. :func:`green_phase` finds which of
the two quincunxes holds the raw green, and :func:`regreen` rebuilds green there
from its own samples only.

:func:`channel_offsets` samples the other planes across green's fitted lines and
returns each line's mean offset of the stroke's centroid from the line, measured
the same way in green itself (so that what the centroid does to any stroke
cancels); :func:`fit_magnification` fits a magnification about the principal
point to them, δ = a ρ + s·ν (ρ the line's signed distance from the principal
point, ν its normal, s a shift of the plane).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..core import (
    HEADER_BYTES,
    JpegChroma,
    jpeg_chroma,
    read_image,
    split_image,
    to_grey,
)
from .lines import RidgeLine
from .sampling import profile_centroids, remap_response

#: :func:`green_phase`'s least ratio of the two quincunxes' unexplained
#: high-pass variance (raw sites over interpolated ones) for a decision.
PHASE_MIN_RATIO = 1.5
#: Its crops (px, even), four of them, at the frame's quarter points.
PHASE_CROP_PX = 192


def mean_of_four(img: np.ndarray) -> np.ndarray:
    """The mean of each pixel's four edge neighbours (float32, reflected border)."""
    import cv2

    k = np.array([[0, 0.25, 0], [0.25, 0, 0.25], [0, 0.25, 0]], np.float32)
    return cv2.filter2D(img, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)


def _parity(h: int, w: int) -> np.ndarray:
    """(h, w) bool: x + y odd."""
    return (np.add.outer(np.arange(h) & 1, np.arange(w) & 1) & 1).astype(bool)


@dataclass(frozen=True)
class GreenPhase:
    """:func:`green_phase`'s decision.

    Attributes:
        phase (int | None): 0 when the raw green sits where x + y is even (GRBG,
            GBRG), 1 where it is odd (RGGB, BGGR), None when undecided.
        ratio (float): the larger quincunx's unexplained high-pass variance over
            the smaller one's (1 for an image that was never a mosaic).
    """

    phase: int | None
    ratio: float


def green_phase(
    b: np.ndarray,
    g: np.ndarray,
    r: np.ndarray,
    *,
    min_ratio: float = PHASE_MIN_RATIO,
    crop: int = PHASE_CROP_PX,
) -> GreenPhase:
    """Which quincunx holds the sensor's raw green, from four crops of the planes.

    At the interpolated sites green's high-pass (the pixel less the mean of its
    four neighbours) is explained by its neighbours (bilinear, edge-aware: it is
    their mean, or two of them) or by the red and blue high-pass at that pixel
    (VNG); at the raw sites it is not. Per quincunx, the variance of green's
    high-pass left after a least-squares fit on red's and blue's; the raw one has
    the larger. Lossless images are decided (tests/calib/grid/test_colour.py);
    JPEG's 8×8 blocks and chroma subsampling hide the difference, and the
    detector then abstains rather than guess (``phase`` None).

    Args:
        b, g, r (ndarray (H, W)): the planes (any dtype).
        min_ratio (float): the least ratio for a decision. Defaults to
            :data:`PHASE_MIN_RATIO`.
        crop (int): the crops' side (px). Defaults to :data:`PHASE_CROP_PX`.
    """
    H, W = g.shape
    crop = int(min(crop, H // 2, W // 2)) & ~1
    ys = {max(0, (H // 4 - crop // 2) & ~1), max(0, (3 * H // 4 - crop // 2) & ~1)}
    xs = {max(0, (W // 4 - crop // 2) & ~1), max(0, (3 * W // 4 - crop // 2) & ~1)}
    # per quincunx the normal equations of hp(G) ~ hp(R), hp(B): sums of the
    # products (the crops' 2 px borders left out)
    sums = np.zeros((2, 6))
    for y0 in sorted(ys):
        for x0 in sorted(xs):
            hp = []
            for plane in (r, b, g):
                sub = plane[y0 : y0 + crop, x0 : x0 + crop].astype(np.float32)
                hp.append((sub - mean_of_four(sub))[2:-2, 2:-2])
            for k in (0, 1):  # k: x + y parity (the crops start at even offsets)
                sites = [
                    np.concatenate(
                        [h[0::2, k::2].ravel(), h[1::2, 1 - k :: 2].ravel()]
                    ).astype(np.float64)
                    for h in hp
                ]
                hr, hb, hg = sites
                # (ufunc sums, not BLAS: no threads, the same bits everywhere)
                sums[k] += [
                    np.sum(hr * hr),
                    np.sum(hr * hb),
                    np.sum(hb * hb),
                    np.sum(hr * hg),
                    np.sum(hb * hg),
                    np.sum(hg * hg),
                ]
    res, frac = [], []
    for k in (0, 1):
        rr, rb, bb, rg, bg, gg = sums[k]
        A = np.array([[rr, rb], [rb, bb]])
        v = np.array([rg, bg])
        coef = np.linalg.lstsq(A, v, rcond=None)[0]
        unexplained = max(gg - float(coef @ v), 0.0)  # the residual's sum of squares
        res.append(unexplained)
        frac.append(unexplained / max(gg, 1e-300))
    if max(frac) < 0.01:  # green is red and blue everywhere: one image, no mosaic
        return GreenPhase(None, 1.0)
    lo, hi = min(res), max(res)
    ratio = hi / lo if lo > 0 else (math.inf if hi > 0 else 1.0)
    if not ratio >= min_ratio:
        return GreenPhase(None, float(ratio))
    return GreenPhase(0 if res[0] > res[1] else 1, float(ratio))


def regreen(
    g: np.ndarray,
    phase: int,
    *,
    avg4: np.ndarray | None = None,
    in_place: bool = False,
) -> np.ndarray:
    """Green (float32 (H, W)) with the sites off ``phase`` replaced by the mean of
    their four neighbours, which are all raw green sites: bilinear interpolation
    from green's own samples, so that no red or blue reaches it (``avg4``: that
    mean, if the caller has it; ``in_place``: written into ``avg4``, a float32
    array, rather than a copy)."""
    g = np.asarray(g, np.float32)
    if avg4 is None:
        out = mean_of_four(g)
    elif in_place and isinstance(avg4, np.ndarray) and avg4.dtype == np.float32:
        out = avg4
    else:
        out = np.array(avg4, np.float32, copy=True)
    p = int(phase)
    out[0::2, p::2] = g[0::2, p::2]
    out[1::2, 1 - p :: 2] = g[1::2, 1 - p :: 2]
    return out


#: The planes' order in :func:`.core.split_image` (OpenCV's BGR).
_INDEX = {"b": 0, "g": 1, "r": 2}


@dataclass(frozen=True)
class ColourInput:
    """What :func:`colour_view` found in a colour image.

    Attributes:
        planes (tuple): B, G, R as decoded (their own dtype).
        channel (str): the plane calibrated (``g``, ``r``, ``b`` or ``luma``).
        phase (GreenPhase | None): the sensor's green sites (green only).
        regreened (bool): green was re-interpolated from its own sites.
        green_sites (bool): green's sites were to be looked for.
        jpeg (JpegChroma | None): how the file stored its colour, when it is a
            JPEG file (None for an array or any other format).
    """

    planes: tuple
    channel: str
    phase: GreenPhase | None = None
    regreened: bool = False
    green_sites: bool = True
    jpeg: JpegChroma | None = None

    @functools.cached_property
    def block_trace(self) -> float:
        """The planes' JPEG block-grid trace (:func:`.jpegtrace.jpeg_trace`),
        measured when first asked for."""
        from .jpegtrace import jpeg_trace

        return jpeg_trace(self.planes)

    def plane(self, name: str) -> np.ndarray:
        """The plane ``r``, ``g`` or ``b`` as float32 in [0, 1]."""
        return to_grey(self.planes[_INDEX[name]])

    def other_planes(self):
        """(name, float32 plane) of r, g and b but the calibrated one."""
        for c in ("r", "g", "b"):
            if c != self.channel:
                yield c, self.plane(c)


def colour_view(
    image, channel: str = "auto", *, green_sites: bool = True
) -> tuple[np.ndarray, ColourInput | None]:
    """The image (a path or an array) as the grey array the calibrator reads, and
    its colour planes.

    A grey image, a colour one whose channels agree (:func:`.core.split_image`),
    or ``channel`` ``auto``/``luma`` on a grey one: :func:`.core.to_grey`'s grey,
    bit for bit, and None. A colour image: the plane ``channel`` names (``auto``:
    green; with ``green_sites``, green re-interpolated from the sensor's own
    green sites when :func:`green_phase` finds them), or ``luma`` (the grey as
    always), as float32 in [0, 1], and its :class:`ColourInput`.

    Raises:
        InputError: an unreadable image or an unknown channel.
    """
    from ..core import InputError

    if channel not in ("auto", "luma", "r", "g", "b"):
        raise InputError(f"channel must be r, g, b, luma or auto, got {channel!r}")
    img = image if isinstance(image, np.ndarray) else read_image(image)
    jpeg = None if isinstance(image, np.ndarray) else _jpeg_of(image)
    grey, planes = split_image(img)
    if planes is None and channel in ("auto", "luma"):
        return grey, None
    if planes is None:
        arr = np.asarray(img)
        if arr.ndim != 3:  # one plane: every channel is the image
            return grey, None
        planes = tuple(np.ascontiguousarray(arr[..., i]) for i in range(3))
    ch = "g" if channel == "auto" else channel
    if ch == "luma":
        return to_grey(img), ColourInput(planes, ch, green_sites=green_sites, jpeg=jpeg)
    plane = to_grey(planes[_INDEX[ch]])
    if ch != "g" or not green_sites:
        return plane, ColourInput(planes, ch, green_sites=green_sites, jpeg=jpeg)
    phase = green_phase(*planes)
    if phase.phase is None:
        return plane, ColourInput(planes, ch, phase, jpeg=jpeg)
    return regreen(plane, phase.phase), ColourInput(planes, ch, phase, True, jpeg=jpeg)


def _jpeg_of(path) -> JpegChroma | None:
    """:func:`.core.jpeg_chroma` of an image file's header (None if unreadable:
    the file was read a moment ago, so that is a race, not an error)."""
    try:
        with open(path, "rb") as fh:
            return jpeg_chroma(fh.read(HEADER_BYTES))
    except OSError:
        return None


@dataclass(frozen=True)
class ChannelOffsets:
    """:func:`channel_offsets`: per line, the other planes' mean offsets from it.

    Attributes:
        rho (ndarray (L,)): each line's signed distance from the principal point
            along its normal (px).
        normal (ndarray (L, 2)): its unit normal.
        offsets (ndarray (C, L)): per plane, the mean offset (px, along the
            normal) of its strokes' centroids from the line, less green's own
            measured the same way; NaN where too few profiles were measured.
        counts (ndarray (L,)): the profiles measured per line.
    """

    rho: np.ndarray
    normal: np.ndarray
    offsets: np.ndarray
    counts: np.ndarray


def _profile_grid(lines: list[RidgeLine], every: int, principal_point):
    """Where the profiles sit: every ``every``-th ridge point of each line, across
    the line's normal. Returns (line index (P,), points (P, 2), normals (P, 2),
    and each point's signed distance from the principal point along the normal
    (P,))."""
    ids, pts, nrm = [], [], []
    for k, ln in enumerate(lines):
        p = np.asarray(ln.points, float).reshape(-1, 2)[:: max(1, int(every))]
        if len(p) < 3:
            continue
        pts.append(p)
        ids.append(np.full(len(p), k))
        nrm.append(np.repeat(ln.normal[None, :], len(p), axis=0))
    if not pts:
        return np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    pts, nrm = np.concatenate(pts), np.concatenate(nrm)
    rho = np.einsum("ij,ij->i", pts - np.asarray(principal_point, float), nrm)
    return np.concatenate(ids), pts, nrm, rho


def _centroids(plane, pts, nrm, shift, offs, dark: bool):
    """Centroids (P,) of the profiles across ``pts`` along ``nrm``, each window
    centred at ``shift`` (P,) px from the point; NaN where it failed."""
    o = offs[:, None] + shift[None, :]
    mx = (pts[None, :, 0] + o * nrm[None, :, 0]).astype(np.float32)
    my = (pts[None, :, 1] + o * nrm[None, :, 1]).astype(np.float32)
    prof = remap_response(plane, mx, my)
    _, _, ok, c = profile_centroids(prof, offs, dark)
    return np.where(ok, shift + c, np.nan)


def _group_medians(ids: np.ndarray, v: np.ndarray, n: int, min_count: int = 5):
    """Per group 0..n-1 the median of the finite values ``v`` with that id (NaN
    with fewer than ``min_count``): one sort, no loop."""
    ok = np.isfinite(v)
    ids, v = ids[ok], v[ok]
    order = np.lexsort((v, ids))
    ids, v = ids[order], v[order]
    counts = np.bincount(ids, minlength=n)
    start = np.cumsum(counts) - counts
    lo = start + (counts - 1) // 2
    hi = start + counts // 2
    out = np.full(n, np.nan)
    has = counts >= min_count
    out[has] = 0.5 * (v[lo[has]] + v[hi[has]])
    return out


def channel_offsets(
    green: np.ndarray,
    planes: list[np.ndarray],
    lines: list[RidgeLine],
    principal_point,
    *,
    half_window_px: int = 6,
    every: int = 4,
    dark: bool = True,
) -> ChannelOffsets:
    """The other ``planes``' strokes' offsets from green's fitted ``lines``.

    Profiles across each line at every ``every``-th of its ridge points (the
    clipped-weight centroid of :func:`.sampling.profile_centroids`, as the
    refinement's, in a window centred on the ridge point); the same in ``green``
    at the same places. A line's offset is the median over its profiles of
    (plane − green): the centroid's own pull towards its window's centre, the
    crossings' and the pixel lattice's effects are the same in every plane and
    cancel. Its ρ is the mean of its profiles' (curved, distorted strokes: each
    point's own distance from the principal point).

    Args:
        green (ndarray (H, W) float32): the plane the lines were fitted on.
        planes (list of ndarray (H, W) float32, or functions returning one): the
            other planes, same scale; a function is called when its plane is
            measured, and its array dropped after.
        lines (list[RidgeLine]): green's fitted lines (both families).
        principal_point (tuple[float, float]): px.
        half_window_px (int): the profiles' half-length. Defaults to 6.
        every (int): every this many ridge points (2 px apart). Defaults to 4.
        dark (bool): dark strokes. Defaults to True.
    """
    h = int(half_window_px)
    offs = np.arange(-h, h + 1, dtype=np.float32)
    ids, pts, nrm, rho_p = _profile_grid(lines, every, principal_point)
    L = len(lines)
    normals = np.array([ln.normal for ln in lines], float).reshape(L, 2)
    out = np.full((len(planes), L), np.nan)
    counts = np.bincount(ids, minlength=L) if len(ids) else np.zeros(L, int)
    rho = np.bincount(ids, rho_p, minlength=L) / np.maximum(counts, 1)
    if len(ids) == 0:
        return ChannelOffsets(rho, normals, out, counts)
    zero = np.zeros(len(ids))
    cg = _centroids(green, pts, nrm, zero, offs, dark)
    for c, source in enumerate(planes):
        # made here, one at a time, when given as a function: a large photo's
        # float planes are never all held at once
        plane = source() if callable(source) else source
        out[c] = _group_medians(
            ids, _centroids(plane, pts, nrm, zero, offs, dark) - cg, L
        )
        del plane
    return ChannelOffsets(rho, normals, out, counts)


@dataclass(frozen=True)
class Magnification:
    """:func:`fit_magnification`: a plane's scale about the principal point
    relative to green's, δ = a ρ + s·ν.

    Attributes:
        scale (float): a (0.001: the plane is 0.1 % larger than green).
        std (float): its standard error (from the lines' scatter about the fit).
        shift_px (tuple[float, float]): s, the plane's shift (px).
        n_lines (int): lines used.
        rms_px (float): the lines' RMS residual about the fit (px).
    """

    scale: float
    std: float
    shift_px: tuple[float, float]
    n_lines: int
    rms_px: float


def fit_magnification(
    offsets: np.ndarray, rho: np.ndarray, normal: np.ndarray, counts: np.ndarray
) -> Magnification | None:
    """The least-squares fit δ_k = a ρ_k + s·ν_k of one plane's line offsets,
    weighted by the lines' profile counts, with 3.5-robust-σ rejection; None
    with fewer than 6 lines. σ(a) is the fit's standard error from the lines'
    residual scatter (a line's offset carries the errors of its whole stroke,
    which this scatter sees)."""
    ok = np.isfinite(offsets) & (counts > 0)
    if ok.sum() < 6:
        return None
    A = np.column_stack([rho, normal[:, 0], normal[:, 1]])
    w = np.sqrt(counts.astype(float))
    keep = ok.copy()
    for _ in range(4):
        Aw, yw = A[keep] * w[keep, None], offsets[keep] * w[keep]
        coef = np.linalg.lstsq(Aw, yw, rcond=None)[0]
        res = offsets - A @ coef
        mad = 1.4826 * float(np.median(np.abs(res[keep]))) + 1e-9
        new = ok & (np.abs(res) <= 3.5 * mad)
        if new.sum() < 6 or np.array_equal(new, keep):
            break
        keep = new
    Aw, yw = A[keep] * w[keep, None], offsets[keep] * w[keep]
    coef = np.linalg.lstsq(Aw, yw, rcond=None)[0]
    r = yw - Aw @ coef
    dof = int(keep.sum()) - 3
    s2 = float(r @ r) / max(dof, 1)
    cov = s2 * np.linalg.pinv(Aw.T @ Aw)
    rms = float(np.sqrt(np.mean((offsets[keep] - A[keep] @ coef) ** 2)))
    return Magnification(
        float(coef[0]),
        float(math.sqrt(max(cov[0, 0], 0.0))),
        (float(coef[1]), float(coef[2])),
        int(keep.sum()),
        rms,
    )
