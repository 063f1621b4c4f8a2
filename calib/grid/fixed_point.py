"""Lines settled onto the strokes by a refinement without discrete decisions.

:func:`.lines.refine_lines` decides which profiles to use: a profile is in or out
of a crossing's mask, above or below the stroke's level, inside or outside the
trimmed ends, an inlier or an outlier. Each decision is taken against the line it
starts from, so two starts a fraction of a pixel apart (a Hough search, a video's
previous frame) take some decisions differently. One profile more or less at a
stroke's end turns the line by ~1.7/sqrt(n) of its own sigma, and the refinement
never stops moving by a few hundredths of a pixel: f then differs by about one
sigma between two starts on the same image.

:func:`settle_lines` first moves every line to a fixed point of a map that is
continuous in the line: profiles on a lattice tied to the image (every
``step_px`` from the foot of the perpendicular from the image's centre, across
the whole image), each weighted by smooth functions of its peak, of its
centroid's offset, of its distance from the crossings and of its residual
(Tukey's biweight), the line corrected by a weighted fit of the offsets. A
weight reaches 0 before a profile leaves the fit, so nothing jumps; the map
contracts, and a few passes bring starts a pixel apart within
:data:`SETTLED_PX` of each other. The refinement proper then starts from the
settled lines and takes its decisions once, the same from any start.
"""

from __future__ import annotations

import numpy as np

from .sampling import Runs, crossings, profile_centroids, remap_response

__all__ = ["SETTLED_PX", "distinct_lines", "settle_lines"]

#: A line has settled when it moves by no more than this (pixels of the image
#: settled on) anywhere along its stroke between two passes; its later passes
#: are skipped. Above the float32 profiles' floor: a settled line at 1920x1080
#: still moves by ~1.5e-5 px from pass to pass.
SETTLED_PX = 5e-5
#: A line still moving by more than this after the last pass has not settled.
UNSETTLED_PX = 1e-2
#: A profile's weight rises from 0 to 1 as its peak goes from LOW to HIGH times
#: the line's level (the peak-weighted mean peak).
PEAK_LOW, PEAK_HIGH = 0.25, 0.55
#: Tukey's biweight cut, in robust sigmas of the line's offsets.
BIWEIGHT_CUT = 4.5


