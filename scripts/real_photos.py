"""Single-view focal length on OpenCV's real sample photos, with and without lens
distortion: the table of issue 7.

Usage::

    .venv/bin/python scripts/real_photos.py [--data ../shared/data/opencv-left]
        [--out benchmarks/real_photos]

Writes ``<out>.md`` (the table for the README) and ``<out>.json``.

This is a *prototype* of ``focalgrid calibrate PHOTO --target checkerboard --angle 90
--principal-point 342.05,235.98 [--distortion ... | --estimate-distortion]``: until
the calibrator's checkerboard path exists it carries its own small chain (corners ->
rows/columns -> [distortion] -> total-least-squares lines -> two vanishing points ->
f^2 = -p.q for a right angle). Uncertainty: the corners' noise sigma is estimated from
the line residuals and propagated to f by a numerical Jacobian (first order); the
distortion estimate's covariance is propagated with
:func:`focalgrid.calib.distortion.focal_variance_from_distortion` and added.
The product path must give the same numbers; see docs/real-photos.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from focalgrid.calib.distortion import (
    Distortion,
    DistortionModel,
    estimate_radial_distortion,
    focal_variance_from_distortion,
    grid_point_sets,
    solve_focal_fixed_point,
)
from focalgrid.calib.errors import NotObservableError, PatternNotFoundError

#: The README's reference calibration (12 views, OpenCV calibrateCamera).
REFERENCE_F = 536.45
REFERENCE_PP = (342.05, 235.98)
REFERENCE_DIST = (-0.2659, -0.0414, 0.0020, -0.0003, 0.2419)
#: Board tilt per view from the README (degrees).
README_TILT = {
    "left01": 18.6,
    "left02": 40.8,
    "left03": 19.0,
    "left04": 15.1,
    "left05": 27.5,
    "left06": 25.9,
    "left07": 19.2,
    "left08": 24.4,
    "left09": 26.9,
    "left11": 34.5,
    "left12": 21.8,
    "left13": 29.2,
}
PATTERN = (9, 6)


def find_corners(gray: np.ndarray, pattern: tuple[int, int] = PATTERN) -> np.ndarray:
    """Inner corners (cols*rows, 2), OpenCV order: ``findChessboardCorners`` +
    ``cornerSubPix`` (11 x 11 window, as the reference calibration), falling back to
    ``findChessboardCornersSB``.

    Raises:
        PatternNotFoundError: if no board is found.
    """
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, c = cv2.findChessboardCorners(gray, pattern, flags=flags)
    if ok:
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
        c = cv2.cornerSubPix(gray, c, (11, 11), (-1, -1), crit)
        return c.reshape(-1, 2).astype(float)
    ok, c = cv2.findChessboardCornersSB(
        gray, pattern, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    )
    if not ok:
        raise PatternNotFoundError(f"no {pattern[0]}x{pattern[1]} checkerboard found")
    return c.reshape(-1, 2).astype(float)


def _basis(m: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to the unit vector m and to each other."""
    a = np.array([1.0, 0.0, 0.0]) if abs(m[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(m, a)
    u /= np.linalg.norm(u)
    return np.array([u, np.cross(m, u)])


def _through_point_residuals(m: np.ndarray, sets: list[np.ndarray]) -> np.ndarray:
    """Distances (in units of the normaliser) of each set's points from the best line
    of that set constrained to pass through the point with N-vector m."""
    E = _basis(m)  # lines through m: l = phi^T E, phi in R^2
    C = E[:, :2] @ E[:, :2].T  # l1^2 + l2^2 = phi^T C phi
    out = []
    for P in sets:  # P (n, 3): (x, y, 1) scaled
        Q = P @ E.T  # (n, 2)
        A = Q.T @ Q
        # smallest generalised eigenvalue of (A, C): det(A - lam C) = 0
        a2 = C[0, 0] * C[1, 1] - C[0, 1] ** 2
        a1 = -(A[0, 0] * C[1, 1] + A[1, 1] * C[0, 0] - 2 * A[0, 1] * C[0, 1])
        a0 = A[0, 0] * A[1, 1] - A[0, 1] ** 2
        if abs(a2) < 1e-14 * max(abs(a1), 1e-300):
            lam = -a0 / a1
        else:
            disc = math.sqrt(max(a1 * a1 - 4 * a2 * a0, 0.0))
            lam = (-a1 - disc) / (2 * a2) if a2 > 0 else (-a1 + disc) / (2 * a2)
        M = A - lam * C
        phi = (
            np.array([-M[0, 1], M[0, 0]])
            if abs(M[0, 0]) + abs(M[0, 1]) > abs(M[1, 1]) + abs(M[1, 0])
            else np.array([M[1, 1], -M[1, 0]])
        )
        nrm = math.sqrt(float(phi @ C @ phi))
        out.append(Q @ phi / nrm)
    return np.concatenate(out)


def _vanishing_point(
    sets_px: list[np.ndarray], pp, f0: float
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Maximum-likelihood common point of straight point sets (pixels): the lines are
    constrained through one point and the points' squared distances minimised.

    Returns:
        tuple: N-vector m (3,) with m3 >= 0 (defined with f0), its covariance (3, 3)
        up to the factor sigma^2 (pixels^2), the residual sum of squares (px^2) and
        the number of residuals.
    """
    from scipy.optimize import least_squares

    sets = [
        np.column_stack([(P - np.asarray(pp)) / f0, np.ones(len(P))]) for P in sets_px
    ]
    # start: the unweighted N-vector eigen solution of the free line fits
    n = []
    for P in sets:
        _, _, vt = np.linalg.svd(P[:, :2] - P[:, :2].mean(0), full_matrices=False)
        nn = vt[-1]
        v = np.array([nn[0], nn[1], -nn @ P[:, :2].mean(0)])
        n.append(v / np.linalg.norm(v))
    n = np.array(n)
    m0 = np.linalg.eigh(n.T @ n)[1][:, 0]
    for _ in range(2):
        B = _basis(m0)

        def fun(ab, B=B, m0=m0):
            m = m0 + ab @ B
            return _through_point_residuals(m / np.linalg.norm(m), sets) * f0

        r = least_squares(fun, np.zeros(2), method="lm", x_scale=1e-3)
        m0 = m0 + r.x @ B
        m0 /= np.linalg.norm(m0)
    B = _basis(m0)
    J = np.empty((sum(len(P) for P in sets), 2))
    h = 1e-7
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        mp, mm = m0 + e @ B, m0 - e @ B
        J[:, k] = (
            (
                _through_point_residuals(mp / np.linalg.norm(mp), sets)
                - _through_point_residuals(mm / np.linalg.norm(mm), sets)
            )
            * f0
            / (2 * h)
        )
    res = _through_point_residuals(m0, sets) * f0
    cov = B.T @ np.linalg.pinv(J.T @ J) @ B
    m = m0 if m0[2] >= 0 else -m0
    return m, cov, float(res @ res), len(res)


def _focal_from_families(
    families_u: tuple[list[np.ndarray], list[np.ndarray]],
    angle_rad: float,
    pp,
    f0: float,
) -> tuple[float, np.ndarray, np.ndarray, dict]:
    """f from two families of undistorted straight point sets at ``angle_rad``
    (eq. 12 via :func:`focalgrid.calib.focal.focal_from_vanishing_points`); also the
    two vanishing-point N-vectors (defined with f0) and what the variance needs."""
    from focalgrid.calib.focal import focal_from_vanishing_points

    m1, c1, rss1, n1 = _vanishing_point(families_u[0], pp, f0)
    m2, c2, rss2, n2 = _vanishing_point(families_u[1], pp, f0)
    info = {
        "rss": rss1 + rss2,
        "n": n1 + n2,
        "lines": len(families_u[0]) + len(families_u[1]),
    }

    def fv(a: np.ndarray, b: np.ndarray) -> float:
        return float(focal_from_vanishing_points(a, b, f0, angle_rad))

    f = fv(m1, m2)
    if not math.isfinite(f):
        return math.nan, m1, m2, info
    h = 1e-7
    g1, g2 = np.zeros(3), np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g1[k] = (fv(m1 + e, m2) - fv(m1 - e, m2)) / (2 * h)
        g2[k] = (fv(m1, m2 + e) - fv(m1, m2 - e)) / (2 * h)
    if not (np.all(np.isfinite(g1)) and np.all(np.isfinite(g2))):
        return math.nan, m1, m2, info
    info["var_unit"] = float(g1 @ c1 @ g1 + g2 @ c2 @ g2)  # times sigma^2
    return f, m1, m2, info


@dataclass
class ViewResult:
    """One view, one distortion mode."""

    name: str
    mode: str
    f: float = math.nan
    std: float = math.nan
    std_lines: float = math.nan
    std_distortion: float = 0.0
    sigma_px: float = math.nan
    tilt_deg: float = math.nan
    refused: str | None = None
    distortion: dict | None = None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def lo(self) -> float:
        return self.f - 1.96 * self.std

    @property
    def hi(self) -> float:
        return self.f + 1.96 * self.std

    def error_pct(self, truth: float = REFERENCE_F) -> float:
        return 100.0 * (self.f - truth) / truth

    def covers(self, truth: float = REFERENCE_F) -> bool:
        return bool(self.lo <= truth <= self.hi)


def calibrate_checkerboard(
    corners: np.ndarray,
    *,
    pattern: tuple[int, int] = PATTERN,
    angle_deg: float = 90.0,
    image_size: tuple[int, int] = (640, 480),
    **kwargs,
) -> ViewResult:
    """The prototype chain on one view's checkerboard corners: rows are one
    family, columns the other (see :func:`calibrate_families`).

    Args:
        corners (ndarray (cols*rows, 2)): detected corners (distorted pixels).
        pattern (tuple[int, int]): inner corners (cols, rows). Defaults to (9, 6).
        angle_deg (float): angle between rows and columns. Defaults to 90.
        image_size (tuple[int, int]): (W, H). Defaults to (640, 480).
        **kwargs: passed to :func:`calibrate_families`.
    """
    rows, cols = grid_point_sets(corners, pattern)
    kwargs.setdefault("f_guess", float(max(image_size)))
    kwargs.setdefault("principal_point", REFERENCE_PP)
    return calibrate_families((rows, cols), math.radians(angle_deg), **kwargs)


def calibrate_families(
    families: tuple[list[np.ndarray], list[np.ndarray]],
    angle_rad: float,
    *,
    principal_point,
    f_guess: float,
    distortion: Distortion | None = None,
    estimate: DistortionModel | str | None = None,
    max_relative_std: float = 0.05,
    min_tilt_deg: float = 20.0,
    name: str = "",
    mode: str = "",
) -> ViewResult:
    """The prototype chain: two families of physically straight point sets ->
    [distortion] -> lines through two vanishing points -> f (eq. 12) and its
    standard deviation.

    Args:
        families (tuple of two lists of ndarray (n_i, 2)): observed (distorted)
            points, one array per straight line, one list per family.
        angle_rad (float): angle between the two families in the scene.
        principal_point (tuple[float, float]): (cx, cy) pixels; f is conditional
            on it.
        f_guess (float): starting f (and the plumb-line normaliser), pixels.
        distortion (Distortion | None): known distortion (OpenCV's model); if it
            has no ``reference_focal_px`` it is normalised by the tentative f and
            f solves f = F(f) (:func:`solve_focal_fixed_point`). Defaults to None.
        estimate (DistortionModel | None): estimate radial distortion from all the
            point sets instead (plumb-line). Defaults to None.
        max_relative_std (float): refuse the view as weakly observable when
            std(f)/f exceeds this. Defaults to 0.05.
        min_tilt_deg (float): refuse the view as weakly observable when the
            recovered angle between the pattern's normal and the optical axis is
            smaller: near fronto-parallel, f's sensitivity to unmodelled errors
            (distortion model, principal point, board flatness) outgrows the
            noise-based interval. Defaults to 20 (chosen on OpenCV's sample views,
            see docs/real-photos.md).

    Returns:
        ViewResult: f, its standard deviation (lines + distortion), the point
        noise, the recovered tilt, or ``refused`` with the reason.
    """
    t0 = time.perf_counter()
    res = ViewResult(name=name, mode=mode)
    f = float(f_guess)
    fam_a, fam_b = list(families[0]), list(families[1])
    n_a = len(fam_a)
    n_free = 0
    if estimate is not None:
        try:
            distortion = estimate_radial_distortion(
                fam_a + fam_b,
                principal_point=principal_point,
                scale_px=f,
                model=estimate,
            )
        except NotObservableError as exc:
            res.refused = str(exc)
            res.seconds = time.perf_counter() - t0
            return res
        n_free = int(np.count_nonzero(np.diag(distortion.covariance)))
    dist = distortion or Distortion()
    tentative = dist.reference_focal_px is None and not dist.is_identity
    sizes = [len(p) for p in fam_a + fam_b]
    stacked = np.concatenate(fam_a + fam_b)
    splits = np.cumsum(sizes)[:-1]

    def once(c: np.ndarray, d: Distortion, fc: float):
        u = np.split(d.undistort_points(c, fc, principal_point), splits)
        return _focal_from_families((u[:n_a], u[n_a:]), angle_rad, principal_point, fc)

    def focal_of(d: Distortion) -> float:
        if d.reference_focal_px is None and not d.is_identity:
            return solve_focal_fixed_point(lambda fc: once(stacked, d, fc)[0], f)[0]
        return once(stacked, d, f)[0]

    slope = 0.0
    try:
        if tentative:
            f, slope = solve_focal_fixed_point(lambda fc: once(stacked, dist, fc)[0], f)
        fn, m1, m2, info = once(stacked, dist, f)
    except NotObservableError as exc:
        res.refused = str(exc)
        res.seconds = time.perf_counter() - t0
        return res
    if not math.isfinite(fn) or "var_unit" not in info:
        res.refused = "vanishing points give no real focal length (f^2 <= 0)"
        res.seconds = time.perf_counter() - t0
        return res
    f0, f = f, fn
    # Tilt from the two scene directions.
    d1 = np.array([f0 * m1[0], f0 * m1[1], f * m1[2]])
    d2 = np.array([f0 * m2[0], f0 * m2[1], f * m2[2]])
    nrm = np.cross(d1, d2)
    res.tilt_deg = math.degrees(math.acos(min(1.0, abs(nrm[2]) / np.linalg.norm(nrm))))
    # Point noise from the residuals of the lines through the vanishing points
    # (each line 1 parameter, each vanishing point 2, the distortion n_free).
    dof = info["n"] - info["lines"] - 4 - n_free
    sigma2 = info["rss"] / dof
    # With the normaliser = f itself, f solves f = F(f): var = var[F] / (1 - F')^2.
    amp = 1.0 / (1.0 - slope) ** 2 if tentative else 1.0
    var_lines = sigma2 * info["var_unit"] * amp
    var_dist = (
        focal_variance_from_distortion(focal_of, dist, focal_at_estimate=fn)
        if n_free
        else 0.0
    )
    res.f = f
    res.sigma_px = math.sqrt(sigma2)
    res.std_lines = math.sqrt(var_lines)
    res.std_distortion = math.sqrt(var_dist)
    res.std = math.sqrt(var_lines + var_dist)
    res.extra["fixed_point_slope"] = slope
    if distortion is not None:
        res.distortion = distortion.to_dict(f)
    if not math.isfinite(res.std) or res.std > max_relative_std * f:
        res.refused = (
            f"weakly observable: f = {f:.1f} ± {res.std:.1f} px "
            f"(std > {100 * max_relative_std:.0f} % of f; tilt {res.tilt_deg:.1f}°)"
        )
    elif res.tilt_deg < min_tilt_deg:
        res.refused = (
            f"weakly observable: the pattern is {res.tilt_deg:.1f}° from "
            f"fronto-parallel (< {min_tilt_deg:g}°); f = {f:.1f} ± {res.std:.1f} px "
            "would understate its error"
        )
    res.seconds = time.perf_counter() - t0
    return res


#: The table's columns: how the distortion is handled.
MODES = {
    "no distortion": {},
    "reference, camera file": {
        "distortion": Distortion(*REFERENCE_DIST, reference_focal_px=REFERENCE_F)
    },
    "reference, tentative f": {"distortion": Distortion(*REFERENCE_DIST)},
    "estimated k1": {"estimate": DistortionModel.K1},
    "estimated k1, k2": {"estimate": DistortionModel.K1K2},
}


def run_all(data: Path) -> dict[str, list[ViewResult]]:
    """Every view of ``data`` in every mode."""
    import cv2

    out: dict[str, list[ViewResult]] = {m: [] for m in MODES}
    for path in sorted(data.glob("left*.jpg")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        t0 = time.perf_counter()
        corners = find_corners(gray)
        t_corners = time.perf_counter() - t0
        for mode, kw in MODES.items():
            r = calibrate_checkerboard(
                corners,
                image_size=(gray.shape[1], gray.shape[0]),
                name=path.stem,
                mode=mode,
                **kw,
            )
            r.extra["corner_seconds"] = t_corners
            out[mode].append(r)
    return out


def _cell(r: ViewResult) -> str:
    if not math.isfinite(r.f):
        return "refused"
    ok = "✓" if r.covers() else "✗"
    s = f"{r.f:.1f} ± {1.96 * r.std:.1f} ({r.error_pct():+.1f} %, {ok})"
    if r.refused:
        s = f"*refused* ({s})"
    return s


def summarize(results: dict[str, list[ViewResult]]) -> dict[str, dict]:
    """Per mode: the issue's checks on views with README tilt >= 24° and below."""
    out = {}
    for mode, rs in results.items():
        strong = [r for r in rs if README_TILT.get(r.name, 0) >= 24]
        weak = [r for r in rs if README_TILT.get(r.name, 0) < 24]
        out[mode] = {
            "strong_views": len(strong),
            "strong_within_2pct": sum(
                1 for r in strong if not r.refused and abs(r.error_pct()) <= 2
            ),
            "strong_within_3pct": sum(
                1 for r in strong if not r.refused and abs(r.error_pct()) <= 3
            ),
            "strong_covered": sum(1 for r in strong if not r.refused and r.covers()),
            "strong_refused": sum(1 for r in strong if r.refused),
            "weak_views": len(weak),
            "weak_ok": sum(1 for r in weak if r.refused or r.covers()),
            "max_abs_error_pct_strong": max(
                (abs(r.error_pct()) for r in strong if math.isfinite(r.f)),
                default=math.nan,
            ),
        }
    return out


def benchmark(repeats: int = 3) -> dict:
    """Seconds per 1920 x 1080 image, distortion estimation off vs on.

    (a) a checkerboard render distorted with k1 = -0.2 (cv2.remap), 30 % backlight
    gradient: corner detection + chain; (b) the optimal grid's stroke centre points
    (exact projection, ~15 000 points, k1 = -0.2): the chain alone (the
    calibrator's image processing comes on top and does not change with the
    distortion, apart from undistorting its points), and undistorting 100 000
    edge points once.
    """
    import cv2

    from focalgrid.calib.camera import Camera
    from focalgrid.calib.degrade import gradient_field
    from focalgrid.calib.design import DesignParams, design_pattern
    from focalgrid.calib.synthetic import render_checkerboard

    cam = Camera(35.0 / 36.0 * 1920, 1920, 1080)
    pp = cam.principal_point_px
    truth = Distortion(-0.2, reference_focal_px=cam.focal_length_px)

    def best(fn) -> float:
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    img = render_checkerboard(
        cam,
        rows=8,
        cols=10,
        square_mm=25.0,
        beta_deg=50.0,
        distance_mm=400.0,
        board_yaw_deg=25.0,
        supersample=3,
    ).image.astype(np.float32)
    mx, my = truth.undistort_map(1920, 1080, principal_point=pp)
    img = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    img *= gradient_field(img.shape, 0.3, 0.7).astype(np.float32)
    gray = np.clip(img, 0, 255).astype(np.uint8)
    corners = find_corners(gray, (9, 7))
    kw = {"pattern": (9, 7), "image_size": (1920, 1080), "principal_point": pp}
    t_detect = best(lambda: find_corners(gray, (9, 7)))
    t_off = best(lambda: calibrate_checkerboard(corners, **kw))
    t_on = best(lambda: calibrate_checkerboard(corners, estimate="k1", **kw))

    design = design_pattern(DesignParams(camera=cam))
    rng = np.random.default_rng(0)
    fams = []
    for fam in design.image_segments_px():
        sets = []
        for a, b in fam:
            t = np.linspace(0, 1, max(int(np.hypot(*(b - a)) / 3), 3))
            pts = truth.distort_points(a + np.outer(t, b - a), None, pp)
            sets.append(pts + rng.normal(0, 0.2, pts.shape))
        fams.append(sets)
    n_pts = sum(len(p) for f in fams for p in f)
    alpha = math.radians(design.alpha_deg)
    g_kw = {"principal_point": pp, "f_guess": 1500.0}
    t_g_off = best(lambda: calibrate_families(fams, alpha, **g_kw))
    t_g_on = best(lambda: calibrate_families(fams, alpha, estimate="k1", **g_kw))
    # (c) the calibrator's own pipeline on a distorted render of the optimal grid
    from focalgrid.calib.calibrate import calibrate, detect_grid_lines
    from focalgrid.calib.synthetic import render_design

    grid = render_design(design, supersample=2).image.astype(np.float32)
    grid = cv2.remap(grid, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    grid *= gradient_field(grid.shape, 0.3, 2.2).astype(np.float32)
    grid = np.clip(grid, 0, 255).astype(np.uint8)
    det = detect_grid_lines(grid)
    ridge = [ln.points for fam in det.families for ln in fam]
    est = estimate_radial_distortion(ridge, principal_point=pp, scale_px=1500.0)
    t_c_plain = best(lambda: calibrate(grid))
    t_c_detect = best(lambda: detect_grid_lines(grid))
    t_c_est = best(
        lambda: estimate_radial_distortion(ridge, principal_point=pp, scale_px=1500.0)
    )
    t_c_given = best(lambda: calibrate(grid, distortion=est))
    fit_stage = max(t_c_given - t_c_detect, 0.0)
    calibrator = {
        "ridge_points": int(sum(len(r) for r in ridge)),
        "calibrate_plain_s": t_c_plain,
        "detect_s": t_c_detect,
        "plumb_line_s": t_c_est,
        "calibrate_with_distortion_s": t_c_given,
        # today, from outside: detect + estimate + calibrate x 2 (f, and the
        # one-sided difference of the variance propagation, each re-detecting)
        "today_s": t_c_detect + t_c_est + 2 * t_c_given,
        # wired inside calibrate(): detect once, estimate, fit stage x 2
        "integrated_s": t_c_detect + t_c_est + 2 * fit_stage,
    }
    edge = rng.uniform([0, 0], [1919, 1079], (100_000, 2))
    t_undist = best(lambda: truth.undistort_points(edge, None, pp))
    return {
        "checkerboard": {
            "detect_s": t_detect,
            "chain_off_s": t_off,
            "chain_on_s": t_on,
            "ratio_total": (t_detect + t_on) / (t_detect + t_off),
        },
        "optimal_grid_points": {
            "points": n_pts,
            "chain_off_s": t_g_off,
            "chain_on_s": t_g_on,
        },
        "undistort_100k_points_s": t_undist,
        "calibrator_grid": calibrator,
    }


def to_markdown(results: dict[str, list[ViewResult]], bench: dict | None = None) -> str:
    """The README table (and the benchmark lines)."""
    modes = list(results)
    lines = [
        "Single-view focal length of each of OpenCV's twelve sample photos "
        "(`../shared/data/opencv-left`, 9×6 corners, rows ⟂ columns: "
        "`--angle 90`), with the principal point fixed at "
        f"{REFERENCE_PP} px — **f is conditional on it**. Cells: f ± the 95 % "
        f"half-interval (1.96σ) in px, error against the 12-view reference "
        f"f = {REFERENCE_F} px, ✓ if the interval contains it. *refused* = reported "
        "as weakly observable (tilt < 20° or σ_f > 5 % of f); the numbers are "
        "shown anyway.",
        "",
        "| view | tilt README / ours | " + " | ".join(modes) + " |",
        "| --- | --- | " + " | ".join("---" for _ in modes) + " |",
    ]
    names = [r.name for r in results[modes[0]]]
    ref_mode = "reference, camera file"
    for i, n in enumerate(names):
        tilt = README_TILT.get(n, math.nan)
        ours = results[ref_mode][i].tilt_deg
        cells = [_cell(results[m][i]) for m in modes]
        lines.append(f"| {n} | {tilt:.1f}° / {ours:.1f}° | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Checks of issue 7 (views with README tilt ≥ 24°: "
        "left02, 05, 06, 08, 09, 11, 13):",
        "",
    ]
    lines.append(
        "| mode | within 2 % | within 3 % | interval covers | refused | "
        "weak views (< 24°) covered or refused | max error (≥ 24°) |"
    )
    lines.append("| --- | --- | --- | --- | --- | --- | --- |")
    for m, c in summarize(results).items():
        lines.append(
            f"| {m} | {c['strong_within_2pct']}/{c['strong_views']} | "
            f"{c['strong_within_3pct']}/{c['strong_views']} | "
            f"{c['strong_covered']}/{c['strong_views']} | {c['strong_refused']} | "
            f"{c['weak_ok']}/{c['weak_views']} | "
            f"{c['max_abs_error_pct_strong']:.1f} % |"
        )
    est = results.get("estimated k1")
    if est:
        lines += [
            "",
            "Plumb-line k1 from each view's own 15 corner lines (normalised by that "
            f"view's f; the reference has k1 = {REFERENCE_DIST[0]} with k2 = "
            f"{REFERENCE_DIST[1]}, k3 = {REFERENCE_DIST[4]}, which one k1 partly "
            "absorbs), the corner noise σ from the line residuals, and the two parts "
            "of σ_f:",
            "",
            "| view | k1 ± std | σ corners (px) | σ_f from lines / from k1 (px) |",
            "| --- | --- | --- | --- |",
        ]
        for r in est:
            if r.distortion is None:
                lines.append(f"| {r.name} | — | — | — |")
                continue
            d = r.distortion
            lines.append(
                f"| {r.name} | {d['k1']:+.4f} ± {d['std']['k1']:.4f} | "
                f"{r.sigma_px:.3f} | {r.std_lines:.2f} / {r.std_distortion:.2f} |"
            )
    if bench:
        cb, og = bench["checkerboard"], bench["optimal_grid_points"]
        lines += [
            "",
            "Time per 1920×1080 image (2-core machine, best of 3), distortion "
            "estimation off → on:",
            "",
            f"- checkerboard (k1 = −0.2, remap, 30 % gradient): corner detection "
            f"{cb['detect_s']:.2f} s + chain {cb['chain_off_s'] * 1e3:.0f} → "
            f"{cb['chain_on_s'] * 1e3:.0f} ms; total ×{cb['ratio_total']:.2f} "
            "(goal ≤ 3×).",
            f"- optimal grid, {og['points']} stroke centre points: chain "
            f"{og['chain_off_s'] * 1e3:.0f} → {og['chain_on_s'] * 1e3:.0f} ms "
            f"(×{og['chain_on_s'] / og['chain_off_s']:.1f} of the chain alone; the "
            "image processing before it is unchanged).",
            f"- undistorting 100 000 edge points (exact Newton inverse): "
            f"{bench['undistort_100k_points_s'] * 1e3:.0f} ms.",
        ]
        cg = bench.get("calibrator_grid")
        if cg:
            lines += [
                f"- the calibrator's `calibrate()` on a distorted render of the "
                f"optimal grid ({cg['ridge_points']} ridge points): "
                f"{cg['calibrate_plain_s']:.2f} s without distortion; detection "
                f"{cg['detect_s']:.2f} s, plumb-line k1 "
                f"{cg['plumb_line_s'] * 1e3:.0f} ms, `calibrate(distortion=…)` "
                f"{cg['calibrate_with_distortion_s']:.2f} s. Estimation driven from "
                f"outside (as in the tests: re-detecting for f and for the "
                f"variance difference) {cg['today_s']:.2f} s = "
                f"×{cg['today_s'] / cg['calibrate_plain_s']:.1f}; wired inside "
                f"`calibrate()` (detect once, fit stage ×2) ≈ "
                f"{cg['integrated_s']:.2f} s = "
                f"×{cg['integrated_s'] / cg['calibrate_plain_s']:.1f} (goal ≤ 3×).",
            ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the table and write ``<out>.md`` and ``<out>.json``."""
    here = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", type=Path, default=here.parent / "shared/data/opencv-left"
    )
    ap.add_argument("--out", type=Path, default=here / "benchmarks/real_photos")
    ap.add_argument("--no-benchmark", action="store_true", help="skip the timing")
    ap.add_argument(
        "--no-update-docs",
        dest="update_docs",
        action="store_false",
        help="do not rewrite the table in docs/real-photos.md",
    )
    args = ap.parse_args(argv)
    results = run_all(args.data)
    bench = None if args.no_benchmark else benchmark()
    md = to_markdown(results, bench)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text(md)
    doc = here / "docs/real-photos.md"
    if args.update_docs and doc.is_file():
        text = doc.read_text()
        a = text.find("<!-- table:begin")
        b = text.find("<!-- table:end -->")
        if a >= 0 and b > a:
            head = text[: text.index("\n", a) + 1]
            doc.write_text(head + md + text[b:])
    payload = {
        "reference": {
            "f_px": REFERENCE_F,
            "principal_point_px": REFERENCE_PP,
            "distortion": REFERENCE_DIST,
        },
        "summary": summarize(results),
        "benchmark": bench,
        "results": {
            m: [
                {
                    "view": r.name,
                    "f_px": r.f,
                    "std_px": r.std,
                    "std_lines_px": r.std_lines,
                    "std_distortion_px": r.std_distortion,
                    "interval_95_px": [r.lo, r.hi],
                    "error_pct": r.error_pct(),
                    "covers_reference": r.covers(),
                    "sigma_corners_px": r.sigma_px,
                    "tilt_deg": r.tilt_deg,
                    "readme_tilt_deg": README_TILT.get(r.name),
                    "refused": r.refused,
                    "distortion": r.distortion,
                    "seconds": r.seconds,
                    "corner_seconds": r.extra.get("corner_seconds"),
                }
                for r in rs
            ]
            for m, rs in results.items()
        },
    }
    args.out.with_suffix(".json").write_text(
        json.dumps(payload, indent=1, allow_nan=True) + "\n"
    )
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
