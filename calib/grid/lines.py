"""Stroke detection and sub-pixel line fitting.

1. :func:`stroke_response`: dark strokes on a bright plate are enhanced by a grey
   black-hat (morphological closing minus the image), which ignores large dark
   areas (background, shadows) and step edges (the plate border).
2. :func:`coarse_lines`: the thresholded response is searched with the
   probabilistic Hough transform; its many short pieces are merged into whole
   lines.
3. :func:`refine_lines`: for each line, profiles of the response are sampled
   perpendicular to it every ``step`` pixels (one bilinear affine warp per line,
   a few lines at a time into one buffer); the grey-level weighted centroid of
   each profile is a ridge point. Profiles near crossings with other lines are
   masked, the stroke's ends trimmed, and a total least-squares line is fitted
   with robust rejection; the window is re-centred on the fitted line and the
   whole repeated.

Every fitted line keeps its ridge points, so that a lens distortion model can be
applied to them and the line refitted (:meth:`RidgeLine.refit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core import PatternNotFoundError
from .sampling import (
    Runs,
    crossings,
    inside_samples,
    lattice,
    profile_centroids,
    remap_response,
    strip_centroids,
)


@dataclass(frozen=True)
class RidgeLine:
    """A line fitted to the ridge points of one stroke.

    Attributes:
        midpoint (ndarray (2,)): centroid of the used ridge points (pixels).
        direction (ndarray (2,)): unit direction.
        length (float): effective length w = (12 sum (s - s_bar)^2 / rho)^(1/3) of
            the used points, which equals the extent for evenly spread points.
        extent (ndarray (2, 2)): end points of the used part (pixels).
        points (ndarray (n, 2)): the used ridge points (pixels, distorted image).
        index (ndarray (n,) of int): their sample numbers along the line (for
            residual autocorrelation).
        residuals (ndarray (n,)): signed normal residuals from the fitted line.
        width_px (float): mean equivalent stroke width of the profiles (at the
            midpoint).
        density (float): rho, ridge points per pixel of length (1 / step).
        robust (bool): whether :meth:`refit` may reject points as outliers (False
            for a checkerboard's corner rows, where every point is a corner).
        width_slope (float): change of the equivalent width per pixel along
            ``direction`` (least squares over the profiles; 0 for corner rows).
    """

    midpoint: np.ndarray
    direction: np.ndarray
    length: float
    extent: np.ndarray
    points: np.ndarray
    index: np.ndarray
    residuals: np.ndarray
    width_px: float
    density: float
    robust: bool = True
    width_slope: float = 0.0

    @property
    def normal(self) -> np.ndarray:
        """Unit normal (2,)."""
        return np.array([-self.direction[1], self.direction[0]])

    def refit(self, points: np.ndarray) -> RidgeLine:
        """The same line refitted to transformed ridge points (e.g. undistorted);
        the stored points stay the image's."""
        points = np.asarray(points, dtype=float)
        finite = np.all(np.isfinite(points), axis=1)
        fit = fit_points(
            points[finite],
            self.index[finite],
            self.density,
            robust=self.robust,
            min_points=5 if self.robust else 2,
        )
        if fit is None:
            return self
        fit.pop("_pts")
        keep = fit.pop("_keep")
        index = fit.pop("_index")
        return replace(self, **fit, points=self.points[finite][keep], index=index)


def stroke_response(
    grey: np.ndarray, *, max_stroke_width_px: float = 10.0
) -> np.ndarray:
    """Black-hat response of dark strokes (float32, >= 0).

    Args:
        grey (ndarray (H, W) float32): image in [0, 1].
        max_stroke_width_px (float): strokes up to this wide respond fully.
            Defaults to 10.

    Returns:
        ndarray (H, W) float32.
    """
    import cv2

    k = 2 * math.ceil(max_stroke_width_px / 2) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    return cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, kernel)


def stroke_threshold(response: np.ndarray) -> float:
    """Response level of a stroke: Otsu on the response's 8-bit version, floored
    against noise (4 robust sigmas) and at 15 % of the strongest strokes.

    Args:
        response (ndarray (H, W) float32): :func:`stroke_response`.

    Returns:
        float: the threshold (response units).

    Raises:
        PatternNotFoundError: if nothing responds.
    """
    import cv2

    sub = response[::3, ::3]
    top = float(np.percentile(sub, 99.5))
    if not np.isfinite(top) or top <= 1e-4:
        raise PatternNotFoundError("no dark strokes found in the image")
    r8 = np.multiply(response, 255.0 / top)
    np.clip(r8, 0, 255, out=r8)
    t, _ = cv2.threshold(
        r8.astype(np.uint8), 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU
    )
    noise = 1.4826 * float(np.median(np.abs(sub - np.median(sub))))
    return max(t * top / 255.0, 4.0 * noise, 0.15 * top)