def _profiles(response, origin, t, gid, s, offs):
    """Every line's profiles, (2h + 1, P): profile p at origin + s t of its line,
    pixel o at offset offs[o] along the normal; one bilinear remap for all lines
    (a warp per line costs ~40 us of set-up each, 7 ms a frame at 1080p)."""
    o = offs[:, None]
    tx, ty = t[gid, 0], t[gid, 1]
    bx = (origin[gid, 0] + s * tx).astype(np.float32)
    by = (origin[gid, 1] + s * ty).astype(np.float32)
    mx = bx[None, :] - o * ty.astype(np.float32)[None, :]
    my = by[None, :] + o * tx.astype(np.float32)[None, :]
    return remap_response(response, mx, my)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 for x <= 0, 1 for x >= 1, 3x^2 - 2x^3 between (C1 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _span_in_image(foot, t, W, H, margin):
    """The interval of u with foot + u t inside [margin, W-1-margin] x
    [margin, H-1-margin] (per line; empty where lo > hi)."""
    lo = np.full(len(foot), -np.inf)
    hi = np.full(len(foot), np.inf)
    for k, size in ((0, W), (1, H)):
        a, b = margin - foot[:, k], size - 1 - margin - foot[:, k]
        tk = t[:, k]
        with np.errstate(divide="ignore", invalid="ignore"):
            u1, u2 = a / tk, b / tk
        par = np.abs(tk) < 1e-12
        inside = (a <= 0) & (b >= 0)
        lo = np.where(
            par, np.where(inside, lo, np.inf), np.maximum(lo, np.minimum(u1, u2))
        )
        hi = np.where(
            par, np.where(inside, hi, -np.inf), np.minimum(hi, np.maximum(u1, u2))
        )
    return lo, hi


def _crossing_weights(n_i, start, step, anchor, t, crossing, h, width):
    """Per profile, a weight falling smoothly to 0 within a crossing's mask (the
    half-widths of :func:`.sampling.crossings`, plus a 2-pixel ramp)."""
    s_c, margin, valid = crossings(anchor, t, crossing, h, width)
    w = np.ones(int(n_i.sum()))
    ll, kk = np.nonzero(valid & (n_i > 0)[:, None])
    if len(ll) == 0:
        return w
    c, m = s_c[ll, kk], margin[ll, kk] + 2.0
    j_lo = np.maximum(np.ceil((c - m) / step), 0)
    j_hi = np.minimum(np.floor((c + m) / step), n_i[ll] - 1)
    cnt = np.maximum(j_hi - j_lo + 1, 0).astype(int)
    if cnt.sum() == 0:
        return w
    pair = np.repeat(np.arange(len(ll)), cnt)
    j = j_lo[pair] + (np.arange(len(pair)) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    dist = np.abs(j * step - c[pair]) - margin[ll, kk][pair]
    # per profile the least weight of the crossings near it (w starts at 1)
    idx = start[ll][pair] + j.astype(int)
    order = np.argsort(idx, kind="stable")
    idx, val = idx[order], _smoothstep(dist / 2.0)[order]
    first = np.flatnonzero(np.concatenate(([True], idx[1:] != idx[:-1])))
    w[idx[first]] = np.minimum.reduceat(val, first)
    return w


def _runs_of(on, gid):
    """Run-length encoding of ``on`` within each line: per profile its run's
    number; per run its first profile, size, value and line."""
    n = len(on)
    brk = np.ones(n, dtype=bool)
    if n > 1:
        brk[1:] = (gid[1:] != gid[:-1]) | (on[1:] != on[:-1])
    run = np.cumsum(brk) - 1
    first = np.flatnonzero(brk)
    size = np.empty_like(first)
    size[:-1] = first[1:] - first[:-1]
    size[-1:] = n - first[-1:]
    return run, first, size, on[first], gid[first]


def _longest_runs(on, gid, L, *, bridge: int = 3):
    """Per line, the mask of its longest run of ``on`` profiles, gaps of up to
    ``bridge`` profiles between two ``on`` runs bridged (a dip of the stroke's
    contrast, noise on a faint stretch, does not cut the stroke in two)."""
    run, first, size, val, rgid = _runs_of(on, gid)
    inner = np.zeros(len(first), dtype=bool)
    if len(first) > 2:
        inner[1:-1] = (rgid[:-2] == rgid[1:-1]) & (rgid[2:] == rgid[1:-1])
    gap = (~val) & inner & (size <= bridge)
    joined = on | gap[run]
    run, first, size, val, rgid = _runs_of(joined, gid)
    score = np.where(val, size, 0)
    best = np.full(L, -1)
    # per line the first of its longest runs (runs are in order: keep the first max)
    order = np.lexsort((np.arange(len(first))[::-1], score, rgid))
    ro = rgid[order]
    last_of_line = np.ones(len(ro), dtype=bool)
    last_of_line[:-1] = ro[1:] != ro[:-1]
    pick = order[last_of_line]
    best[rgid[pick]] = np.where(score[pick] > 0, pick, -1)
    return (run == best[gid]) & on


def _weighted_line_fit(s, c, w, runs):
    """Per line, the weighted least-squares fit c = a + b s (a, b; and the
    weight sums), with the fit's robust scale."""
    sw = runs.sum(w)
    sws = runs.sum(w * s)
    swc = runs.sum(w * c)
    swss = runs.sum(w * s * s)
    swsc = runs.sum(w * s * c)
    safe = np.where(sw > 0, sw, 1.0)
    sbar, cbar = sws / safe, swc / safe
    var_s = swss / safe - sbar * sbar
    cov = swsc / safe - sbar * cbar
    b = np.where(var_s > 1e-9, cov / np.where(var_s > 1e-9, var_s, 1.0), 0.0)
    a = cbar - b * sbar
    return a, b, sw


def settle_lines(
    response: np.ndarray,
    lines: np.ndarray,
    *,
    half_window_px: int,
    stroke_width_px: float,
    step_px: float = 4.0,
    dark: bool = False,
    max_passes: int = 10,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Move lines onto the strokes' fixed point (see the module docstring).

    Args:
        response (ndarray (H, W) float32): the ridge response (or the grey image
            with ``dark``).
        lines (ndarray (L, 2, 2)): starts (pixels), within a few pixels of the
            strokes.
        half_window_px (int): profile half-length.
        stroke_width_px (float): stroke width, for the crossings' masks.
        step_px (float): profile spacing. Defaults to 4.
        dark (bool): the strokes are the response's minima. Defaults to False.
        max_passes (int): cap of the passes. Defaults to 10.

    Returns:
        tuple: (settled lines (L, 2, 2), their end points the span of the
        stroke's longest weighted run; which settled (L,) bool; passes made).
    """
    H, W = response.shape
    cur = np.array(lines, dtype=float).reshape(-1, 2, 2)
    L = len(cur)
    h = int(half_window_px)
    offs = np.arange(-h, h + 1, dtype=np.float32)
    centre = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    alive = np.ones(L, dtype=bool)
    # lines still moving; a line that has settled stays where it is (and still
    # masks the others' crossings)
    active = np.ones(L, dtype=bool)
    last = np.full(L, np.inf)
    passes = 0
    for passes in range(1, max_passes + 1):  # noqa: B007 (returned)
        d = cur[:, 1] - cur[:, 0]
        length = np.linalg.norm(d, axis=1)
        alive &= length > 1e-6
        t = d / np.maximum(length, 1e-12)[:, None]
        foot = cur[:, 0] + ((centre - cur[:, 0]) * t).sum(axis=1)[:, None] * t
        lo, hi = _span_in_image(foot, t, W, H, h + 1.0)
        k_lo = np.ceil(np.where(np.isfinite(lo), lo, 0.0) / step_px)
        k_hi = np.floor(np.where(np.isfinite(hi), hi, -1.0) / step_px)
        n_i = np.where(alive & (k_hi >= k_lo), k_hi - k_lo + 1, 0).astype(int)
        alive &= n_i >= 5
        n_i = np.where(alive & active, n_i, 0)
        if not (alive & active).any():
            break
        origin = foot + (k_lo * step_px)[:, None] * t
        anchor = np.stack([origin, origin + t], axis=1)
        gid = np.repeat(np.arange(L), n_i)
        start = np.cumsum(n_i) - n_i
        s = (np.arange(len(gid)) - start[gid]) * step_px
        prof = _profiles(response, origin, t, gid, s, offs)
        wts, _, ok, c = profile_centroids(prof, offs, dark)
        peak = np.where(ok, wts.max(axis=0), 0.0).astype(float)
        runs = Runs(gid, L)
        level = runs.sum(peak * peak) / np.maximum(runs.sum(peak), 1e-30)
        lvl = runs.spread(np.where(level > 0, level, np.inf))
        w = _smoothstep((peak / lvl - PEAK_LOW) / (PEAK_HIGH - PEAK_LOW))
        w *= _smoothstep(h - 1.0 - np.abs(c))
        crossing = cur[alive]
        w_x = _crossing_weights(
            n_i, start, step_px, anchor, t, crossing, h, stroke_width_px
        )
        # the stroke: the longest run of profiles that weigh or sit at a crossing
        stroke = _longest_runs((w > 0) | (w_x < 1), gid, L)
        w = np.where(stroke, w * w_x, 0.0)
        c = c.astype(float)
        a, b, sw = _weighted_line_fit(s, c, w, runs)
        r = c - runs.spread(a) - runs.spread(b) * s
        scale = np.sqrt(runs.sum(w * r * r) / np.maximum(sw, 1e-30))
        z = r / (BIWEIGHT_CUT * np.maximum(runs.spread(scale), 1e-6))
        w_r = np.where(np.abs(z) < 1, (1 - z * z) ** 2, 0.0)
        a, b, sw = _weighted_line_fit(s, c, w * w_r, runs)
        n_used = runs.sum(((w * w_r) > 0).astype(float))
        alive &= ~active | (n_used >= 5)
        # the corrected line c = a + b s, between the stroke's ends
        used = stroke & (w * w_r > 0)
        s_lo = np.full(L, np.nan)
        s_hi = np.full(L, np.nan)
        if used.any():
            # per line the first and last used profile (s rises along a line)
            g_u, s_u = gid[used], s[used]
            edge = g_u[1:] != g_u[:-1]
            s_lo[g_u[np.r_[True, edge]]] = s_u[np.r_[True, edge]]
            s_hi[g_u[np.r_[edge, True]]] = s_u[np.r_[edge, True]]
        nu = np.stack([-t[:, 1], t[:, 0]], axis=1)
        ends = np.stack([s_lo, s_hi], axis=1)  # (L, 2)
        off = a[:, None] + b[:, None] * ends
        new = (
            origin[:, None, :]
            + ends[..., None] * t[:, None, :]
            + off[..., None] * nu[:, None, :]
        )
        upd = alive & active & np.all(np.isfinite(new), axis=(1, 2))
        alive &= ~active | upd
        moved = np.where(upd, np.abs(off).max(axis=1), 0.0)
        cur[upd] = new[upd]
        last = np.where(upd, moved, last)
        active &= moved > SETTLED_PX
        if not (alive & active).any():
            break
    # a line still moving by a hundredth of a pixel after max_passes found no
    # stroke to settle on (a settling line moves by less than SETTLED_PX, or by
    # the profiles' float32 rounding)
    alive &= ~active | (last <= UNSETTLED_PX)
    return cur, alive, passes


def distinct_lines(
    lines: np.ndarray, alive: np.ndarray, *, distance_px: float = 0.5
) -> np.ndarray:
    """Settled candidates that lie on one stroke: per line the index of the
    first live line whose ends are all within ``distance_px`` of it (itself if
    none), -1 for lines that did not settle. Candidates of one stroke settle
    onto the same fixed point, so they agree far more closely than this."""
    lines = np.asarray(lines, dtype=float)
    L = len(lines)
    rep = np.where(np.asarray(alive), np.arange(L), -1)
    live = np.flatnonzero(rep >= 0)
    if len(live) < 2:
        return rep
    q = lines[live]
    d = q[:, 1] - q[:, 0]
    n = (
        np.stack([-d[:, 1], d[:, 0]], axis=1)
        / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    )
    # dist[i, j]: the largest distance of line i's ends from line j
    dist = np.abs(
        np.einsum("iex,jx->ije", q, n)
        - np.einsum("jx,jx->j", q[:, 0], n)[None, :, None]
    ).max(axis=2)
    close = (dist < distance_px) & (dist.T < distance_px)
    for a in range(len(live)):
        b = int(np.argmax(close[a]))  # the first close line (itself at the latest)
        rep[live[a]] = live[b] if rep[live[b]] == live[b] else rep[live[b]]
    return rep
