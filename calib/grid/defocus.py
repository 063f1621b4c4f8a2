"""Defocus that varies across the plate: the ridge shift it causes, measured on the
image and removed (issue 14; not in the paper).

A ray tracer (or a real lens) images a plane point y seen from aperture point a
(unit disc) at q = y + R(y) a, with R the signed blur radius, affine in the pixel
coordinates for a plane. Averaged over the aperture, a stroke's ink is spread over
±R, but the map's Jacobian weights the spread by 1 + (a·ν)(ν·∇R): the profile is
lopsided towards the more blurred side, and its centroid sits at R (ν·∇R) / 4 =
½ ν·∇σ² off the stroke, where σ² = R² / 4 is the blur's variance across the
stroke (the second moment of the aperture, so for any round aperture). Along a
line R is linear, so the fitted lines are rotated about the point where they
cross the focus, by (t·∇R)(ν·∇R) / 4: 0.15-0.2 mrad at f/2.8 on the default
design, which biases f low by about 1.5 σ. The same holds for the linear light
only; in sRGB-encoded grey levels the profile's nonlinearity changes both the
shift and the measured variance.

:func:`blur_field` measures σ² of the strokes' profiles between crossings and fits
a quadratic in x, y (σ² = (r0 + g·y)² / 4 + the sharp stroke's own variance);
:func:`defocus_corrected` moves each ridge point by −½ ν·∇σ² and refits.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import srgb_to_linear
from .lines import RidgeLine, refit_lines
from .profiles import crossing_midpoints, profile_variances

#: Profiles whose blur shifts the ridge by less than this (px) everywhere are
#: left alone (sharp images stay bit for bit as they were).
MIN_SHIFT_PX = 0.005

#: The screen before the full measurement (:func:`blur_varies`): about this many
#: lines of each family, this many profiles per line, samples per px across, and
#: the F test's false-alarm rate (looser than :func:`blur_field`'s 1e-3, which
#: still decides).
SCREEN_LINES = 12
SCREEN_PER_LINE = 3
SCREEN_PER_PX = 1.0
SCREEN_TAIL = 1e-2

#: The profile half-window (px) of the refit on the linear image, where the
#: strokes are far enough apart (a narrower one shifts the ridge of a stroke
#: blurred in linear light: +0.05 px of f at f/11 with the detection's 6 px).
REFINE_HALF_WINDOW_PX = 8


@dataclass(frozen=True)
class BlurField:
    """σ²(x, y) of the strokes' profiles across them (px²), a quadratic
    c0 + c1 u + c2 v + c3 u² + c4 u v + c5 v² in u = (x − x0) / s, v = (y − y0) / s.

    Attributes:
        coef (ndarray (6,)): c0..c5.
        origin (ndarray (2,)): x0, y0 (px).
        scale (float): s (px).
        n_samples (int): profiles the fit used.
    """

    coef: np.ndarray
    origin: np.ndarray
    scale: float
    n_samples: int

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """∇σ² (px² per px) at ``points`` (n, 2)."""
        c = self.coef
        u, v = ((np.asarray(points, float) - self.origin) / self.scale).T
        gx = c[1] + 2 * c[3] * u + c[4] * v
        gy = c[2] + c[4] * u + 2 * c[5] * v
        return np.stack([gx, gy], axis=1) / self.scale

    def shift(self, line: RidgeLine) -> np.ndarray:
        """The defocus shift ½ ν·∇σ² (px, along the line's normal) of each of its
        ridge points."""
        return 0.5 * self.gradient(line.points) @ line.normal


def _design_rows(pts: np.ndarray, origin: np.ndarray, scale: float) -> np.ndarray:
    u, v = ((pts - origin) / scale).T
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)


def profile_samples(
    image: np.ndarray,
    families,
    *,
    per_line: int = 16,
    every_line: int = 1,
    per_px: float = 2.0,
    srgb: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Second moments of the strokes' profiles at midpoints between crossings
    (:func:`.profiles.profile_variances`, window ±0.45 of the crossings' spacing).

    Args:
        image (ndarray (H, W)): the grey image (linear light).
        families (pair of list[RidgeLine]): the fitted lines.
        per_line (int): at most about this many profiles per line. Defaults to 16.
        every_line (int): measure every this many lines of each family (the
            crossings are those with all the other family's lines). Defaults to 1.
        per_px (float): samples per px across the stroke. Defaults to 2.
        srgb (bool): ``image`` is sRGB-encoded: the samples are decoded to
            linear light. Defaults to False.

    Returns:
        tuple: points (n, 2) px and their profile variance σ² (n,) px²; profiles
        whose ink is not contained in their window are left out.
    """

    cen, dirs, half = [], [], []
    for k in (0, 1):
        lines = families[k][::every_line]
        rows, t0, t1 = crossing_midpoints(lines, families[1 - k], per_line)
        wide = 0.45 * (t1 - t0) >= 4
        rows, t0, t1 = rows[wide], t0[wide], t1[wide]
        d = np.array([ln.direction for ln in lines]).reshape(-1, 2)[rows]
        a = np.array([ln.extent[0] for ln in lines]).reshape(-1, 2)[rows]
        cen.append(a + 0.5 * (t0 + t1)[:, None] * d)
        dirs.append(d)
        half.append(0.45 * (t1 - t0))
    cen, half = np.concatenate(cen), np.concatenate(half)
    if not len(cen):
        return np.zeros((0, 2)), np.zeros(0)
    var = profile_variances(
        image,
        cen,
        np.concatenate(dirs),
        half,
        per_px=per_px,
        step_along_px=1.0,
        srgb=srgb,
    )
    # the ink's support (about 2.5 sigma each side) inside 0.8 of the window
    ok = np.isfinite(var) & (var > 0) & (var < (0.32 * half) ** 2)
    return cen[ok], var[ok]


def blur_field(
    image: np.ndarray,
    families,
    *,
    srgb: bool = False,
    rounds: int = 4,
    tail: float = 1e-3,
    **sampling,
) -> BlurField | None:
    """The quadratic σ²(x, y) of the strokes' profiles (robust least squares), or
    None when fewer than 12 profiles could be measured or when it does not vary
    significantly (F test of the five varying terms against a constant at the
    false-alarm rate ``tail``: a sharp image's noise makes no field).

    Args:
        image (ndarray (H, W)): the grey image in linear light, or sRGB-encoded
            with ``srgb``.
        families (pair of list[RidgeLine]): the fitted lines.
        srgb (bool): decode the samples from sRGB. Defaults to False.
        rounds (int): rejection rounds (3.5 robust sigmas). Defaults to 4.
        tail (float): the F test's false-alarm rate. Defaults to 1e-3.
        **sampling: the profiles measured (``per_line``, ``every_line``,
            ``per_px`` of :func:`profile_samples`; its defaults: all lines).
    """
    pts, var = profile_samples(image, families, srgb=srgb, **sampling)
    return fit_blur_field(pts, var, rounds=rounds, tail=tail)


def fit_blur_field(
    pts: np.ndarray, var: np.ndarray, *, rounds: int = 4, tail: float = 1e-3
) -> BlurField | None:
    """:func:`blur_field`'s fit and F test on measured profiles: points (n, 2) px
    and their σ² (n,) px²."""
    from scipy.special import fdtri

    if len(var) < 12:
        return None
    origin = pts.mean(axis=0)
    scale = float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 1.0))
    A = _design_rows(pts, origin, scale)
    keep = np.ones(len(var), dtype=bool)
    coef = np.zeros(6)
    for _ in range(rounds):
        coef = np.linalg.lstsq(A[keep], var[keep], rcond=None)[0]
        r = var - A @ coef
        mad = 1.4826 * float(np.median(np.abs(r[keep]))) + 1e-9
        new = np.abs(r) <= 3.5 * mad
        if new.sum() < 12 or np.array_equal(new, keep):
            break
        keep = new
    n = int(keep.sum())
    rss1 = float(np.sum((var[keep] - A[keep] @ coef) ** 2))
    rss0 = float(np.sum((var[keep] - var[keep].mean()) ** 2))
    F = ((rss0 - rss1) / 5) / max(rss1 / (n - 6), 1e-300)
    if F < fdtri(5, n - 6, 1 - tail):  # scipy.stats.f.isf, without its overhead
        return None
    return BlurField(coef, origin, scale, n)