def stroke_mask(response: np.ndarray) -> tuple[np.ndarray, float]:
    """Threshold the response (:func:`stroke_threshold`).

    Returns:
        tuple: (uint8 mask 0/255, threshold in response units).
    """
    thr = stroke_threshold(response)
    mask = (response > thr).astype(np.uint8) * 255
    return mask, thr


def ridge_mask(response: np.ndarray, threshold: float) -> np.ndarray:
    """Thin ridge of the response: pixels above ``threshold`` that are maximal
    across the stroke horizontally or vertically (uint8 0/255)."""
    import cv2

    # r >= dh or r >= dv  <=>  r >= min(dh, dv)
    lower = cv2.dilate(response, np.ones((1, 3), np.uint8))
    np.minimum(lower, cv2.dilate(response, np.ones((3, 1), np.uint8)), out=lower)
    ridge = np.greater_equal(response, lower)
    ridge &= response > threshold
    out = ridge.view(np.uint8)
    out *= 255
    return out


def coarse_lines(
    response: np.ndarray,
    threshold: float,
    *,
    min_length_px: float,
    merge_distance_px: float = 2.0,
    merge_angle_deg: float = 2.0,
    work_scale: float | None = None,
    response_scale: float = 1.0,
) -> np.ndarray:
    """Whole lines from the stroke response.

    The response is reduced to ``work_scale`` (0.5 for frames over 1000 px), thinned
    to its ridge and searched with the probabilistic Hough transform; the pieces are
    merged into whole lines.

    Args:
        response (ndarray (H, W) float32): :func:`stroke_response`.
        threshold (float): response level of a stroke (:func:`stroke_mask`).
        min_length_px (float): shortest line kept (full-resolution pixels).
        merge_distance_px (float): pieces whose ends lie this close to a line are
            merged into it (working pixels). Defaults to 2.
        merge_angle_deg (float): and whose direction differs by at most this.
            Defaults to 2.
        work_scale (float | None): working scale. Defaults to 0.5 above 1000 px.
        response_scale (float): scale of ``response`` relative to the full image
            (the returned lines are in full-image pixels). Defaults to 1.

    Returns:
        ndarray (L, 2, 2): end points of the merged lines (pixels), longest first.
    """
    if work_scale is None:
        work_scale = 0.5 if max(response.shape) > 1000 else 1.0
    scale = work_scale * response_scale
    ml = min_length_px * scale
    segs = _hough_segments(response, threshold, work_scale, ml)
    if segs is None:
        return np.zeros((0, 2, 2))
    member, cp, ct = _merge_segments(segs, merge_distance_px, merge_angle_deg)
    out = _cluster_extents(segs, member, cp, ct, ml)
    if not len(out):
        return np.zeros((0, 2, 2))
    # working pixel centres -> full-resolution pixel centres
    out = (out + 0.5) / scale - 0.5
    lens = np.linalg.norm(out[:, 1] - out[:, 0], axis=-1)
    return out[np.argsort(-lens)]


def _hough_segments(response, threshold: float, work_scale: float, ml: float):
    """The probabilistic Hough transform's pieces (n, 2, 2) of the response's
    ridge at ``work_scale`` (working pixels), longest first; None if none.
    ``ml`` is the shortest line kept, in working pixels."""
    import cv2

    small = response
    if work_scale != 1.0:
        small = cv2.resize(
            response, None, fx=work_scale, fy=work_scale, interpolation=cv2.INTER_AREA
        )
    ridge = ridge_mask(small, threshold * 0.8)
    segs = cv2.HoughLinesP(
        ridge,
        1,
        math.pi / 180,
        threshold=max(8, int(ml / 4)),
        minLineLength=max(6, int(ml / 4)),
        maxLineGap=max(3, int(ml / 8)),
    )
    if segs is None:
        return None
    segs = segs.reshape(-1, 2, 2).astype(float)
    seg_len = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=-1)
    return segs[np.argsort(-seg_len)]


