"""Plumb-line estimate of radial lens distortion, and f when the distortion is
normalised by f itself.

Points that lie on physically straight lines (stroke centre points, rows and columns
of checkerboard corners) must lie on straight lines once undistorted. The
coefficients (:class:`.distortion.Distortion`) minimise the sum of squared distances
of the undistorted points from their total-least-squares lines (the lines are
eliminated: variable projection), each distance divided by the local scale of the
undistortion map so that residuals are in *distorted-image* pixels, where the noise
is. Standard errors come from the Jacobian and the residual variance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from ..camera import (
    COEFFICIENT_NAMES,
    FREE_COEFFICIENTS,
    Distortion,
    DistortionModel,
    as_principal_point,
    division_undistort,
    undistort_normalised,
)
from ..core import InputError, NotObservableError, propagate_variance


# ----------------------------------------------------------------- plumb line
def _stack_sets(
    point_sets: Sequence[np.ndarray], min_points: int
) -> tuple[np.ndarray, np.ndarray, int]:
    pts, idx = [], []
    for arr in point_sets:
        a = np.asarray(arr, dtype=float).reshape(-1, 2)
        a = a[np.all(np.isfinite(a), axis=1)]
        if len(a) < min_points:
            continue
        idx.append(np.full(len(a), len(pts)))
        pts.append(a)
    if len(pts) < 2:
        raise NotObservableError(
            f"plumb-line distortion needs at least two straight lines of "
            f">= {min_points} points, got {len(pts)}"
        )
    return np.concatenate(pts), np.concatenate(idx), len(pts)


def _line_distances(
    u: np.ndarray, idx: np.ndarray, n_sets: int
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of points from their set's total-least-squares line, and the
    unit normals (N, 2) of those lines per point."""
    cnt = np.bincount(idx, minlength=n_sets)
    mx = np.bincount(idx, u[:, 0], n_sets) / cnt
    my = np.bincount(idx, u[:, 1], n_sets) / cnt
    dx = u[:, 0] - mx[idx]
    dy = u[:, 1] - my[idx]
    sxx = np.bincount(idx, dx * dx, n_sets)
    syy = np.bincount(idx, dy * dy, n_sets)
    sxy = np.bincount(idx, dx * dy, n_sets)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the line
    nx, ny = -np.sin(theta), np.cos(theta)
    return dx * nx[idx] + dy * ny[idx], np.column_stack([nx[idx], ny[idx]])


def plumb_line_residuals(
    point_sets: Sequence[np.ndarray],
    distortion: Distortion,
    *,
    principal_point: Sequence[float],
    focal_length_px: float | None = None,
    min_points: int = 3,
) -> np.ndarray:
    """Distances (distorted-image pixels) of the undistorted points of each set from
    that set's best-fit straight line.

    Args:
        point_sets (list[ndarray (n_i, 2)]): observed points, one array per
            physically straight line.
        distortion (Distortion): the model to undistort with.
        principal_point (tuple[float, float]): (cx, cy) pixels.
        focal_length_px (float | None): normaliser if the distortion has no
            reference focal length. Defaults to None.
        min_points (int): sets with fewer points are ignored. Defaults to 3.

    Returns:
        ndarray (N,): signed distances, concatenated over the sets used.
    """
    pts, idx, n_sets = _stack_sets(point_sets, min_points)
    c = as_principal_point(principal_point)
    s = distortion.scale(focal_length_px)
    return _residuals(
        distortion.coefficients, pts, idx, n_sets, c, s, division=distortion.division
    )