def blur_varies(grey: np.ndarray, families, *, srgb: bool = True) -> bool:
    """The cheap screen of :func:`correct_detection`: does σ² vary across the
    plate on a subsample of the profiles (:data:`SCREEN_LINES` lines per family,
    :data:`SCREEN_PER_LINE` profiles each, :data:`SCREEN_PER_PX` sample per px:
    about 70 profiles instead of 750 at 1920×1080),
    by the F test of :func:`blur_field` at the looser :data:`SCREEN_TAIL`? When it
    does not, the full measurement is skipped; when it does, the full one decides
    as before (so its false-alarm rate stays 1e-3 and sharp images keep their
    result bit for bit either way)."""
    step = max(1, -(-max(len(f) for f in families) // SCREEN_LINES))
    field = blur_field(
        grey,
        families,
        srgb=srgb,
        tail=SCREEN_TAIL,
        per_line=SCREEN_PER_LINE,
        every_line=step,
        per_px=SCREEN_PER_PX,
    )
    return field is not None


def defocus_corrected(families, field: BlurField) -> tuple[list, list]:
    """Both families' lines with their ridge points moved by −½ ν·∇σ²
    (:meth:`BlurField.shift`) and refitted: the moved points become the lines'
    points, so that later refits (the stroke-centre correction) keep the move."""
    out = []
    for fam in families:
        moved = [
            replace(ln, points=ln.points - field.shift(ln)[:, None] * ln.normal)
            for ln in fam
        ]
        refits = refit_lines(moved, [ln.points for ln in moved])
        out.append(
            [r if r is not None else ln for r, ln in zip(refits, moved, strict=True)]
        )
    return out[0], out[1]


def max_shift_px(families, field: BlurField) -> float:
    """The largest defocus shift over the lines' ridge points (px)."""
    s = [
        np.abs(field.shift(ln)).max()
        for fam in families
        for ln in fam
        if len(ln.points)
    ]
    return float(max(s, default=0.0))


def srgb_decoded(grey: np.ndarray) -> np.ndarray:
    """Grey levels in [0, 1], sRGB-encoded (8-bit photos and renders), to linear
    light."""

    return srgb_to_linear(np.asarray(grey, np.float32) * 255.0)


def _refine_window(families, detected: int) -> int:
    """:data:`REFINE_HALF_WINDOW_PX`, kept 2 px inside half the spacing to the
    nearest stroke of the same family (a 31-line grid: the detection's window)."""
    gaps = [
        min(abs(b.normal @ (a.midpoint - b.midpoint)) for b in fam if b is not a)
        for fam in families
        if len(fam) > 1
        for a in fam
    ]
    room = int(np.percentile(gaps, 10) / 2 - 2) if gaps else detected
    return max(detected, min(REFINE_HALF_WINDOW_PX, room))


def _keep_width(new: RidgeLine | None, old: RidgeLine) -> RidgeLine:
    """The line refined on the linear image with the width measured on the
    encoded one: a blurred profile's equivalent width (area / peak) grows with the
    blur in linear light, and the stroke-centre correction needs the stroke's
    edges (:func:`.detection.centre_line_points`)."""
    if new is None:
        return old
    return replace(new, width_px=old.width_px, width_slope=old.width_slope)


def correct_detection(
    grey: np.ndarray,
    det,
    *,
    half_window_px: int | None = None,
    undo_sharpening: bool = True,
):
    """The grid's lines with the defocus shift removed, or ``det`` itself when the
    measured shift stays under :data:`MIN_SHIFT_PX` (a sharp image), or when the
    screen (:func:`blur_varies`) finds no blur varying at all, which on a sharp
    image costs about 2 ms instead of the full measurement's 20 (1920×1080) to
    50 (3840×2160; benchmarks/defocus_speed.md).

    The blur field is measured in linear light (:func:`srgb_decoded`); where it
    matters the lines are refined again on the linear image (the shift
    ½ ν·∇σ² holds for light, not for encoded grey levels), with a profile window
    of ``half_window_px`` (default: :func:`_refine_window`), and then
    corrected (:func:`defocus_corrected`).

    A camera's unsharp mask (``undo_sharpening``) is looked for on the strokes
    of an image that is to be corrected (:func:`.unsharp.estimate_unsharp`) and,
    when found, undone before the measurement and the refit
    (:func:`.unsharp.undo_unsharp`): its negative lobes move the clipped
    centroid by an amount the σ² field does not predict. An image without one
    is corrected exactly as before.

    Args:
        grey (ndarray (H, W) float32): the image as loaded (sRGB-encoded, [0, 1]).
        det (Detection): the detection of :func:`.detection.detect_grid_lines`.
        undo_sharpening (bool): look for an unsharp mask and undo it. Defaults
            to True.

    Returns:
        Detection: with corrected families (``rejected`` and the rest kept; with
        an unsharp mask undone, ``refine["unsharp_mask"]`` says which).
    """
    from . import lines as ln

    if not blur_varies(grey, det.families):
        return det
    field = blur_field(grey, det.families, srgb=True)
    if field is None or max_shift_px(det.families, field) < MIN_SHIFT_PX:
        return det
    mask = None
    if undo_sharpening:
        from .unsharp import estimate_unsharp, undo_unsharp

        mask = estimate_unsharp(grey, det.families)
        if mask is not None:
            grey = undo_unsharp(grey, mask)
            field = blur_field(grey, det.families, srgb=True) or field
    linear = srgb_decoded(grey)
    fams = list(det.families)
    sizes = [len(f) for f in fams]
    start = np.array([line.extent for fam in fams for line in fam])
    r = det.refine or {}
    # the detection's window: a wider one reaches the next stroke of a dense grid
    h = half_window_px or _refine_window(fams, int(r.get("half_window_px", 6)))
    fitted = ln.refine_lines(
        linear,
        start,
        half_window_px=h,
        # crossings masked by the fitted lines themselves, not by the search's
        # candidates (which a streamed video frame does not have)
        stroke_width_px=float(r.get("stroke_width_px", 4.0)),
        passes=1,
        dark=True,
    )
    refined = [
        [
            _keep_width(new, old)
            for new, old in zip(fitted[: sizes[0]], fams[0], strict=True)
        ],
        [
            _keep_width(new, old)
            for new, old in zip(fitted[sizes[0] :], fams[1], strict=True)
        ],
    ]
    field = blur_field(linear, refined) or field
    out = replace(det, families=defocus_corrected(refined, field))
    if mask is not None:
        out = replace(out, refine={**r, "unsharp_mask": mask.to_dict()})
    return out