def _merge_segments(segs, merge_distance_px: float, merge_angle_deg: float):
    """Greedy merge of the pieces, longest first: each joins the first cluster
    whose line its ends lie within ``merge_distance_px`` of, at most
    ``merge_angle_deg`` off its direction (a new cluster otherwise).

    Returns:
        tuple: per piece its cluster (n,), and per cluster its centroid (c, 2)
        and direction (c, 2) (the total least-squares line of its end points).
    """
    d = segs[:, 1] - segs[:, 0]
    seg_len = np.linalg.norm(d, axis=-1)
    t = d / seg_len[:, None]
    cos_tol = math.cos(math.radians(merge_angle_deg))
    n_seg = len(segs)
    # clusters: running moments of their end points (n, sx, sy, sxx, sxy, syy), and
    # the line they define (centroid, direction; and the rows (t_y, -t_x, p x t)
    # with which one product tests all clusters)
    mom: list[list[float]] = []
    cp: list[tuple[float, float]] = []
    ct: list[tuple[float, float]] = []
    ctest = np.zeros((n_seg, 3))
    member = np.zeros(n_seg, dtype=int)
    nc = 0
    min_par = np.minimum(cos_tol, np.cos(np.arctan(2.0 * merge_distance_px / seg_len)))
    # per segment the columns a, b, (t_y, -t_x) over (-1, -1, 0): ctest @ q gives
    # a x t - p x t, b x t - p x t (the ends' normal distances from a cluster's
    # line) and t_cluster . t_segment
    q = np.zeros((n_seg, 3, 3))
    q[:, :2, 0] = segs[:, 0]
    q[:, :2, 1] = segs[:, 1]
    q[:, 0, 2] = t[:, 1]
    q[:, 1, 2] = -t[:, 0]
    q[:, 2, :2] = -1.0
    seg_l = segs.tolist()
    t_l = t.tolist()
    min_par_l = min_par.tolist()
    slack = 1e-9
    for i in range(n_seg):
        j = -1
        (ax, ay), (bx, by) = seg_l[i]
        if nc:
            r = np.abs(ctest[:nc] @ q[i])
            loose = (r[:, 2] >= min_par_l[i] - slack) & (
                np.maximum(r[:, 0], r[:, 1]) <= merge_distance_px + slack
            )
            # the first cluster that passes the test written out (integer end
            # points often sit exactly at the distance limit)
            ti0, ti1 = t_l[i]
            for c in np.flatnonzero(loose).tolist():
                (px, py), (tx, ty) = cp[c], ct[c]
                if (
                    abs(tx * ti0 + ty * ti1) >= min_par_l[i]
                    and abs((ax - px) * ty - (ay - py) * tx) <= merge_distance_px
                    and abs((bx - px) * ty - (by - py) * tx) <= merge_distance_px
                ):
                    j = c
                    break
        if j < 0:
            j = nc
            nc += 1
            mom.append([0.0] * 6)
            cp.append((0.0, 0.0))
            ct.append((1.0, 0.0))
        m = mom[j]
        for x, y in ((ax, ay), (bx, by)):
            m[0] += 1.0
            m[1] += x
            m[2] += y
            m[3] += x * x
            m[4] += x * y
            m[5] += y * y
        cx, cy = m[1] / m[0], m[2] / m[0]
        sxx = m[3] / m[0] - cx * cx
        sxy = m[4] / m[0] - cx * cy
        syy = m[5] / m[0] - cy * cy
        ang = 0.5 * math.atan2(2 * sxy, sxx - syy)
        tx, ty = math.cos(ang), math.sin(ang)
        cp[j] = (cx, cy)
        ct[j] = (tx, ty)
        ctest[j] = (ty, -tx, cx * ty - cy * tx)
        member[i] = j
    return member, np.array(cp).reshape(-1, 2), np.array(ct).reshape(-1, 2)


def _cluster_extents(segs, member, cp, ct, ml: float) -> np.ndarray:
    """Each cluster's line over the extent of its pieces' end points (c, 2, 2),
    of the clusters at least ``ml`` long (working pixels)."""
    nc = len(cp)
    # extents of each cluster along its line
    ends = segs.reshape(-1, 2)
    mem2 = np.repeat(member, 2)
    u = np.einsum("ij,ij->i", ends - cp[mem2], ct[mem2])
    lo = np.full(nc, np.inf)
    hi = np.full(nc, -np.inf)
    np.minimum.at(lo, mem2, u)
    np.maximum.at(hi, mem2, u)
    good = (hi - lo) >= ml
    return np.stack(
        [cp[:nc] + lo[:, None] * ct[:nc], cp[:nc] + hi[:, None] * ct[:nc]], axis=1
    )[good]


