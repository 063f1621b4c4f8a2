"""Steps 2-3 of the pipeline: an image -> fitted lines of the two families.

For the stroke grid (:func:`detect_grid_lines`) and, through
:mod:`.checkerboard`, for checkerboards alike: ridges are found on a reduced copy,
split into the two concurrent families (:mod:`.families`) and refined to sub-pixel
line fits (:mod:`.lines`). :func:`resplit_undistorted` re-splits the coarse lines
after undistortion (lines the lens bends), and :func:`centroid_corrected` moves a
stroke's ridge points onto the image of its centre line.

This module imports neither the pipeline nor :mod:`.checkerboard`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace

import numpy as np

from ..core import PatternNotFoundError
from .lines import RidgeLine

#: The Hough search runs on the reduced copy halved until its long side is at most
#: this (pixels): 1920x1080 at 960x540, 3840x2160 at 960x540.
SEARCH_MAX_PX = 1100

#: Lines to start from instead of searching the image, and each one's family
#: (-1 unknown) or None (:func:`prior_lines`).
_PRIOR_LINES: ContextVar[tuple[np.ndarray, np.ndarray | None] | None] = ContextVar(
    "focalgrid_prior_lines", default=None
)


@contextmanager
def prior_lines(lines, families=None) -> Iterator[None]:
    """Within the block, :func:`detect_lines` takes ``lines`` (ndarray (L, 2, 2),
    full-image pixels, e.g. the previous video frame's fitted segments) as its
    coarse lines: the reduced image's response, threshold and Hough search are
    skipped and only the refinement around these lines runs (the streaming mode
    of :mod:`.video`). With ``families`` (two arrays of indices into ``lines``)
    the split into families is only confirmed
    (:func:`.families.confirm_split`), and searched for when that fails.
    Outside the block detection is unchanged."""
    arr = np.asarray(lines, dtype=float).reshape(-1, 2, 2)
    lens = np.linalg.norm(arr[:, 1] - arr[:, 0], axis=-1)
    order = np.argsort(-lens, kind="stable")
    labels = None
    if families is not None:
        labels = np.full(len(arr), -1)
        for k, idx in enumerate(families):
            labels[np.asarray(idx, dtype=int)] = k
        labels = labels[order]
    token = _PRIOR_LINES.set((arr[order], labels))
    try:
        yield
    finally:
        _PRIOR_LINES.reset(token)


def _split(coarse: np.ndarray, labels, image_size, min_lines: int):
    """The families of the coarse lines: the prior split confirmed if there is
    one, else searched."""
    from . import families as fam_mod

    if labels is not None:
        split = fam_mod.confirm_split(
            coarse,
            (np.flatnonzero(labels == 0), np.flatnonzero(labels == 1)),
            image_size=image_size,
            min_lines=min_lines,
        )
        if split is not None:
            return split
    return fam_mod.split_families(coarse, image_size=image_size, min_lines=min_lines)


@dataclass(frozen=True)
class Detection:
    """Fitted lines of both families and the rejects.

    Attributes:
        families (tuple[list[RidgeLine], list[RidgeLine]]): the fitted lines of
            each family.
        rejected (ndarray (k, 2, 2)): segments found but not used (pixels).
        coarse (ndarray (n, 2, 2) | None): the coarse segments (edge methods only),
            for a second split after undistortion (:func:`resplit_undistorted`).
        split (FamilySplit | None): the first split of ``coarse``.
        refine (dict | None): the refinement settings to reuse for that split.
    """

    families: tuple[list[RidgeLine], list[RidgeLine]]
    rejected: np.ndarray
    # what a second split on undistorted coarse lines needs (edge methods only)
    coarse: np.ndarray | None = None
    split: object | None = None
    refine: dict | None = None


def detect_grid_lines(
    grey: np.ndarray,
    *,
    max_stroke_width_px: float = 10.0,
    min_length_px: float | None = None,
    min_lines: int = 3,
    recentre: bool = False,
) -> Detection:
    """Steps 2-3 for the stroke grid: fitted lines of both families and rejects.

    ``recentre``: see :func:`.lines.refine_lines` (for distorted, curved strokes).
    """
    from . import lines as ln

    def coarse_response(small, scale):
        return ln.stroke_response(
            small, max_stroke_width_px=max(3.0, max_stroke_width_px * scale)
        )

    return detect_lines(
        grey,
        coarse_response=coarse_response,
        # the strokes are the grey image's minima: sampled from it directly
        # (profiles negated) rather than from a whole inverted copy, 1 - grey
        fine_response=grey,
        fine_response_small=lambda small: small,
        fine_dark=True,
        max_half_window_px=max_stroke_width_px,
        min_length_px=min_length_px,
        min_lines=min_lines,
        recentre=recentre,
        settle=True,
    )


def detect_lines(
    grey: np.ndarray,
    *,
    coarse_response,
    fine_response: np.ndarray,
    fine_response_small=None,
    fine_dark: bool = False,
    max_half_window_px: float = 10.0,
    min_length_px: float | None = None,
    min_lines: int = 3,
    what: str = "straight strokes",
    crossing_margin_px: float = 0.0,
    recentre: bool = False,
    settle: bool = False,
) -> Detection:
    """Detect, split and refine lines given a ridge-like response.

    Args:
        grey (ndarray (H, W) float32): the image.
        coarse_response (callable): (reduced image, scale) -> ridge response.
        fine_response (ndarray (H, W) float32): full-resolution response whose
            profile centroids are the ridge points (dark "ink" for strokes).
        fine_response_small (callable | None): reduced image -> the same response,
            for a first, cheap centring pass on large frames.
        fine_dark (bool): the ridges are the fine response's minima, not its
            maxima (e.g. the grey image itself for dark strokes). Defaults to
            False.
        max_half_window_px (float): cap of the profile half-length.
        min_length_px (float | None): shortest line. Defaults to 4 % of the frame.
        min_lines (int): fewest lines per family.
        what (str): what the lines are, for the error message.
        crossing_margin_px (float): widen the masks around crossings by this.
        recentre (bool): re-sample each profile centred on its first centroid in
            the last pass (:func:`.lines.refine_lines`; for curved strokes).
        settle (bool): settle the lines first (:mod:`.settle`), so that the same
            image gives the same lines from any start (straight lines only:
            ignored with ``recentre``).
    """
    import cv2

    from . import lines as ln

    H, W = grey.shape
    if min_length_px is None:
        min_length_px = max(30.0, 0.04 * min(W, H))
    # detection on a reduced copy; sub-pixel fitting on the full image
    scale = 0.5 if max(W, H) > 1000 else 1.0
    small = grey
    if scale != 1.0:
        small = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    coarse, labels = _PRIOR_LINES.get() or (None, None)
    if coarse is None or len(coarse) == 0:
        labels = None
        # the search on a copy of at most ~SEARCH_MAX_PX (3840x2160: 960x540); the
        # centring pass below stays on the 0.5 copy
        tiny, s_det = small, scale
        while max(tiny.shape) > SEARCH_MAX_PX:
            tiny = cv2.resize(tiny, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
            s_det *= 0.5
        resp = coarse_response(tiny, s_det)
        thr = ln.stroke_threshold(resp)
        coarse = ln.coarse_lines(
            resp, thr, min_length_px=min_length_px, work_scale=1.0, response_scale=s_det
        )
    if len(coarse) == 0:
        raise PatternNotFoundError(f"no {what} found in the image")
    split = _split(coarse, labels, (W, H), min_lines)
    used = np.concatenate(split.families)
    if settle and not recentre:
        fitted, width0, half = _settled_refinement(
            fine_response,
            fine_response
            if fine_response_small is None
            else fine_response_small(small),
            1.0 if fine_response_small is None else scale,
            coarse,
            split,
            dark=fine_dark,
            margin_px=crossing_margin_px,
            max_half_window_px=max_half_window_px,
        )
    else:
        fitted, width0, half = _refinement(
            fine_response,
            None if fine_response_small is None else fine_response_small(small),
            scale,
            coarse,
            split,
            dark=fine_dark,
            margin_px=crossing_margin_px,
            max_half_window_px=max_half_window_px,
            recentre=recentre,
        )
    by_index = dict(zip(used.tolist(), fitted, strict=True))
    fams = []
    rejected = [coarse[i] for i in split.rejected]
    for idx in split.families:
        lines = [by_index[i] for i in idx if by_index[i] is not None]
        rejected += [coarse[i] for i in idx if by_index[i] is None]
        if lines:
            width = float(np.median([x.width_px for x in lines]))
            keep = ln.drop_duplicates(lines, distance_px=max(2.0, 0.75 * width))
            lines = [lines[k] for k in keep]
        fams.append(lines)
    refine_kw = {
        "response": fine_response,
        "dark": fine_dark,
        "half_window_px": half,
        "stroke_width_px": width0 + crossing_margin_px,
        "min_lines": min_lines,
        "image_size": (W, H),
    }
    return Detection(
        (fams[0], fams[1]),
        np.array(rejected).reshape(-1, 2, 2),
        coarse=coarse,
        split=split,
        refine=refine_kw,
    )


def _refinement(
    fine,
    fine_small,
    scale,
    coarse,
    split,
    *,
    dark,
    margin_px,
    max_half_window_px,
    recentre,
):
    """The lines refined from the coarse candidates: on large frames a cheap
    centring pass on the reduced copy first, then the image (each decision taken
    against the start). Returns (fitted, stroke width, half window)."""
    from . import lines as ln

    width0 = _stroke_width_guess(fine, coarse[split.families[0]], dark=dark)
    half = int(min(max(3, math.ceil(width0 / 2 + 3)), max_half_window_px))
    start = coarse[np.concatenate(split.families)]
    passes = 2
    if scale != 1.0 and fine_small is not None:
        # centre the lines on the reduced image first (cheap), then one full pass
        pre = ln.refine_lines(
            fine_small,
            (start + 0.5) * scale - 0.5,
            half_window_px=max(3, math.ceil(width0 * scale / 2 + 2)),
            crossing_lines=(coarse + 0.5) * scale - 0.5,
            stroke_width_px=(width0 + margin_px) * scale,
            passes=1,
            step_px=4.0,
            dark=dark,
        )
        start = np.array(
            [
                start[k] if p is None else (p.extent + 0.5) / scale - 0.5
                for k, p in enumerate(pre)
            ]
        )
        passes = 1
    fitted = ln.refine_lines(
        fine,
        start,
        half_window_px=half,
        crossing_lines=coarse,
        stroke_width_px=width0 + margin_px,
        passes=passes,
        recentre=recentre,
        dark=dark,
    )
    return fitted, width0, half


def _settled_refinement(
    fine, fine_small, scale, coarse, split, *, dark, margin_px, max_half_window_px
):
    """The lines settled (:func:`.settle.settle_lines`, on the reduced copy of a
    large frame), then refined once from there, every decision taken against the
    settled lines alone: one line per stroke (candidates that settled onto the
    same stroke are one), the stroke width and window measured on them, the
    crossings masked by them (not by the rejected candidates, which a video's next
    frame does not search for: a stray line across a stroke is left to the
    robust fits). Returns (fitted, stroke width, half window)."""
    from . import lines as ln
    from .fixed_point import distinct_lines, settle_lines

    start = coarse[np.concatenate(split.families)]
    width0 = _stroke_width_guess(fine, coarse[split.families[0]], dark=dark)
    settled, ok, _ = settle_lines(
        fine_small,
        (start + 0.5) * scale - 0.5,
        half_window_px=max(3, math.ceil(width0 * scale / 2 + 2)),
        stroke_width_px=(width0 + margin_px) * scale,
        dark=dark,
    )
    settled = (settled + 0.5) / scale - 0.5
    # one per stroke; every candidate maps to its stroke's line
    rep = distinct_lines(settled, ok)
    uniq = np.unique(rep[rep >= 0])
    lines = settled[uniq]
    if len(lines) == 0:
        return [None] * len(start), width0, max(3, math.ceil(width0 / 2 + 3))
    # measured on the settled lines of both families, in no particular order
    width0 = _stroke_width_guess(fine, lines, dark=dark, every=True)
    half = int(min(max(3, math.ceil(width0 / 2 + 3)), max_half_window_px))
    # the settled ends sit on the profiles' lattice: searching an odd number of
    # pixels beyond them keeps the search's ends between two profiles, so that a
    # rounding does not decide whether the last one is sampled
    fitted_u = ln.refine_lines(
        fine,
        lines,
        half_window_px=half,
        stroke_width_px=width0 + margin_px,
        passes=1,
        dark=dark,
        extend_px=21.0,
    )
    where = {int(u): k for k, u in enumerate(uniq)}
    fitted = [None if r < 0 else fitted_u[where[int(r)]] for r in rep]
    # a stroke counts once: its other candidates are dropped
    first = {}
    for k, r in enumerate(rep):
        if r >= 0 and first.setdefault(int(r), k) != k:
            fitted[k] = None
    return fitted, width0, half


def resplit_undistorted(
    det: Detection, undistort: Callable[[np.ndarray], np.ndarray]
) -> Detection | None:
    """Coarse lines the first split rejected because the lens bends them: split the
    *undistorted* coarse segments again and refine the newly accepted ones (in the
    image, profiles re-centred on the curved strokes). None if nothing is gained.

    Args:
        det (Detection): the first detection (with its coarse lines).
        undistort (callable): (N, 2) image points -> (N, 2) undistorted points.
    """
    from . import families as fam_mod
    from . import lines as ln

    if det.coarse is None or det.split is None or len(det.split.rejected) == 0:
        return None
    coarse = det.coarse
    und = undistort(coarse.reshape(-1, 2)).reshape(-1, 2, 2)
    ok = np.all(np.isfinite(und), axis=(1, 2))
    idx = np.flatnonzero(ok)
    try:
        split2 = fam_mod.split_families(
            und[idx],
            image_size=det.refine["image_size"],
            min_lines=det.refine["min_lines"],
        )
    except PatternNotFoundError:
        return None
    old = [set(np.asarray(f).tolist()) for f in det.split.families]
    new_fams = [set(idx[np.asarray(f)].tolist()) for f in split2.families]
    # match the new families to the old ones by overlap
    same = len(old[0] & new_fams[0]) + len(old[1] & new_fams[1])
    swap = len(old[0] & new_fams[1]) + len(old[1] & new_fams[0])
    if swap > same:
        new_fams = new_fams[::-1]
    used = old[0] | old[1]
    added = [sorted(nf - used) for nf in new_fams]
    if not any(added):
        return None
    todo = np.array(added[0] + added[1], dtype=int)
    fitted = ln.refine_lines(
        det.refine["response"],
        coarse[todo],
        dark=det.refine["dark"],
        half_window_px=det.refine["half_window_px"],
        crossing_lines=coarse,
        stroke_width_px=det.refine["stroke_width_px"],
        passes=2,
        recentre=True,
    )
    fams = [list(det.families[0]), list(det.families[1])]
    gained = False
    for k, line in enumerate(fitted):
        fam = 0 if k < len(added[0]) else 1
        if line is not None:
            fams[fam].append(line)
            gained = True
    if not gained:
        return None
    for k in range(2):
        width = float(np.median([x.width_px for x in fams[k]]))
        keep = ln.drop_duplicates(fams[k], distance_px=max(2.0, 0.75 * width))
        fams[k] = [fams[k][j] for j in keep]
    accepted = set(todo.tolist()) | used
    rejected = np.array(
        [coarse[i] for i in range(len(coarse)) if i not in accepted]
    ).reshape(-1, 2, 2)
    return replace(det, families=(fams[0], fams[1]), rejected=rejected)


def _stroke_width_guess(ink, segs, *, dark: bool = False, every: bool = False) -> float:
    """Median equivalent width (area / peak) of profiles across a few lines
    (of the ridges of ``ink``, or of its troughs if ``dark``); ``every``: across
    all of ``segs``, not the first 8 (a median that does not depend on their
    order)."""
    import cv2

    h = 10
    offs = np.arange(-h, h + 1, dtype=np.float32)
    segs = np.asarray(segs, dtype=float).reshape(-1, 2, 2)
    if not every:
        segs = segs[:8]
    a, b = segs[:, 0], segs[:, 1]
    d = b - a
    t = d / (np.linalg.norm(d, axis=1) + 1e-12)[:, None]
    nu = np.stack([-t[:, 1], t[:, 0]], axis=1)
    s = np.linspace(0.2, 0.8, 25)
    base = a[:, None, :] + s[None, :, None] * d[:, None, :]  # (L, 25, 2)
    xy = base[:, :, None, :] + offs[None, None, :, None] * nu[:, None, None, :]
    xy = xy.reshape(-1, 2 * h + 1, 2)
    prof = cv2.remap(
        ink,
        np.ascontiguousarray(xy[..., 0], dtype=np.float32),
        np.ascontiguousarray(xy[..., 1], dtype=np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    if dark:
        prof = -prof
    lvl = np.minimum(prof[:, :3].mean(axis=1), prof[:, -3:].mean(axis=1))
    prof = np.clip(prof - lvl[:, None], 0, None)
    pk = prof.max(axis=1)
    good = pk > 0.5 * np.median(pk) + 1e-6
    if not good.any():
        return 4.0
    w = np.sum(prof[good], axis=1) / pk[good]
    return float(np.clip(np.median(w), 1.5, 20.0))


def perpendicular_vanishing_points(m1, m2, f: float, pp) -> list[np.ndarray]:
    """Per family, the vanishing point (homogeneous pixels) of the plate
    direction perpendicular to it, from the N-vectors m1, m2 (defined with f)."""
    cx, cy = pp
    m1 = np.asarray(m1, dtype=float)
    m2 = np.asarray(m2, dtype=float)
    normal = np.cross(m1, m2)
    out = []
    for m in (m1, m2):
        d = np.cross(normal, m)
        out.append(np.array([f * d[0] + cx * d[2], f * d[1] + cy * d[2], d[2]]))
    return out


def centre_line_points(line: RidgeLine, perpendicular_vp: np.ndarray) -> np.ndarray:
    """A stroke's ridge points moved from the midpoints of its image onto the image
    of its centre line.

    A centroid of a stroke's profile (blurred or not) finds the midpoint between
    the images of its two edges, which is not the image of its centre line: the
    perspective shifts it by ~w^2 / (4 D), 0.001-0.01 px for 4 px strokes, every
    line of a family about the same way, which biases f by a few sigma on clean
    renders. In the plate the centre line c and the line c_perp through the
    edges' meeting point A (the apex of a tapered stroke, or at infinity along
    it) perpendicular to it are harmonic conjugates with respect to the two
    edges; projection keeps that. So on the normal through a ridge point, with
    the edges at -+ w / 2 and c_perp at distance t, the centre line is at
    w^2 / (4 t). In the image A is where the measured width w(s) would reach 0
    and c_perp joins it to the vanishing point of the plate direction
    perpendicular to the family (exact for straight-edged strokes: to 1e-7 px on
    the design's own geometry).

    Args:
        line (RidgeLine): a stroke's fit (``width_px``, ``width_slope``).
        perpendicular_vp (ndarray (3,)): homogeneous pixel vanishing point of the
            perpendicular plate direction
            (:func:`perpendicular_vanishing_points`).

    Returns:
        ndarray (n, 2): the moved points (the line's own where the construction
        degenerates).
    """
    p = np.asarray(line.points, dtype=float)
    if len(p) == 0:
        return p
    mid = np.asarray(line.midpoint, dtype=float)
    dirn = np.asarray(line.direction, dtype=float)
    nrm = line.normal
    w0, slope = float(line.width_px), float(line.width_slope)
    apex = np.append(slope * mid - w0 * dirn, slope)  # mid - (w0 / slope) dirn
    c_perp = np.cross(apex, np.asarray(perpendicular_vp, dtype=float))
    if not np.all(np.isfinite(c_perp)):
        return p
    w = w0 + slope * ((p - mid) @ dirn)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(p @ c_perp[:2] + c_perp[2]) / float(nrm @ c_perp[:2])
        shift = w * w / (4.0 * t)
    shift = np.where(np.isfinite(shift), shift, 0.0)
    return p + shift[:, None] * nrm


def centroid_corrected(
    lines: list[RidgeLine], perpendicular_vp: np.ndarray
) -> list[RidgeLine]:
    """One family's lines refitted (vectorised) to :func:`centre_line_points`;
    the stored points stay the image's, a line that cannot be refitted stays."""
    from .lines import refit_lines_flat

    if not lines:
        return []
    x, y, p = _centre_line_xy(lines, perpendicular_vp)
    refits = refit_lines_flat(lines, x, y, p)
    return [r if r is not None else ln for r, ln in zip(refits, lines, strict=True)]


def _centre_line_points_many(
    lines: list[RidgeLine], perpendicular_vp: np.ndarray
) -> list[np.ndarray]:
    """:func:`centre_line_points` for all of a family's lines in one pass: the same
    arithmetic per point (the 2-vector products written out), bit for bit the
    same points, without the per-line array overhead."""
    if not lines:
        return []
    x, y, _ = _centre_line_xy(lines, perpendicular_vp)
    n_i = [len(ln.points) for ln in lines]
    return np.split(np.stack([x, y], axis=1), np.cumsum(n_i)[:-1])


def _centre_line_xy(lines, perpendicular_vp):
    """The moved points of :func:`_centre_line_points_many`, all lines' one
    after another: x and y (float64 (N,)), and the lines' points (N, 2)."""
    L = len(lines)
    vp = np.asarray(perpendicular_vp, dtype=float)
    pts = [np.asarray(ln.points, dtype=float).reshape(-1, 2) for ln in lines]
    n_i = np.array([len(p) for p in pts])
    mid = np.array([ln.midpoint for ln in lines], dtype=float).reshape(L, 2)
    dirn = np.array([ln.direction for ln in lines], dtype=float).reshape(L, 2)
    w0 = np.array([float(ln.width_px) for ln in lines])
    slope = np.array([float(ln.width_slope) for ln in lines])
    nrm = np.stack([-dirn[:, 1], dirn[:, 0]], axis=1)
    # apex = mid - (w0 / slope) dirn, homogeneous
    apex = np.stack(
        [
            slope * mid[:, 0] - w0 * dirn[:, 0],
            slope * mid[:, 1] - w0 * dirn[:, 1],
            slope,
        ],
        axis=1,
    )
    c_perp = np.cross(apex, vp)
    ok = np.all(np.isfinite(c_perp), axis=1)
    den = nrm[:, 0] * c_perp[:, 0] + nrm[:, 1] * c_perp[:, 1]
    p = np.concatenate(pts)
    px, py = p[:, 0], p[:, 1]

    def per_point(v):
        return np.repeat(v, n_i)

    w = per_point(w0) + per_point(slope) * (
        (px - per_point(mid[:, 0])) * per_point(dirn[:, 0])
        + (py - per_point(mid[:, 1])) * per_point(dirn[:, 1])
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(
            px * per_point(c_perp[:, 0])
            + py * per_point(c_perp[:, 1])
            + per_point(c_perp[:, 2])
        ) / per_point(den)
        shift = w * w / (4.0 * t)
    shift = np.where(np.isfinite(shift) & per_point(ok), shift, 0.0)
    return px + shift * per_point(nrm[:, 0]), py + shift * per_point(nrm[:, 1]), p