def _residuals(
    coef: np.ndarray,
    pts: np.ndarray,
    idx: np.ndarray,
    n_sets: int,
    c: np.ndarray,
    s: float,
    cache: dict | None = None,
    *,
    division: bool = False,
) -> np.ndarray:
    if division:
        x, y, ja, jb, jd, ok = division_undistort(
            float(coef[0]), (pts[:, 0] - c[0]) / s, (pts[:, 1] - c[1]) / s
        )
        if not ok.all():
            return np.full(len(pts), 1e6)  # the model folds over inside the data
        dist, nrm = _line_distances(np.column_stack([x, y]) * s, idx, n_sets)
        # image noise delta moves the distance by n^T J_u delta (J_u symmetric)
        gx = ja * nrm[:, 0] + jb * nrm[:, 1]
        gy = jb * nrm[:, 0] + jd * nrm[:, 1]
        return dist / np.hypot(gx, gy)
    start = None if cache is None else cache.get("xy")
    x, y, a, b, d, ok = undistort_normalised(
        coef,
        (pts[:, 0] - c[0]) / s,
        (pts[:, 1] - c[1]) / s,
        tol=1e-9,
        max_iter=30,
        start=start,
    )
    if not ok.all():
        if start is not None:  # retry from the cold start before giving up
            return _residuals(coef, pts, idx, n_sets, c, s)
        return np.full(len(pts), 1e6)  # the model folds over inside the data
    if cache is not None:
        cache["xy"] = (x, y)
    dist, nrm = _line_distances(np.column_stack([x, y]) * s, idx, n_sets)
    # Undistortion Jacobian J_u = J_f^-1; noise delta in the image moves the distance
    # by n^T J_u delta, so divide by |J_u^T n| = |J_f^-T n| to get image pixels.
    det = a * d - b * b
    gx = (d * nrm[:, 0] - b * nrm[:, 1]) / det
    gy = (a * nrm[:, 1] - b * nrm[:, 0]) / det
    return dist / np.hypot(gx, gy)


def estimate_radial_distortion(
    point_sets: Sequence[np.ndarray],
    *,
    principal_point: Sequence[float],
    scale_px: float,
    model: DistortionModel | str = DistortionModel.K1,
    fixed: Distortion | None = None,
    min_points: int = 3,
    max_relative_std: float = 1.0,
    max_points: int | None = 10_000,
    reject_outliers: bool = True,
) -> Distortion:
    """Plumb-line estimate of radial distortion (k1, optionally k2).

    Minimises the squared distances of the undistorted points from their best-fit
    lines (lines eliminated), with ``scipy.optimize.least_squares``. Standard errors:
    cov = sigma^2 (J^T J)^-1, sigma^2 = RSS / (N - 2 L - p) (N points, L lines,
    p coefficients).

    Args:
        point_sets (list[ndarray (n_i, 2)]): observed (distorted) pixel points, one
            array per physically straight line: stroke centre points, a
            checkerboard's corner rows and columns. NaN rows are dropped.
        principal_point (tuple[float, float]): (cx, cy) pixels, the distortion
            centre.
        scale_px (float): normaliser s (pixels) of the returned coefficients; any
            value of the order of the focal length (a guess is fine — the estimate
            is a pixel map; re-express it with :meth:`Distortion.with_reference_focal`).
        model (DistortionModel): ``"k1"`` or ``"k1k2"``. Defaults to ``"k1"``.
        fixed (Distortion | None): values for the coefficients not estimated
            (normalised by ``scale_px``). Defaults to None (zeros).
        min_points (int): sets with fewer points are ignored. Defaults to 3.
        max_points (int | None): thin every set evenly (keeping its ends) so that
            at most about this many points are used in all (for speed; the
            standard errors are those of the points used, and points from
            neighbouring, overlapping image profiles are correlated anyway).
            None: use all. Defaults to 10 000.
        reject_outliers (bool): after a first fit, drop points more than 5 robust
            sigmas off their line and whole sets whose RMS is more than 4x the
            median set's, then refit (up to 3 times). Defaults to True.
        max_relative_std (float): refuse if a freed coefficient's standard error
            exceeds this fraction of the image-corner displacement it causes,
            relative to the frame scale (see Raises). Defaults to 1.

    Returns:
        Distortion: coefficients, ``std`` and ``cov`` (zeros for fixed ones),
        ``reference_focal_px = scale_px``.

    Raises:
        NotObservableError: fewer than two usable lines, or the lines do not
            constrain the distortion (e.g. all through the principal point), or the
            redundancy is too small.
    """
    model = DistortionModel(str(model))
    free = list(FREE_COEFFICIENTS[model])
    division = model is DistortionModel.DIVISION
    sets = _thinned_sets(point_sets, min_points, max_points)
    c = as_principal_point(principal_point)
    s = float(scale_px)
    if not s > 0:
        raise InputError("scale_px must be positive")
    base = (
        np.zeros(5)
        if fixed is None or bool(fixed.division) != division
        else fixed.coefficients.copy()
    )
    x0 = base[free]
    for _round in range(4 if reject_outliers else 1):
        fit = _PlumbFit(sets, min_points, base, free, c, s, division, x0)
        x0 = fit.res.x
        if not reject_outliers:
            break
        sets, changed = _without_outliers(sets, fit.res.fun, min_points)
        if not changed:
            break
    cov_free = _checked_covariance(fit, free, s, max_relative_std)
    coef = base.copy()
    coef[free] = fit.res.x
    cov = np.zeros((5, 5))
    cov[np.ix_(free, free)] = cov_free
    return Distortion(*coef.tolist(), cov=cov, reference_focal_px=s, division=division)