def refine_lines(
    response: np.ndarray,
    lines: np.ndarray,
    *,
    half_window_px: int = 5,
    step_px: float = 2.0,
    crossing_lines: np.ndarray | None = None,
    stroke_width_px: float = 4.0,
    passes: int = 2,
    extend_px: float = 20.0,
    recentre: bool = False,
    dark: bool = False,
) -> list[RidgeLine | None]:
    """Sub-pixel lines from weighted centroids of perpendicular profiles.

    Args:
        response (ndarray (H, W) float32): stroke response (:func:`stroke_response`).
        lines (ndarray (L, 2, 2)): coarse end points (pixels).
        half_window_px (int): profile half-length h (pixels). Defaults to 5.
        step_px (float): spacing of profiles along the line. Defaults to 2.
        crossing_lines (ndarray (K, 2, 2) | None): lines whose crossings are masked
            (a line is never masked by itself). Defaults to the lines themselves as
            they are refined (pass by pass).
        stroke_width_px (float): stroke width used for the crossing masks and end
            trimming. Defaults to 4.
        passes (int): re-centring passes. Defaults to 2.
        extend_px (float): the coarse line is searched this far beyond its ends.
            Defaults to 20.
        recentre (bool): in the last pass, sample every profile a second time
            centred on its first centroid. The centroid of a window that is not
            centred on the stroke is pulled towards the window's centre by the
            noise in it; on curved (distorted) strokes the windows sit on the
            straight chord, so without this the points come out too straight and a
            plumb-line estimate of the distortion is biased towards zero. Defaults
            to False (straight strokes: one sampling is enough).
        dark (bool): the strokes are the response's minima (e.g. the grey image
            itself): the profiles are negated, which after the baseline removal
            equals sampling 1 - response. Defaults to False.

    Returns:
        list: one :class:`RidgeLine` per input line (None where fitting failed).
    """

    lines = np.asarray(lines, dtype=float)
    L = len(lines)
    fixed_crossings = crossing_lines is not None
    if fixed_crossings:
        crossing_lines = np.asarray(crossing_lines, dtype=float)
    h = int(half_window_px)
    offs = np.arange(-h, h + 1, dtype=np.float32)
    cur = lines.copy()
    alive = np.ones(L, dtype=bool)
    trim = 1.5 * stroke_width_px + 2
    H, W = response.shape
    sampling = _Sampling(
        ((W - 1) / 2.0, (H - 1) / 2.0),
        h,
        offs,
        step_px,
        extend_px,
        stroke_width_px,
        dark,
    )
    n_pass = max(int(passes), 1)
    for k in range(n_pass):
        if not fixed_crossings:
            crossing_lines = cur
        prof = _sample_profiles(response, cur, alive, crossing_lines, sampling)
        if prof is None:
            return [None] * L
        if recentre and k == n_pass - 1:
            prof.centre = _recentred(response, prof, offs, h, dark)
        fit = _fit_strokes(prof, L, h, step_px, trim)
        if fit is None:
            return [None] * L
        alive &= fit.runs.count() >= 5
        _move_to_fits(cur, fit, alive)
    # final RidgeLines from the last pass's robust fits
    ik = fit.ik
    ok_k, peak_k = prof.ok[ik], prof.peak[ik]
    eq_width = np.where(ok_k, prof.tot[ik] / np.where(ok_k, peak_k, 1), 0.0)
    return _ridge_lines(
        fit.runs,
        np.stack([fit.x, fit.y], axis=1),
        (fit.dqx, fit.dqy),
        fit.cen,
        fit.tdir,
        eq_width,
        prof.j[ik] + np.repeat(prof.k_lo.astype(int), prof.n_in)[ik],
        alive,
        1.0 / step_px,
    )


@dataclass
class _Profiles:
    """One pass's profiles of every line (:func:`_sample_profiles`): the lines'
    lattice (directions ``t_l``, ``u0``, ``k_lo``, lengths), per line the profiles
    inside the image and off the crossings (``n_in``), and per profile its number
    ``j`` on the lattice, its position (``bx``, ``by``), the normal (``nux``,
    ``nuy``), its weights' total and peak, whether the total is positive, and the
    weighted centroid's offset ``centre`` along the normal."""

    t_l: np.ndarray
    u0: np.ndarray
    k_lo: np.ndarray
    length: np.ndarray
    n_in: np.ndarray
    j: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    nux: np.ndarray
    nuy: np.ndarray
    tot: np.ndarray
    peak: np.ndarray
    ok: np.ndarray
    centre: np.ndarray


@dataclass(frozen=True)
class _Sampling:
    """How :func:`refine_lines` samples the profiles: on the lattice anchored at the
    image centre ``lattice_centre``, every ``step_px``, ``extend_px`` beyond the
    ends, windows of half-length ``h`` (offsets ``offs``), crossings masked for
    strokes of ``stroke_width_px``, troughs if ``dark``."""

    lattice_centre: tuple[float, float]
    h: int
    offs: np.ndarray
    step_px: float
    extend_px: float
    stroke_width_px: float
    dark: bool


