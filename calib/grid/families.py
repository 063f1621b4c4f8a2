"""Split detected lines into the pattern's two families of concurrent lines.

Every pair of lines proposes a vanishing point (their intersection, in homogeneous
coordinates so that points at infinity are fine); a line supports it if its
direction points at it within a tolerance set by its length. The pair with the
largest supported length wins (all pairs of the :data:`MAX_PAIR_LINES` longest
lines are tried: the search is deterministic), the supporters are refitted and
re-collected, removed, and the search repeated for the second family. What is
left (plate border, light box, clutter) is rejected. The split depends on no image
direction, so any camera roll works.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import PatternNotFoundError

#: Vanishing points are proposed by the pairs of at most this many of the longest
#: remaining lines (every line still votes). A 4K frame's coarse search gives about
#: 100 lines, whose 4950 pairs times 100 votes took 8 ms; 48 lines give 1128 pairs.
#: Fewer lines than this: every pair, as before.
MAX_PAIR_LINES = 48


@dataclass(frozen=True)
class FamilySplit:
    """Indices of the lines in each family and of the rejected ones.

    Attributes:
        families (tuple[ndarray, ndarray]): line indices of the two families.
        rejected (ndarray): indices of the outliers.
        vanishing_h (ndarray (2, 3)): homogeneous pixel vanishing points.
    """

    families: tuple[np.ndarray, np.ndarray]
    rejected: np.ndarray
    vanishing_h: np.ndarray


def _homog_lines(seg: np.ndarray, scale: float) -> np.ndarray:
    a = np.concatenate([seg[:, 0] / scale, np.ones((len(seg), 1))], axis=1)
    b = np.concatenate([seg[:, 1] / scale, np.ones((len(seg), 1))], axis=1)
    n = np.cross(a, b)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _support(vp: np.ndarray, mid, t, tol) -> np.ndarray:
    """Whether |sin| of the angle between each line and the direction from its
    midpoint to the homogeneous vanishing point(s) vp (..., 3) (pixel units /
    scale) is at most tol; a vanishing point on the midpoint supports nothing.

    Compared squared, (d x t)^2 <= tol^2 |d|^2, which avoids a square root and a
    division per pair (the families search tests every pair of lines)."""
    vp = np.asarray(vp)
    dx = vp[..., 0, None] - vp[..., 2, None] * mid[:, 0]
    dy = vp[..., 1, None] - vp[..., 2, None] * mid[:, 1]
    cross = dx * t[:, 1] - dy * t[:, 0]
    nd2 = dx * dx + dy * dy
    return (cross * cross <= (tol * tol) * nd2) & (nd2 > 1e-300)


def _geometry(seg: np.ndarray, scale: float, angle_tol_px, min_angle_tol_deg):
    """Per line: midpoint / scale, unit direction, length, support tolerance
    (|sin| of the angle) and homogeneous line."""
    mid = seg.mean(axis=1) / scale
    d = seg[:, 1] - seg[:, 0]
    length = np.linalg.norm(d, axis=-1)
    t = d / length[:, None]
    tol = np.maximum(
        angle_tol_px / (0.5 * length), math.sin(math.radians(min_angle_tol_deg))
    )
    return mid, t, length, tol, _homog_lines(seg, scale)


def _recollect(inl, idx, n, length, mid, t, tol):
    """The length-weighted least-squares vanishing point of the lines ``inl``
    and the lines of ``idx`` that support it."""
    w = length[inl]
    M = (n[inl] * w[:, None]).T @ n[inl]
    _, vec = np.linalg.eigh(M)
    best = vec[:, 0]
    return best, idx[_support(best[None], mid[idx], t[idx], tol[idx])[0]]


def confirm_split(
    segments: np.ndarray,
    families: tuple[np.ndarray, np.ndarray],
    *,
    image_size: tuple[int, int],
    min_lines: int = 3,
    angle_tol_px: float = 2.0,
    min_angle_tol_deg: float = 0.15,
) -> FamilySplit | None:
    """A known split (a video's previous frame: its families, line for line)
    confirmed without the search: the family of the greater total length first,
    each family's least-squares vanishing point supported by exactly its own
    lines, the first family's among all lines, the second's among the rest, as
    at the end of :func:`split_families`' re-collection. None when that fails
    (the caller then searches). On a streamed 1080p frame this takes ~0.3 ms
    where the search takes ~2 ms.

    Args:
        segments (ndarray (L, 2, 2)): line end points (pixels).
        families (tuple[ndarray, ndarray]): line indices of each family.
        image_size, min_lines, angle_tol_px, min_angle_tol_deg: as for
            :func:`split_families`.
    """
    seg = np.asarray(segments, dtype=float)
    fams = [np.sort(np.asarray(f, dtype=int)) for f in families]
    if min(len(f) for f in fams) < max(min_lines, 2):
        return None
    scale = float(max(image_size))
    geo = _geometry(seg, scale, angle_tol_px, min_angle_tol_deg)
    # the longer family first, as the search would find it
    fams.sort(key=lambda f: -float(geo[2][f].sum()))
    remaining = np.arange(len(seg))
    vps = []
    for fam in fams:
        best, new = _recollect(fam, remaining, geo[4], geo[2], geo[0], geo[1], geo[3])
        if not np.array_equal(new, fam):
            return None
        vps.append(best)
        remaining = np.setdiff1d(remaining, fam)
    vph = np.array(vps) * np.array([scale, scale, 1.0])
    return FamilySplit(families=(fams[0], fams[1]), rejected=remaining, vanishing_h=vph)


def split_families(
    segments: np.ndarray,
    *,
    image_size: tuple[int, int],
    min_lines: int = 3,
    angle_tol_px: float = 2.0,
    min_angle_tol_deg: float = 0.15,
) -> FamilySplit:
    """Robustly split lines into two concurrent families.

    Args:
        segments (ndarray (L, 2, 2)): line end points (pixels).
        image_size (tuple[int, int]): (W, H), for scaling.
        min_lines (int): fewest lines a family may have. Defaults to 3.
        angle_tol_px (float): a line supports a vanishing point if the point is
            within this many pixels of the line, measured at the line's ends.
            Defaults to 2.
        min_angle_tol_deg (float): but never tighter than this angle.
            Defaults to 0.15.

    Returns:
        FamilySplit: the two families (larger first) and the rejects.

    Raises:
        PatternNotFoundError: fewer than ``min_lines`` lines in a family, or only
            one family.
    """
    seg = np.asarray(segments, dtype=float)
    L = len(seg)
    if L < 2 * min_lines:
        raise PatternNotFoundError(
            f"found {L} line(s) in the image; the pattern needs two families of "
            f"at least {min_lines} lines"
        )
    scale = float(max(image_size))
    mid, t, length, tol, n = _geometry(seg, scale, angle_tol_px, min_angle_tol_deg)
    remaining = np.arange(L)
    fams, vps = [], []
    for k in range(2):
        idx = remaining
        if len(idx) < min_lines:
            break
        cand = idx
        if len(idx) > MAX_PAIR_LINES:  # the longest, in their order in idx
            top = np.argsort(-length[idx], kind="stable")[:MAX_PAIR_LINES]
            cand = idx[np.sort(top)]
        ii, jj = np.triu_indices(len(cand), 1)
        vp = np.cross(n[cand[ii]], n[cand[jj]])
        vp /= np.maximum(np.linalg.norm(vp, axis=1, keepdims=True), 1e-300)
        best_score, best = -1.0, None
        chunk = 4096
        for s0 in range(0, len(vp), chunk):
            sup = _support(vp[s0 : s0 + chunk], mid[idx], t[idx], tol[idx])
            score = sup.astype(float) @ length[idx]
            j = int(np.argmax(score))
            if score[j] > best_score:
                best_score, best = float(score[j]), vp[s0 + j]
        inl = idx[_support(best[None], mid[idx], t[idx], tol[idx])[0]]
        # refine: least squares vanishing point of the supporters, re-collect
        for _ in range(3):
            if len(inl) < 2:
                break
            best, new = _recollect(inl, idx, n, length, mid, t, tol)
            if np.array_equal(new, inl):
                break
            inl = new
        if len(inl) < min_lines:
            if k == 0:
                raise PatternNotFoundError(
                    "no set of at least "
                    f"{min_lines} concurrent lines found: not the grid pattern"
                )
            break
        fams.append(inl)
        vps.append(best)
        remaining = np.setdiff1d(remaining, inl)
    if len(fams) < 2:
        raise PatternNotFoundError(
            f"only one family of lines found ({len(fams[0])} lines); the pattern's "
            f"second family (at least {min_lines} lines) is missing"
        )
    vph = np.array(vps) * np.array([scale, scale, 1.0])
    return FamilySplit(families=(fams[0], fams[1]), rejected=remaining, vanishing_h=vph)