def _thinned_sets(point_sets, min_points: int, max_points: int | None) -> list:
    """The finite points of each set, every set thinned evenly (keeping its ends)
    so that about ``max_points`` are left in all."""
    sets = [np.asarray(p, dtype=float).reshape(-1, 2) for p in point_sets]
    sets = [p[np.all(np.isfinite(p), axis=1)] for p in sets]
    total = sum(len(p) for p in sets)
    if max_points is not None and total > max_points:
        keep = max_points / total
        thinned = []
        for p in sets:
            n = max(min_points, math.ceil(len(p) * keep))
            sel = np.unique(np.round(np.linspace(0, len(p) - 1, n)).astype(int))
            thinned.append(p[sel] if len(p) > n else p)
        sets = thinned
    return sets


class _PlumbFit:
    """One least-squares fit of the freed coefficients to the sets' straightness
    (Levenberg-Marquardt from ``x0``): ``res`` (scipy's result), the stacked
    points, their degrees of freedom and the data's largest normalised radius."""

    def __init__(self, sets, min_points, base, free, c, s, division, x0) -> None:
        from scipy.optimize import least_squares

        pts, idx, n_sets = _stack_sets(sets, min_points)
        dof = len(pts) - 2 * n_sets - len(free)
        if dof < 1:
            raise NotObservableError(
                f"plumb-line distortion: {len(pts)} points on {n_sets} lines leave "
                f"no redundancy for {len(free)} coefficient(s)"
            )
        cache: dict = {}  # warm start of the Newton inverse from the last call

        def fun(theta: np.ndarray, pts=pts, idx=idx, n_sets=n_sets, cache=cache):
            coef = base.copy()
            coef[free] = theta
            return _residuals(coef, pts, idx, n_sets, c, s, cache, division=division)

        # Jacobian scale: a unit change of k1 moves a point at radius r by s r^3.
        r = np.hypot(*(pts - c).T) / s
        self.rmax = float(r.max())
        self.res = least_squares(
            fun,
            x0,
            method="lm",
            x_scale=np.array([self.rmax ** (-2 * (i + 1)) for i in range(len(free))]),
        )
        self.n_points = len(pts)
        self.dof = dof


def _without_outliers(sets, residuals, min_points: int) -> tuple[list, bool]:
    """Robust clean-up after a fit: points far off their line (a hand's edge, a
    clip), and whole sets that are not straight at all (not a physical line).

    Returns:
        tuple: the sets kept, and whether anything was dropped.
    """
    used = [a for a in sets if len(a) >= min_points]
    per_set = np.split(residuals, np.cumsum([len(a) for a in used])[:-1])
    sig = 1.4826 * float(np.median(np.abs(residuals))) + 1e-12
    rms = np.array([math.sqrt(float(np.mean(q**2))) for q in per_set])
    bad_set = rms > max(4.0 * float(np.median(rms)), 3.0 * sig)
    new_sets = []
    dropped_pts = 0
    for a, q, bad in zip(used, per_set, bad_set, strict=True):
        if bad:
            continue
        keep = np.abs(q) <= 5.0 * sig
        dropped_pts += int((~keep).sum())
        new_sets.append(a[keep])
    if not bad_set.any() and dropped_pts == 0:
        return sets, False
    return new_sets, True


def _checked_covariance(fit: _PlumbFit, free, s: float, max_relative_std) -> np.ndarray:
    """cov = sigma^2 (J^T J)^-1 of the freed coefficients, refused when the lines
    do not see the distortion or leave it undetermined.

    Raises:
        NotObservableError: see :func:`estimate_radial_distortion`.
    """
    res, rmax = fit.res, fit.rmax
    theta = res.x
    J = res.jac
    rss = float(np.sum(res.fun**2))
    sigma2 = rss / fit.dof
    JtJ = J.T @ J
    ev = np.linalg.eigvalsh(JtJ)
    # Displacement (px) at the data's edge per unit coefficient; how much of it
    # shows up as curvature (the Jacobian's size relative to it) says whether the
    # lines see the distortion at all (radial lines through the centre do not).
    g = np.array([s * rmax ** (2 * (i + 1) + 1) for i in range(len(free))])
    seen = np.sqrt(max(ev.min(), 0.0) / fit.n_points) / g.max()
    if not seen > 1e-6:
        raise NotObservableError(
            "the straight lines do not constrain the distortion (nearly radial lines?)"
        )
    cov_free = sigma2 * np.linalg.inv(JtJ)
    # Refuse if the uncertainty of the displacement at the data's edge is larger
    # than max_relative_std times the displacement itself plus one pixel.
    disp = abs(float(g @ theta))
    disp_std = float(np.sqrt(g @ cov_free @ g))
    if disp_std > max_relative_std * disp + 1.0:
        raise NotObservableError(
            f"plumb-line distortion is not determined: displacement at the data's "
            f"edge {disp:.2f} ± {disp_std:.2f} px"
        )
    return cov_free