def _sample_profiles(
    response, cur, alive, crossing_lines, smp: _Sampling
) -> _Profiles | None:
    """The profiles of the lines ``cur`` on the lattice of ``smp``, their
    crossings with ``crossing_lines`` masked; lines without a profile are marked
    dead in ``alive`` (in place). None when no line has one."""
    h, offs, step_px, dark = smp.h, smp.offs, smp.step_px, smp.dark
    H, W = response.shape
    length = np.linalg.norm(cur[:, 1] - cur[:, 0], axis=1)
    alive &= length > 1e-6
    t_l, u0, k_lo, n_i, origin = lattice(
        cur, length, alive, smp.lattice_centre, step_px, smp.extend_px
    )
    if not n_i.any():
        return None
    anchor = np.stack([origin, origin + t_l], axis=1)
    s_c, margin, valid = crossings(anchor, t_l, crossing_lines, h, smp.stroke_width_px)
    j, bx, by, n_in = inside_samples(
        origin, t_l, n_i, (W, H), h, step_px, (s_c, margin, valid)
    )
    alive &= n_in > 0
    if not alive.any():
        return None
    # profiles as columns (2h + 1, P), each line's up to its last inside one
    last = np.cumsum(n_in) - 1
    width = np.where(n_in > 0, j[np.maximum(last, 0)] + 1, 0)
    col = np.repeat(np.cumsum(width) - width, n_in) + j
    tot, peak, ok, centre = (
        v[col]
        for v in strip_centroids(response, anchor, t_l, width, h, step_px, offs, dark)
    )
    nux = np.repeat(-t_l[:, 1], n_in)
    nuy = np.repeat(t_l[:, 0], n_in)
    return _Profiles(
        t_l, u0, k_lo, length, n_in, j, bx, by, nux, nuy, tot, peak, ok, centre
    )


def _recentred(response, prof: _Profiles, offs, h: int, dark: bool) -> np.ndarray:
    """The profiles' centroids sampled a second time in windows centred on their
    first centroids (``recentre`` of :func:`refine_lines`)."""
    shift = np.clip(prof.centre, -(h - 1), h - 1)
    o = offs[:, None] + shift[None, :]
    mx = (prof.bx[None, :] + o * prof.nux[None, :]).astype(np.float32)
    my = (prof.by[None, :] + o * prof.nuy[None, :]).astype(np.float32)
    _, _, ok2, c2 = profile_centroids(remap_response(response, mx, my), offs, dark)
    return np.where(prof.ok & ok2, shift + c2, prof.centre)


@dataclass
class _StrokeFit:
    """The robust line fits of one pass (:func:`_fit_strokes`): the profiles used
    (``ik``), their runs (one per line), ridge points ``x``, ``y``, the lines'
    centroids and directions, and the points' offsets from their centroid."""

    ik: np.ndarray
    runs: Runs
    x: np.ndarray
    y: np.ndarray
    cen: np.ndarray
    tdir: np.ndarray
    dqx: np.ndarray
    dqy: np.ndarray


def _fit_strokes(
    prof: _Profiles, L: int, h: int, step_px: float, trim: float
) -> _StrokeFit | None:
    """Each line fitted to its strong profiles (peak above 40 % of the line's mean
    peak over its current extent, centred in the window), the stroke's ends
    trimmed by ``trim``, by total least squares with clipping. None when no point
    is left."""
    runs = Runs.of_counts(prof.n_in)
    s = prof.j * step_px
    # the line's mean peak over its current extent (not the search beyond
    # it, which would make the level depend on where the search started)
    s_a = np.repeat(-prof.u0 - prof.k_lo * step_px, prof.n_in)
    # (half a step of slack: an end on the lattice is inside, robustly)
    slack = 0.5 * step_px
    within = (s >= s_a - slack) & (s <= s_a + np.repeat(prof.length, prof.n_in) + slack)
    within = within.astype(float)
    n_within = runs.sum(within)
    peak = prof.peak
    med = np.where(
        n_within > 0,
        runs.sum(peak * within) / np.maximum(n_within, 1),
        runs.sum(peak.astype(float)) / np.maximum(runs.count(), 1),
    )
    # strong samples: peak above 40 % of the line's mean peak, centred
    strong = prof.ok & (peak > runs.spread(0.4 * med)) & (np.abs(prof.centre) < h - 1)
    # the stroke is the span of strong samples; trim its ends
    lo = np.minimum.reduceat(np.where(strong, s, np.inf), runs.starts)
    hi = np.maximum.reduceat(np.where(strong, s, -np.inf), runs.starts)
    use = strong
    use &= s >= np.repeat(lo + trim, runs.sizes)
    use &= s <= np.repeat(hi - trim, runs.sizes)
    iu = np.flatnonzero(use)
    n_u = runs.count(use)
    c_u = prof.centre[iu].astype(float)
    x = prof.bx[iu] + c_u * prof.nux[iu]
    y = prof.by[iu] + c_u * prof.nuy[iu]
    g_u = np.repeat(np.arange(L), n_u)
    keep, cen, tdir = _fit_groups(x, y, g_u, L, runs=Runs.of_counts(n_u))
    ik = iu[keep]
    g_k, x, y = g_u[keep], x[keep], y[keep]
    if len(g_k) == 0:
        return None
    runs_k = Runs(g_k, L)
    # (g_k is sorted: one run per line)
    dqx = x - runs_k.spread(cen[:, 0])
    dqy = y - runs_k.spread(cen[:, 1])
    return _StrokeFit(ik, runs_k, x, y, cen, tdir, dqx, dqy)


