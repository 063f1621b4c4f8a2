"""Profiles of the stroke response sampled across lines: where the profiles sit (a
lattice tied to the image), the warps that sample them, their weighted centroids,
the masks at crossings, and per-line sums over runs of points.

Shared by the refinement (:func:`.lines.refine_lines`) and the fixed-point
refinement (:mod:`.settle`), so that both sample the same places the same way.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

#: Whether :func:`weights` takes the ink about the straight line through the
#: window's two ends, unclipped (:func:`signed_weights`), instead of above the
#: brighter end, clipped at 0.
_SIGNED: ContextVar[bool] = ContextVar("focalgrid_signed_weights", default=False)


@contextmanager
def signed_weights(on: bool = True) -> Iterator[None]:
    """Within the block every profile's weights (:func:`weights`) are signed: the
    ink about the straight line through the means of the window's two outermost
    samples at each end, not clipped. Clipped weights keep a pedestal of the
    noise (E[max(n, 0)] = σ/√(2π) in the ink-free tails), which pulls a centroid
    towards its window's centre, and the brighter end as the baseline keeps a
    brightness ramp (vignetting) in the ink; signed weights about a straight
    baseline have neither. ``on=False`` restores the clipped weights inside."""
    token = _SIGNED.set(bool(on))
    try:
        yield
    finally:
        _SIGNED.reset(token)


def _signed(prof, dark, out=None):
    """:func:`weights` about the straight line through the ends, unclipped."""
    n = prof.shape[0]
    lo = (prof[0] + prof[1]) / 2
    hi = (prof[-2] + prof[-1]) / 2
    t = ((np.arange(n, dtype=np.float32) - 0.5) / (n - 2))[:, None]
    base = lo[None, :] + (hi - lo)[None, :] * t
    if dark:
        return np.subtract(base, prof, out=out)
    return np.subtract(prof, base, out=out)


def lattice(cur, length, alive, centre, step, extend):
    """Where each line's profiles sit: on a lattice tied to the image, not to the
    start, every ``step`` px from the foot of the perpendicular from the image's
    ``centre``, over the line and ``extend`` px beyond its ends (so two starts a
    fraction of a pixel apart sample the same places of the stroke).

    Returns:
        tuple: unit directions (L, 2); the line's first end along it from the
        foot, negated (u0, so the foot is at cur[:, 0] + u0 t); the first
        profile's lattice number k_lo (float); the profile counts (0 for dead
        lines); the first profiles' positions (L, 2).
    """
    t_l = (cur[:, 1] - cur[:, 0]) / np.maximum(length, 1e-12)[:, None]
    u0 = (centre[0] - cur[:, 0, 0]) * t_l[:, 0] + (centre[1] - cur[:, 0, 1]) * t_l[:, 1]
    k_lo = np.ceil((-u0 - extend) / step)
    k_hi = np.floor((length - u0 + extend) / step)
    n_i = np.maximum(np.where(alive, k_hi - k_lo + 1, 0).astype(int), 0)
    origin = cur[:, 0] + (u0 + k_lo * step)[:, None] * t_l
    return t_l, u0, k_lo, n_i, origin


def line_strips(response, cur, t_l, n_i, h, step, extend, out=None):
    """Every line's profiles, sampled bilinearly by one affine warp per line.

    Column j of line i is the profile at a + s t (s = j step - extend, a the line's
    first end, t its direction), pixel o (0..2h) at offset o - h along the normal
    nu = (-t_y, t_x), exactly the points a + s t + (o - h) nu; outside the image
    the response is 0.

    Returns:
        ndarray (2h + 1, sum(n_i)) float32: the lines' columns one after another
        (each warp writes into its block of the one array; ``out`` if given).
    """
    import cv2

    if out is None:
        out = np.empty((2 * h + 1, int(np.sum(n_i))), dtype=np.float32)
    ends = np.cumsum(n_i)
    for i in np.flatnonzero(n_i):
        t0, t1 = float(t_l[i, 0]), float(t_l[i, 1])
        a0, a1 = float(cur[i, 0, 0]), float(cur[i, 0, 1])
        M = np.array(
            [
                [step * t0, -t1, a0 - extend * t0 + h * t1],
                [step * t1, t0, a1 - extend * t1 - h * t0],
            ]
        )
        cv2.warpAffine(
            response,
            M,
            (int(n_i[i]), 2 * h + 1),
            dst=out[:, ends[i] - n_i[i] : ends[i]],
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0.0,
        )
    return out


def inside_samples(origin, t_l, n_i, size, h, step, crossings, min_count=5):
    """The profiles (line after line, j = 0..n_i - 1 at origin + j step t) whose
    window lies inside the image and away from the crossings (:func:`crossings`'
    ``(s_c, margin, valid)``, positions from ``origin``), of the lines with at
    least ``min_count`` of them.

    Returns:
        tuple: their numbers j, positions x and y (float64, as ``origin + j step
        t`` per coordinate), and the counts per line (0 for the dropped lines).
    """
    W, H = size
    start = np.cumsum(n_i) - n_i
    j = np.arange(int(n_i.sum()))
    j -= np.repeat(start, n_i)
    s = j * step
    bx = s * np.repeat(t_l[:, 0], n_i)
    bx += np.repeat(origin[:, 0], n_i)
    by = s * np.repeat(t_l[:, 1], n_i)
    by += np.repeat(origin[:, 1], n_i)
    inside = bx > h
    inside &= bx < W - 1 - h
    inside &= by > h
    inside &= by < H - 1 - h
    if crossings[2].any():
        inside &= ~near_crossings(*crossings, n_i, start, step, 0.0)
    counts = Runs.of_counts(n_i).count(inside)
    inside &= np.repeat(counts >= min_count, n_i)
    sel = np.flatnonzero(inside)
    return j[sel], bx[sel], by[sel], np.where(counts >= min_count, counts, 0)


def strip_centroids(response, cur, t_l, n_i, h, step, offs, dark, chunk=8192):
    """:func:`column_centroids` of the :func:`line_strips` (extend 0), a few
    lines at a time (about ``chunk`` columns, sampled into one reused buffer and
    reduced while it is in the cache).

    Returns:
        tuple: per column (sum(n_i),) the total and peak weight (float32), whether
        the total is positive, and the centroid offset (float32).
    """
    ends = np.cumsum(n_i)
    cols = int(ends[-1]) if len(ends) else 0
    out = (np.empty(cols, np.float32), np.empty(cols, np.float32))
    out += (np.empty(cols, bool), np.empty(cols, np.float32))
    buf = np.empty((2 * h + 1) * max(chunk, int(np.max(n_i, initial=0))), np.float32)
    i0 = 0
    while i0 < len(n_i):
        c0 = ends[i0] - n_i[i0]
        i1 = max(int(np.searchsorted(ends, c0 + chunk, side="right")), i0 + 1)
        c1 = int(ends[i1 - 1])
        prof = buf[: (2 * h + 1) * (c1 - c0)].reshape(2 * h + 1, c1 - c0)
        line_strips(response, cur[i0:i1], t_l[i0:i1], n_i[i0:i1], h, step, 0.0, prof)
        for v, r in zip(out, column_centroids(prof, offs, dark), strict=True):
            v[c0:c1] = r
        i0 = i1
    return out


def column_centroids(prof, offs, dark=False):
    """Per column of the profiles (2h + 1, P): the total and peak of the weights,
    whether the total is positive and the centroid offset, bit for bit those of
    :func:`profile_centroids`, computed in place: ``prof`` is overwritten."""
    wts = weights(prof, dark, out=prof)
    peak = wts.max(axis=0)
    tot, ok, centre = weighted_offsets(wts, offs, out=wts)
    return tot, peak, ok, centre


def weights(prof, dark, out=None):
    """The profiles' baseline-subtracted weights, clipped at 0 (of the troughs
    with ``dark``, without negating the profiles first); into ``out`` if given.
    Within :func:`signed_weights`: about the straight line through the ends,
    not clipped."""
    if _SIGNED.get():
        return _signed(prof, dark, out=out)
    if dark:
        lvl = np.maximum((prof[0] + prof[1]) / 2, (prof[-2] + prof[-1]) / 2)
        wts = np.subtract(lvl[None, :], prof, out=out)
    else:
        lvl = np.minimum((prof[0] + prof[1]) / 2, (prof[-2] + prof[-1]) / 2)
        wts = np.subtract(prof, lvl[None, :], out=out)
    return np.maximum(wts, 0.0, out=wts)


def weighted_offsets(wts, offs, out=None):
    """Per column: the weights' sum (float32 sums over the rows), whether it is
    positive, and the weighted mean offset; the products go to ``out`` if given
    (which may be ``wts``)."""
    tot = wts.sum(axis=0)
    # (not offs @ wts: BLAS results depend on the arrays' memory alignment)
    mom = np.multiply(wts, offs[:, None], out=out).sum(axis=0)
    ok = tot > 0
    centre = np.where(ok, mom / np.where(ok, tot, 1), 0.0)
    return tot, ok, centre


def remap_response(response, mx, my):
    """Bilinear samples of the response at (mx, my) (float32 (K, P)), 0 outside;
    in blocks of columns (OpenCV maps must be under 32767 wide)."""
    import cv2

    return np.concatenate(
        [
            cv2.remap(
                response,
                np.ascontiguousarray(mx[:, k : k + 30000]),
                np.ascontiguousarray(my[:, k : k + 30000]),
                cv2.INTER_LINEAR,
                borderValue=0.0,
            )
            for k in range(0, mx.shape[1], 30000)
        ],
        axis=1,
    )


def profile_centroids(prof, offs, dark=False):
    """Profiles as columns (2h + 1, P): baseline-subtracted weights, their sums,
    which are positive, and the weighted centroid offsets (P,). ``dark``: of the
    negated profiles (troughs), without negating them first."""
    wts = weights(prof, dark)
    tot, ok, centre = weighted_offsets(wts, offs)
    return wts, tot, ok, centre


class Runs:
    """Per-group sums over sorted group ids (each group one run of consecutive
    points): ``np.add.reduceat`` is an order of magnitude faster than a weighted
    ``np.bincount``."""

    def __init__(self, gid: np.ndarray, n: int):
        self.n = n
        if len(gid):
            starts = np.flatnonzero(gid[1:] != gid[:-1])
            starts += 1
            self.starts = np.concatenate(([0], starts))
        else:
            self.starts = np.zeros(0, dtype=np.intp)
        self.ids = gid[self.starts]
        self.sizes = np.diff(self.starts, append=len(gid))

    def sum(self, v: np.ndarray) -> np.ndarray:
        """(n,) sums of v over each group (0 for empty groups)."""
        out = np.zeros(self.n)
        if len(self.starts):
            out[self.ids] = np.add.reduceat(v, self.starts)
        return out

    def spread(self, v: np.ndarray) -> np.ndarray:
        """Per group (n,) -> per point."""
        return np.repeat(v[self.ids], self.sizes, axis=0)

    @classmethod
    def of_counts(cls, counts: np.ndarray) -> Runs:
        """The runs of ``np.repeat(np.arange(n), counts)``, without building it."""
        runs = cls.__new__(cls)
        runs.n = len(counts)
        runs.ids = np.flatnonzero(counts)
        runs.sizes = counts[runs.ids]
        runs.starts = np.cumsum(runs.sizes) - runs.sizes
        return runs

    def count(self, mask: np.ndarray | None = None) -> np.ndarray:
        """(n,) points per group (those where ``mask`` is true, if given)."""
        out = np.zeros(self.n, dtype=int)
        if mask is None:
            out[self.ids] = self.sizes
        elif len(self.starts):
            c = np.cumsum(mask)
            # (the cumulative count at each run's end, less that before its start)
            out[self.ids] = c[self.starts + self.sizes - 1] - c[self.starts]
            out[self.ids] += mask[self.starts]
        return out


def near_crossings(s_c, margin, valid, n_i, start, step, extend):
    """Which samples (flat, line after line) lie within a crossing's mask.

    Sample j of line l sits at s = j step - extend; it is masked by crossing k when
    valid[l, k] and |s - s_c[l, k]| < margin[l, k]. Each crossing masks a run of
    consecutive samples, so the runs are marked in a difference array (cost per
    crossing, not per sample and crossing).

    Returns:
        ndarray (sum(n_i),) of bool.
    """
    ll, kk = np.nonzero(valid & (n_i > 0)[:, None])
    total = int(n_i.sum())
    if len(ll) == 0:
        return np.zeros(total, dtype=bool)
    c, m = s_c[ll, kk], margin[ll, kk]
    with np.errstate(invalid="ignore"):
        # the integers j with (c - m + extend) / step < j < (c + m + extend) / step
        lo = np.floor((c - m + extend) / step) + 1
        hi = np.ceil((c + m + extend) / step) - 1
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, n_i[ll] - 1)
        ok = np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)
    ll, lo, hi = ll[ok], lo[ok].astype(np.int64), hi[ok].astype(np.int64)
    diff = np.zeros(total + 1, dtype=np.int64)
    np.add.at(diff, start[ll] + lo, 1)
    np.add.at(diff, start[ll] + hi + 1, -1)
    return np.cumsum(diff[:-1]) > 0


def crossings(lines, t_l, others, h, width):
    """Crossings of every line a + s t with the ``others``: positions s_c (L, K)
    along the line, mask half-widths (L, K) and which are real (L, K). Lines
    within 5 degrees of parallel (the line itself included) are ignored."""
    a = lines[:, 0]
    p = others[:, 0]
    d = others[:, 1] - others[:, 0]
    ln = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(ln, 1e-12)[:, None]
    cross = t_l[:, None, 0] * u[None, :, 1] - t_l[:, None, 1] * u[None, :, 0]
    sing = np.abs(cross)
    valid = (ln[None, :] > 1e-6) & (sing > 0.087)
    w = p[None, :, :] - a[:, None, :]
    safe = np.where(valid, cross, 1.0)
    s_c = (w[..., 0] * u[None, :, 1] - w[..., 1] * u[None, :, 0]) / safe
    v_c = (w[..., 0] * t_l[:, None, 1] - w[..., 1] * t_l[:, None, 0]) / safe
    margin = (h * np.sqrt(np.clip(1 - sing**2, 0, 1)) + width / 2 + 1.5) / np.maximum(
        sing, 0.087
    )
    # only crossings within the other line's extent (plus a margin)
    valid &= (v_c > -margin - 2 * width) & (v_c < ln[None, :] + margin + 2 * width)
    return s_c, margin, valid
