"""Focal length from two vanishing points at a known angle (eq. 10-12) and its
variance (eq. 14), iterated on the tentative focal length.

The two families of fitted lines give two vanishing points m, m' (N-vectors defined
with a tentative f). Eq. 12 is solved for s = (f_hat / f)^2 in the division-free form

    s^2 u v sin^2 a + s (2 A T - cos^2 a (Q v + R u)) + A^2 - Q R cos^2 a = 0

with A = m1 m1' + m2 m2', T = m3 m3', Q = m1^2 + m2^2, R = m1'^2 + m2'^2,
u = m3^2, v = m3'^2. Of its two
roots the one is kept for which the scene directions (m, m' oriented away from the
camera, m3 >= 0) make the angle a rather than pi - a (both sides of eq. 11 have the
same sign). The weights of the vanishing-point fits depend on f, so f <- f_hat is
repeated until it settles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .nvector import CovarianceModel, LineGeometry
from .vanishing import VanishingPoint, renormalize


def focal_from_vanishing_points(
    m1: np.ndarray, m2: np.ndarray, focal_length_px, angle_rad: float
) -> np.ndarray:
    """Solve eq. 12 for the focal length.

    Args:
        m1 (ndarray (..., 3)): N-vector of the first vanishing point (tentative f).
        m2 (ndarray (..., 3)): N-vector of the second vanishing point.
        focal_length_px (float | ndarray (...)): the tentative f that defines them.
        angle_rad (float): angle between the two scene directions, in (0, pi).

    Returns:
        ndarray (...): f_hat in pixels; NaN where no positive root gives the angle.
    """
    m1 = np.where(np.asarray(m1)[..., 2:3] < 0, -np.asarray(m1), np.asarray(m1))
    m2 = np.where(np.asarray(m2)[..., 2:3] < 0, -np.asarray(m2), np.asarray(m2))
    f = np.asarray(focal_length_px, dtype=float)
    ca = math.cos(angle_rad)
    c2, s2 = ca * ca, math.sin(angle_rad) ** 2
    a = m1[..., 0] * m2[..., 0] + m1[..., 1] * m2[..., 1]
    t = m1[..., 2] * m2[..., 2]
    q = m1[..., 0] ** 2 + m1[..., 1] ** 2
    r = m2[..., 0] ** 2 + m2[..., 1] ** 2
    u, v = m1[..., 2] ** 2, m2[..., 2] ** 2
    qa = u * v * s2
    qb = 2.0 * a * t - c2 * (q * v + r * u)
    qc = a * a - c2 * q * r
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
        roots = np.stack([(-qb + disc) / (2 * qa), (-qb - disc) / (2 * qa)], axis=-1)
        lin = -qc / qb  # qa -> 0 (one vanishing point at infinity)
        roots = np.where((np.abs(qa) < 1e-300)[..., None], lin[..., None], roots)
        cos_fit = (a[..., None] + roots * t[..., None]) / np.sqrt(
            (q[..., None] + roots * u[..., None])
            * (r[..., None] + roots * v[..., None])
        )
        bad = ~(roots > 0) | ~np.isfinite(cos_fit)
        err = np.where(bad, np.inf, np.abs(cos_fit - ca))
        second = err[..., 1] < err[..., 0]  # the root that fits the angle
        s = np.where(second, roots[..., 1], roots[..., 0])
        ok = np.where(second, err[..., 1], err[..., 0]) < 1e-6 + 1e-3 * (abs(ca) < 1e-9)
    if abs(ca) < 1e-12:  # double root s = -A / T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -a / t
        ok = np.isfinite(s) & (s > 0)
    return np.where(ok, f * np.sqrt(np.where(ok, s, 1.0)), np.nan)


def focal_variance(
    m1: np.ndarray,
    cov1: np.ndarray,
    m2: np.ndarray,
    cov2: np.ndarray,
    focal_length_px,
    angle_rad: float,
) -> np.ndarray:
    """V[f] by eq. 14 (m, m' defined with f = the estimate itself).

    Args:
        m1 (ndarray (..., 3)): first vanishing point N-vector.
        cov1 (ndarray (..., 3, 3)): its covariance V[m].
        m2 (ndarray (..., 3)): second vanishing point N-vector.
        cov2 (ndarray (..., 3, 3)): V[m'].
        focal_length_px (float | ndarray): f (pixels).
        angle_rad (float): angle between the scene directions.

    Returns:
        ndarray (...): V[f] in pixels^2 (inf where the denominator vanishes).
    """
    m1 = np.where(np.asarray(m1)[..., 2:3] < 0, -np.asarray(m1), np.asarray(m1))
    m2 = np.where(np.asarray(m2)[..., 2:3] < 0, -np.asarray(m2), np.asarray(m2))
    f = np.asarray(focal_length_px, dtype=float)
    num = np.einsum("...i,...ij,...j->...", m2, cov1, m2) + np.einsum(
        "...i,...ij,...j->...", m1, cov2, m1
    )
    den = 2 * m1[..., 2] * m2[..., 2] - (m1[..., 2] ** 2 + m2[..., 2] ** 2) * math.cos(
        angle_rad
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        return f * f * num / (den * den)


def noise_levels(est: FocalEstimate, counts) -> np.ndarray:
    """Per family, renormalization's unbiased estimate of the lines' noise level
    relative to the kappa their weights used: c N / (N - 2) (section 4: the
    scatter of the lines about their vanishing point; mean 1 when kappa is right).

    Args:
        est (FocalEstimate): the estimate (batched or not).
        counts (array-like (..., 2)): lines per family.

    Returns:
        ndarray (..., 2): the levels (1 where N <= 2 or c <= 0: nothing to measure).
    """
    c = np.stack([np.asarray(vp.c, dtype=float) for vp in est.vanishing], axis=-1)
    n = np.broadcast_to(np.asarray(counts, dtype=float), c.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        level = c * n / (n - 2)
    return np.where((n > 2) & (c > 0), level, 1.0)


def family_variance_shares(est: FocalEstimate, angle_rad: float) -> np.ndarray:
    """Each family's share of V[f] (eq. 14 is a sum of one term per family).

    Returns:
        ndarray (..., 2): shares summing to 1.
    """
    m1, m2 = est.vanishing[0].m, est.vanishing[1].m
    zero = np.zeros_like(np.asarray(est.vanishing[0].cov, dtype=float))
    f = est.focal_length_px
    a = np.stack(
        [
            focal_variance(m1, est.vanishing[0].cov, m2, zero, f, angle_rad),
            focal_variance(m1, zero, m2, est.vanishing[1].cov, f, angle_rad),
        ],
        axis=-1,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        return a / a.sum(axis=-1, keepdims=True)


def satterthwaite_dof(est: FocalEstimate, levels, counts, angle_rad: float):
    """Degrees of freedom of V[f] = V_1 s_1 + V_2 s_2 when each family's noise level
    s_k is estimated from N_k - 2 degrees of freedom (Welch-Satterthwaite:
    (sum a_k)^2 / sum a_k^2 / nu_k with a_k = V_k s_k).

    Returns:
        ndarray (...): the degrees of freedom (inf where they are not defined).
    """
    a = family_variance_shares(est, angle_rad) * np.asarray(levels, dtype=float)
    nu = np.broadcast_to(np.asarray(counts, dtype=float) - 2.0, a.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        dof = a.sum(axis=-1) ** 2 / np.sum(a * a / nu, axis=-1)
    ok = np.all(np.isfinite(a), axis=-1) & np.all(nu > 0, axis=-1) & np.isfinite(dof)
    return np.where(ok, dof, np.inf)


def renormalized_std(est: FocalEstimate, counts, angle_rad: float):
    """sigma_f with each family's V[m] scaled by its :func:`noise_levels`, and the
    degrees of freedom of that sigma (:func:`satterthwaite_dof`).

    Returns:
        tuple[ndarray (...), ndarray (..., 2), ndarray (...)]: sigma_f (pixels),
        the levels and the degrees of freedom.
    """
    levels = noise_levels(est, counts)
    var = focal_variance(
        est.vanishing[0].m,
        est.vanishing[0].cov * levels[..., 0, None, None],
        est.vanishing[1].m,
        est.vanishing[1].cov * levels[..., 1, None, None],
        est.focal_length_px,
        angle_rad,
    )
    return np.sqrt(var), levels, satterthwaite_dof(est, levels, counts, angle_rad)


def observability_denominator(m1: np.ndarray, m2: np.ndarray, angle_rad: float):
    """2 m3 m3' - (m3^2 + m3'^2) cos a, the denominator of eq. 13-14 (0: f is not
    observable, e.g. both vanishing points at infinity)."""
    m1 = np.abs(np.asarray(m1)[..., 2])
    m2 = np.abs(np.asarray(m2)[..., 2])
    return 2 * m1 * m2 - (m1**2 + m2**2) * math.cos(angle_rad)


@dataclass(frozen=True)
class LineSet:
    """One family of fitted image lines (arrays may carry leading batch axes).

    Attributes:
        midpoints (ndarray (..., N, 2)): segment midpoints (pixels).
        directions (ndarray (..., N, 2)): unit directions.
        lengths (ndarray (..., N)): segment lengths w (pixels).
        mask (ndarray (..., N) of bool | None): which entries are real lines.
        offset_lengths (ndarray (..., N) | None): n / rho of each line, for the
            offset term of eq. 2 when its points have gaps. Defaults to lengths.
    """

    midpoints: np.ndarray
    directions: np.ndarray
    lengths: np.ndarray
    mask: np.ndarray | None = None
    offset_lengths: np.ndarray | None = None

    @classmethod
    def from_segments(cls, segments: np.ndarray) -> LineSet:
        """From end points (..., N, 2, 2) in pixels."""
        seg = np.asarray(segments, dtype=float)
        d = seg[..., 1, :] - seg[..., 0, :]
        length = np.linalg.norm(d, axis=-1)
        return cls(seg.mean(axis=-2), d / length[..., None], length)


@dataclass(frozen=True)
class FocalEstimate:
    """Result of :func:`estimate_focal` (arrays carry the batch axes).

    Attributes:
        focal_length_px (ndarray (...)): f_hat.
        variance_px2 (ndarray (...)): V[f] by eq. 14.
        vanishing (tuple[VanishingPoint, VanishingPoint]): both vanishing points,
            defined with the last tentative f (within the tolerance of f_hat).
        iterations (int): iterations of f <- f_hat.
        converged (ndarray (...) of bool): whether f settled.
    """

    focal_length_px: np.ndarray
    variance_px2: np.ndarray
    vanishing: tuple[VanishingPoint, VanishingPoint]
    iterations: int
    converged: np.ndarray

    @property
    def std_px(self) -> np.ndarray:
        """sqrt(V[f]) in pixels."""
        return np.sqrt(self.variance_px2)


def estimate_focal(
    families: tuple[LineSet, LineSet],
    *,
    angle_rad: float,
    principal_point,
    kappa,
    initial_focal_px,
    covariance_model: CovarianceModel = CovarianceModel.PAPER,
    max_iterations: int = 50,
    tolerance: float = 1e-9,
) -> FocalEstimate:
    """Steps 2-6 of the appendix, iterated on the tentative focal length.

    Args:
        families (tuple[LineSet, LineSet]): the two families of fitted lines.
        angle_rad (float): angle between the families in the scene.
        principal_point (array-like (2,)): (cx, cy) pixels.
        kappa (float | ndarray (...)): image resolution eps^2 / rho.
        initial_focal_px (float | ndarray (...)): starting f.
        covariance_model (CovarianceModel): V[n] model. Defaults to ``PAPER``.
        max_iterations (int): f <- f_hat iterations at most. Defaults to 50.
        tolerance (float): relative change of f that ends the iteration.
            Defaults to 1e-9.

    Returns:
        FocalEstimate: f_hat, V[f], the vanishing points and the iteration count.
    """
    f = np.asarray(initial_focal_px, dtype=float).copy()
    kappa = np.asarray(kappa, dtype=float)[..., None, None]
    # both families as one batch (axis -2 of the lines: family), what does not
    # depend on f computed once
    both, mask, counts = _stack_families(families)
    lines = LineGeometry(
        both.midpoints,
        both.directions,
        principal_point,
        both.lengths,
        both.offset_lengths,
    )
    it = 0
    converged = np.zeros(f.shape, dtype=bool)
    vp = None
    for it in range(1, max_iterations + 1):  # noqa: B007
        vp = _fit_lines(lines, mask, f, kappa, covariance_model, vp)
        f_hat = focal_from_vanishing_points(
            vp.m[..., 0, :], vp.m[..., 1, :], f, angle_rad
        )
        bad = ~np.isfinite(f_hat)
        step = np.abs(f_hat - f) / np.maximum(f, 1e-12)
        converged = (step <= tolerance) & ~bad
        if np.all(converged | bad):
            break  # settled: the fit at f is the one at f_hat to the tolerance
        f = np.where(bad, f, f_hat)
    else:  # not settled: the covariances at the last f
        vp = _fit_lines(lines, mask, f, kappa, covariance_model, vp)
        f_hat = focal_from_vanishing_points(
            vp.m[..., 0, :], vp.m[..., 1, :], f, angle_rad
        )
    vps = tuple(_family(vp, k, n) for k, n in enumerate(counts))
    var = focal_variance(vps[0].m, vps[0].cov, vps[1].m, vps[1].cov, f, angle_rad)
    return FocalEstimate(
        focal_length_px=f_hat,
        variance_px2=var,
        vanishing=vps,
        iterations=it,
        converged=converged & np.isfinite(f_hat),
    )


def _stack_families(
    families: tuple[LineSet, LineSet],
) -> tuple[LineSet, np.ndarray | None, tuple[int, int]]:
    """Both families as one :class:`LineSet` with a family axis before the
    lines' (the shorter one padded with copies of its first line, masked out).

    Returns:
        tuple: the stacked lines (..., 2, N), their mask (None if all are
        real lines) and each family's number of lines.
    """
    counts = tuple(np.shape(fam.lengths)[-1] for fam in families)
    size = max(counts)
    batch = np.broadcast_shapes(*(np.shape(fam.lengths)[:-1] for fam in families))

    def stacked(parts, tail=()):
        out = []
        for x, n in zip(parts, counts, strict=True):
            x = np.asarray(x)
            if x.shape != (*batch, n, *tail):
                x = np.broadcast_to(x, (*batch, n, *tail))
            if n < size:
                pick = np.concatenate([np.arange(n), np.zeros(size - n, dtype=int)])
                x = np.take(x, pick, axis=len(batch))
            out.append(x)
        return np.stack(out, axis=len(batch))

    mask = None
    if any(fam.mask is not None for fam in families) or counts[0] != counts[1]:
        masks = [
            np.ones(np.shape(fam.lengths), dtype=bool) if fam.mask is None else fam.mask
            for fam in families
        ]
        mask = stacked(masks) & (np.arange(size) < np.array(counts)[:, None])
    both = LineSet(
        stacked([fam.midpoints for fam in families], (2,)),
        stacked([fam.directions for fam in families], (2,)),
        stacked([fam.lengths for fam in families]),
        offset_lengths=stacked(
            [
                fam.lengths if fam.offset_lengths is None else fam.offset_lengths
                for fam in families
            ]
        ),
    )
    return both, (None if mask is None or mask.all() else mask), counts


def _fit_lines(
    lines: LineGeometry, mask, f, kappa, model, start=None
) -> VanishingPoint:
    """Steps 2-4 of the appendix at the tentative f: the lines' N-vectors, their
    V[n] (eq. 2) and the vanishing point by renormalization, for each family
    (axis -2 of ``lines``) at once; f (...) and kappa (..., 1, 1)."""
    fb = np.asarray(f, dtype=float)[..., None, None]
    n = lines.nvectors(fb)
    cov = lines.covariances(fb, kappa, model)
    return renormalize(n, cov, mask=mask, start=start)


def _family(vp: VanishingPoint, k: int, count: int) -> VanishingPoint:
    """Family ``k``'s vanishing point of a stacked fit (its ``count`` lines)."""
    return VanishingPoint(
        m=vp.m[..., k, :],
        cov=vp.cov[..., k, :, :],
        c=vp.c[..., k],
        weights=vp.weights[..., k, :count],
        iterations=vp.iterations,
    )


def predict_focal_std(
    segments,
    *,
    focal_length_px: float,
    principal_point,
    angle_deg: float,
    kappa: float,
    covariance_model: CovarianceModel = CovarianceModel.PAPER,
) -> float:
    """Predicted sqrt(V[f]) for noise-free image segments of the two families.

    Eq. 2 gives V[n] of each true line, eq. 5 the optimal weights at the true
    vanishing point, eq. 7-8 V[m] from the moment matrix, eq. 14 V[f].

    Args:
        segments (list of two ndarray (n, 2, 2)): each family's segments as end
            points in pixels.
        focal_length_px (float): true focal length (pixels).
        principal_point (array-like (2,)): (cx, cy) pixels.
        angle_deg (float): angle between the families on the plate (degrees).
        kappa (float): image resolution eps^2 / rho.
        covariance_model (CovarianceModel): V[n] model. Defaults to ``PAPER``.

    Returns:
        float: the predicted standard deviation of f_hat (pixels).
    """
    fams = [LineSet.from_segments(np.asarray(s, dtype=float)) for s in segments]
    both, mask, counts = _stack_families(fams)
    lines = LineGeometry(both.midpoints, both.directions, principal_point, both.lengths)
    kb = np.asarray(kappa, dtype=float)[..., None, None]
    vp = _fit_lines(lines, mask, focal_length_px, kb, covariance_model)
    vps = [_family(vp, k, n) for k, n in enumerate(counts)]
    var = focal_variance(
        vps[0].m,
        vps[0].cov,
        vps[1].m,
        vps[1].cov,
        focal_length_px,
        math.radians(angle_deg),
    )
    return float(np.sqrt(var))