def _move_to_fits(cur: np.ndarray, fit: _StrokeFit, alive: np.ndarray) -> None:
    """Re-centre the live lines ``cur`` (in place) on their fitted lines, over the
    extent of their points."""
    runs = fit.runs
    u = fit.dqx * runs.spread(fit.tdir[:, 0]) + fit.dqy * runs.spread(fit.tdir[:, 1])
    ids = runs.ids
    umin = np.minimum.reduceat(u, runs.starts)
    umax = np.maximum.reduceat(u, runs.starts)
    upd = alive[ids]
    ids, umin, umax = ids[upd], umin[upd], umax[upd]
    cur[ids, 0] = fit.cen[ids] + umin[:, None] * fit.tdir[ids]
    cur[ids, 1] = fit.cen[ids] + umax[:, None] * fit.tdir[ids]


def _ridge_lines(runs, p_k, dq, cen, tdir, w_k, index, alive, density):
    """The live lines' :class:`RidgeLine` from the last pass's robust fits: the
    kept points ``p_k`` (n, 2) in ``runs`` (one run per line), their offsets
    ``dq`` (x and y) from their line's centroid ``cen``, directions ``tdir``, the
    profiles' equivalent widths ``w_k`` and lattice numbers ``index``; None for
    the others."""
    out: list[RidgeLine | None] = [None] * runs.n
    wmed = runs.sum(w_k.astype(float)) / np.maximum(runs.count(), 1)
    tdir, u, r, ubar, m2, umin, umax = _oriented_moments(dq, tdir, runs)
    length_w = (12.0 * m2 / density) ** (1.0 / 3.0)
    wdev = w_k.astype(float) - runs.spread(wmed)
    uvar = np.where(m2 > 0, m2, np.inf)
    wslope = runs.sum((u - runs.spread(ubar)) * wdev) / uvar
    wslope = np.where(np.isfinite(wslope), wslope, 0.0)
    ends = _extents(cen, tdir, umin, umax)
    length_w, wmed, wslope = length_w.tolist(), wmed.tolist(), wslope.tolist()
    rows = zip(
        runs.ids.tolist(), runs.starts.tolist(), runs.sizes.tolist(), strict=True
    )
    for i, a, n in rows:
        if not alive[i]:
            continue
        sl = slice(a, a + n)
        out[i] = RidgeLine(
            midpoint=cen[i].copy(),
            direction=tdir[i].copy(),
            length=length_w[i],
            extent=ends[i],
            points=p_k[sl],
            index=index[sl],
            residuals=r[sl],
            width_px=wmed[i],
            density=density,
            width_slope=wslope[i],
        )
    return out


def _extents(cen, tdir, umin, umax):
    """End points (n, 2, 2) c + umin t and c + umax t per line."""
    return np.stack([cen + umin[:, None] * tdir, cen + umax[:, None] * tdir], axis=1)


def _oriented_moments(dq, tdir, runs):
    """Per group (line) of points: its direction turned to point right (mostly
    horizontal lines) or down; per point the coordinates along (u) and across (r)
    it from the offsets ``dq`` (x and y) of the group's centroid; per group the
    mean of u, the second moment of u about it, and u's range (NaN for empty
    groups)."""
    tx, ty = tdir[:, 0], tdir[:, 1]
    flip = ((np.abs(tx) >= np.abs(ty)) & (tx < 0)) | (
        (np.abs(tx) < np.abs(ty)) & (ty < 0)
    )
    tdir = np.where(flip[:, None], -tdir, tdir)
    dqx, dqy = dq
    tgx, tgy = runs.spread(tdir[:, 0]), runs.spread(tdir[:, 1])
    u = dqx * tgx + dqy * tgy
    r = dqy * tgx - dqx * tgy
    ubar = runs.sum(u) / np.maximum(runs.count(), 1)
    m2 = runs.sum((u - runs.spread(ubar)) ** 2)
    umin = np.full(runs.n, np.nan)
    umax = np.full(runs.n, np.nan)
    if len(u):
        umin[runs.ids] = np.minimum.reduceat(u, runs.starts)
        umax[runs.ids] = np.maximum.reduceat(u, runs.starts)
    return tdir, u, r, ubar, m2, umin, umax