def focal_variance_from_distortion(
    focal_of: Callable[[Distortion], float],
    distortion: Distortion,
    *,
    focal_at_estimate: float | None = None,
) -> float:
    """Variance of f caused by the uncertainty of an estimated distortion.

    First-order propagation (:func:`propagate_variance`): var = g^T Σ g with
    g_i = df/dk_i, each derivative taken by a finite difference with a step of the
    coefficient's own standard error. Central differences by default (2 calls per
    estimated coefficient); one-sided ones when ``focal_at_estimate`` (f at the
    estimate itself, already known) is given (1 call per coefficient).

    Args:
        focal_of (Callable[[Distortion], float]): re-runs the focal-length
            estimate with the observations fixed and the distortion replaced.
        distortion (Distortion): the estimate, with ``cov``/``std``.
        focal_at_estimate (float | None): ``focal_of(distortion)`` if known.
            Defaults to None (central differences).

    Returns:
        float: variance of f (px^2); 0 if the distortion is not estimated.
    """

    def f_of(k: np.ndarray) -> float:
        kw = dict(zip(COEFFICIENT_NAMES, (float(v) for v in k), strict=True))
        return focal_of(replace(distortion, **kw))

    var, _ = propagate_variance(
        f_of,
        distortion.coefficients,
        distortion.covariance,
        at_x0=focal_at_estimate,
    )
    return var


def solve_focal_fixed_point(
    estimate: Callable[[float], float],
    f_start: float,
    *,
    rtol: float = 1e-10,
    max_iter: int = 60,
) -> tuple[float, float]:
    """Solve f = F(f) when the distortion is normalised by the tentative focal length.

    ``F(f)`` is the focal length estimated after undistorting with normaliser f. Plain
    substitution f <- F(f) diverges when |F'| > 1, which happens on real photos
    (OpenCV's sample camera: F' ~ 1.4-1.7), so this is a safeguarded secant solve of
    F(f) - f = 0 (steps that give no finite F are halved back).

    The variance of the solution is var[F] / (1 - F')^2 (implicit function theorem):
    a caller must scale the variance it computes at fixed normaliser by that factor.

    Args:
        estimate (Callable[[float], float]): F; NaN where no focal length results.
        f_start (float): first guess (pixels).
        rtol (float): relative tolerance on f. Defaults to 1e-10.
        max_iter (int): iterations at most. Defaults to 60.

    Returns:
        tuple[float, float]: f (pixels) and F'(f), the slope at the solution.

    Raises:
        NotObservableError: if no finite fixed point is found.
    """

    def g(f: float) -> float:
        return float(estimate(f)) - f

    f0 = float(f_start)
    g0 = g(f0)
    if not math.isfinite(g0):
        raise NotObservableError("no focal length at the starting guess")
    f1 = f0 + g0
    for _ in range(max_iter):
        g1 = g(f1)
        halvings = 0
        while not math.isfinite(g1) and halvings < 30:
            f1 = 0.5 * (f0 + f1)
            g1 = g(f1)
            halvings += 1
        if not math.isfinite(g1):
            break
        if abs(g1) <= rtol * abs(f1):
            h = 1e-5 * f1
            slope = (estimate(f1 + h) - estimate(f1 - h)) / (2 * h)
            return f1, float(slope)
        denom = g1 - g0
        f2 = f1 - g1 * (f1 - f0) / denom if denom != 0 else f1 + g1
        if not (math.isfinite(f2) and f2 > 0):
            f2 = 0.5 * (f1 + max(f1 + g1, 1e-3 * f1))
        f0, g0, f1 = f1, g1, f2
    raise NotObservableError(
        "the focal length does not settle with the distortion normalised by it"
    )