def _fit_groups(x, y, gid: np.ndarray, n: int, *, rounds: int = 4, runs=None):
    """Total least squares per group with 3.5-sigma clipping (vectorised), of the
    points (x, y) (float64 (m,) each) in groups ``gid`` (or, if the groups are
    sorted, their :class:`Runs` ``runs``).

    Returns:
        tuple: (keep mask, centroids (n, 2), directions (n, 2)).
    """
    if runs is None and len(gid) > 1 and not bool(np.all(gid[1:] >= gid[:-1])):
        order = np.argsort(gid, kind="stable")
        keep_s, cen, tdir = _fit_groups(
            x[order], y[order], gid[order], n, rounds=rounds
        )
        keep = np.empty_like(keep_s)
        keep[order] = keep_s
        return keep, cen, tdir
    if runs is None:
        runs = Runs(gid, n)
    keep = np.ones(len(x), dtype=bool)
    cen = np.zeros((n, 2))
    tdir = np.tile([1.0, 0.0], (n, 1))
    # weights w = keep (0 or 1); while every point is kept they are left out of
    # the products (1 * v == v)
    w = None
    for _ in range(rounds + 1):
        if w is None:
            cnt = np.maximum(runs.count().astype(float), 1)
            cx = runs.sum(x) / cnt
            cy = runs.sum(y) / cnt
        else:
            cnt = np.maximum(runs.sum(w), 1)
            cx = runs.sum(w * x) / cnt
            cy = runs.sum(w * y) / cnt
        qx, qy = x - runs.spread(cx), y - runs.spread(cy)
        wqx, wqy = (qx, qy) if w is None else (w * qx, w * qy)
        sxx = runs.sum(wqx * qx)
        syy = runs.sum(wqy * qy)
        sxy = runs.sum(wqx * qy)
        ang = 0.5 * np.arctan2(2 * sxy, sxx - syy)
        tdir = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        cen = np.stack([cx, cy], axis=1)
        r = qy * runs.spread(tdir[:, 0])
        r -= qx * runs.spread(tdir[:, 1])
        wr = r if w is None else w * r
        rms = np.sqrt(runs.sum(wr * r) / cnt)
        new = np.abs(r) <= runs.spread(np.maximum(3.5 * rms, 0.02))
        if np.array_equal(new, keep):
            break
        keep = new
        w = keep.astype(float)
    return keep, cen, tdir


def fit_points(
    points: np.ndarray,
    index: np.ndarray,
    density: float,
    *,
    robust: bool = True,
    min_points: int = 5,
) -> dict | None:
    """Robust total least squares; returns the RidgeLine fields (plus the inlier
    points and indices under private keys) or None (fewer than ``min_points``)."""
    pts = np.asarray(points, dtype=float)
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(4 if robust else 0):
        if keep.sum() < min_points:
            return None
        q = pts[keep]
        cen = q.mean(axis=0)
        _, vec = np.linalg.eigh((q - cen).T @ (q - cen))
        t = vec[:, 1]
        nrm = np.array([-t[1], t[0]])
        r = (pts - cen) @ nrm
        sig = 1.4826 * np.median(np.abs(r[keep])) + 1e-6
        new = np.abs(r) <= max(4.0 * sig, 0.02)
        if np.array_equal(new, keep):
            break
        keep = new
    if keep.sum() < min_points:
        return None
    q = pts[keep]
    cen = q.mean(axis=0)
    _, vec = np.linalg.eigh((q - cen).T @ (q - cen))
    t = vec[:, 1]
    if abs(t[0]) >= abs(t[1]):
        t = t if t[0] > 0 else -t
    else:
        t = t if t[1] > 0 else -t
    nrm = np.array([-t[1], t[0]])
    s = (q - cen) @ t
    r = (q - cen) @ nrm
    m2 = float(np.sum((s - s.mean()) ** 2))
    w = (12.0 * m2 / density) ** (1.0 / 3.0)
    return {
        "midpoint": cen,
        "direction": t,
        "length": float(w),
        "extent": np.array([cen + s.min() * t, cen + s.max() * t]),
        "residuals": r,
        "_pts": q,
        "_index": np.asarray(index)[keep],
        "_keep": keep,
    }


def drop_duplicates(lines: list[RidgeLine], *, distance_px: float) -> list[int]:
    """Indices of the lines to keep after removing duplicates: a line whose used
    part lies within ``distance_px`` of a line with more points is dropped.

    Args:
        lines (list[RidgeLine]): fitted lines (one family).
        distance_px (float): normal distance that makes two lines one stroke.

    Returns:
        list[int]: kept indices, most points first.
    """
    if not lines:
        return []
    order = np.argsort([-len(ln.points) for ln in lines], kind="stable")
    ext = np.array([lines[i].extent for i in order])  # (L, 2, 2)
    mid = np.array([lines[i].midpoint for i in order])
    nrm = np.array([lines[i].normal for i in order])
    # d[i, j]: distances of line i's ends from line j
    d = np.abs(
        np.einsum("iejx,jx->ije", ext[:, :, None, :] - mid[None, None, :, :], nrm)
    )
    close = np.all(d < distance_px, axis=2)
    kept: list[int] = []
    for a in range(len(order)):
        if not any(close[a, b] for b in kept):
            kept.append(a)
    return [int(order[a]) for a in kept]


def refit_lines(
    lines: list[RidgeLine], points: list[np.ndarray]
) -> list[RidgeLine | None]:
    """:meth:`RidgeLine.refit` for many lines at once (vectorised total least
    squares with 3.5-sigma clipping for robust lines; non-robust ones, such as a
    checkerboard's corner rows, one by one without clipping).

    Args:
        lines (list[RidgeLine]): the lines.
        points (list[ndarray (n_i, 2)]): their transformed (e.g. undistorted)
            points, row for row; NaN rows are dropped.

    Returns:
        list: the refitted lines (the stored points stay the image's); None where
        fewer than 5 points are left.
    """
    if not lines:
        return []
    pts = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in points])
    return refit_lines_flat(lines, pts[:, 0], pts[:, 1])


def refit_lines_flat(
    lines: list[RidgeLine], x: np.ndarray, y: np.ndarray, image_points=None
) -> list[RidgeLine | None]:
    """:func:`refit_lines` with the transformed points of all lines one after
    another (line i's ``len(lines[i].points)`` rows): x and y (float64 (N,)), and
    optionally the lines' own points concatenated the same way (N, 2), if the
    caller has them."""
    counts = np.array([len(ln.points) for ln in lines])
    ends = np.cumsum(counts)
    out: list[RidgeLine | None] = [None] * len(lines)
    robust = np.array([ln.robust for ln in lines])
    for i in np.flatnonzero(~robust):
        sl = slice(ends[i] - counts[i], ends[i])
        out[i] = lines[i].refit(np.stack([x[sl], y[sl]], axis=1))
    if not robust.any():
        return out
    if not robust.all():
        on = np.repeat(robust, counts)
        x, y, counts = x[on], y[on], counts[robust]
        image_points = None
    _refit_robust(
        [ln for ln, r in zip(lines, robust, strict=True) if r],
        x,
        y,
        counts,
        image_points,
        [i for i in range(len(lines)) if robust[i]],
        out,
    )
    return out


def _refit_robust(lines, x, y, counts, image_points, where, out):
    """The robust lines' vectorised refits into ``out[where[k]]`` (see
    :func:`refit_lines_flat`)."""
    n = len(lines)
    fin = np.isfinite(x) & np.isfinite(y)
    gid = np.repeat(np.arange(n), counts)
    sel = np.flatnonzero(fin)
    runs = Runs.of_counts(counts)
    if len(sel) < len(fin):
        x, y, gid, runs = x[sel], y[sel], gid[sel], None
    keep, cen, tdir = _fit_groups(
        np.ascontiguousarray(x), np.ascontiguousarray(y), gid, n, runs=runs
    )
    ik = sel[keep]
    runs = Runs(gid[keep], n)
    size = runs.count()
    dq = (x[keep] - runs.spread(cen[:, 0]), y[keep] - runs.spread(cen[:, 1]))
    tdir, _, r, _, m2, umin, umax = _oriented_moments(dq, tdir, runs)
    ends = _extents(cen, tdir, umin, umax)
    if image_points is None:
        image_points = np.concatenate(
            [np.asarray(ln.points, dtype=float).reshape(-1, 2) for ln in lines]
        )
    i_k = np.take(image_points, ik, axis=0)
    x_k = np.concatenate([np.asarray(ln.index) for ln in lines])[ik]
    bounds = np.searchsorted(gid[keep], np.arange(n + 1))
    for k, i in enumerate(where):
        if size[k] < 5:
            continue
        sl = slice(bounds[k], bounds[k + 1])
        out[i] = replace(
            lines[k],
            midpoint=cen[k].copy(),
            direction=tdir[k].copy(),
            length=float((12.0 * m2[k] / lines[k].density) ** (1.0 / 3.0)),
            extent=ends[k],
            points=i_k[sl],
            index=x_k[sl],
            residuals=r[sl],
        )
