"""A checkerboard of known size from all of its geometry (issue 13).

The two-family method uses one constraint of a square grid: the angle between its
rows and its columns. A board of known size carries more: its diagonals (corner lines
i + j = const and i - j = const) are two more families at 45 degrees, all four
vanishing points lie on one vanishing line, and the corner spacing is known. All of
it is in the plane-to-image homography of the corners, so the estimate here is the
maximum-likelihood one for isotropic corner noise: f, the board's rotation and
translation fitted to every corner at once (the principal point and the aspect held
fixed; the lens distortion given, or estimated with it). The natural pose (rows
horizontal, the board tilted back about them: the rows' vanishing point at
infinity) is as well determined as any other, since the diagonals' vanishing points
are finite there.

V[f]: the larger of

- the first-order (Gauss-Newton) covariance with the corner noise sigma^2 estimated
  from the residuals (2N - p degrees of freedom), and
- the grouped jackknife over the board's corner rows and over its corner columns
  (delete one row or column, refit): this carries errors that are correlated along
  the board (a lens model or principal point slightly off, a corner detector's
  bias), which the residuals of a well-fitting model do not show. Its degrees of
  freedom are the number of groups minus one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core import InputError, NotObservableError

#: The jackknife groups: corner rows and corner columns.
GROUPS = ("rows", "cols")
#: With the distortion estimated from this one view (or a pinhole assumed): refuse
#: when k1 fitted with f differs from 0 by more than this many standard errors
#: (the lens then distorts, and one view of a small board does not pin the
#: distortion down honestly). Five: a model test at a false-alarm rate of 6e-7 on
#: a pinhole; not chosen on the sample photos (their k1 is 9 to 200 standard
#: errors from 0).
ESTIMATED_DISTORTION_MAX_Z = 5.0


@dataclass(frozen=True)
class BoardFit:
    """The board fit's result.

    Attributes:
        focal_length_px (float): f_hat (pixels).
        std_px (float): sigma_f used (the larger of the two below).
        std_formal_px (float): first-order sigma_f from the residuals.
        std_jackknife_px (float): the grouped jackknife's sigma_f (the larger of
            rows' and columns').
        dof (float): degrees of freedom of ``std_px``.
        sigma_px (float): corner noise per coordinate, from the residuals.
        rotation (ndarray (3, 3)): board to camera.
        translation (ndarray (3,)): board origin in the camera frame.
        distortion (Distortion | None): the distortion used (estimated ones carry
            their covariance).
        n_corners (int): corners used.
        tilt_deg (float): angle between the board's normal and the optical axis.
        which (str): "formal", "jackknife over rows" or "jackknife over cols".
    """

    focal_length_px: float
    std_px: float
    std_formal_px: float
    std_jackknife_px: float
    dof: float
    sigma_px: float
    rotation: np.ndarray
    translation: np.ndarray
    distortion: object | None
    n_corners: int
    tilt_deg: float
    which: str


def board_points(board: tuple[int, int], cell=(1.0, 1.0)):
    """Object points (cols * rows, 3) of the inner corners, row by row (OpenCV's
    order): corner (j, i) at (j w, i h) for ``cell = (width, height)``, or at
    C (j, i) for a 2x2 matrix C (a printed cell that is not a rectangle: its
    columns are the cell's edges along a row and along a column,
    :func:`..pattern.cell_matrix`)."""
    cols, rows = board
    C = np.asarray(cell, dtype=float)
    if C.shape == (2,):
        C = np.diag(C)
    if C.shape != (2, 2) or not np.all(np.isfinite(C)):
        raise InputError(f"a cell is (width, height) or a 2x2 matrix, got {cell!r}")
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    P = np.column_stack([j.ravel(), i.ravel()]).astype(float) @ C.T
    return np.column_stack([P, np.zeros(cols * rows)])


def index_frame_mirrored(corners_px: np.ndarray, board: tuple[int, int]) -> bool:
    """Whether the corners' index frame (j along a row, i along a column, in
    OpenCV's order) mirrors the board's own x (along a row) and y (up) as the
    camera sees them: then a skew read on the board changes sign in the index
    frame. Seen from the front, x to the right and y up make a negative cross
    product in pixels (y down); the index frame is mirrored when its own is
    positive."""
    cols, rows = board
    g = np.asarray(corners_px, dtype=float).reshape(rows, cols, 2)
    vj = g[0, -1] - g[0, 0]
    vi = g[-1, 0] - g[0, 0]
    return float(vj[0] * vi[1] - vj[1] * vi[0]) > 0


def _n_free(estimate) -> int:
    if estimate is None:
        return 0
    from ..camera import DistortionModel

    return 2 if DistortionModel(estimate) is DistortionModel.K1K2 else 1


def _lens(p: np.ndarray, distortion, estimate):
    """The distortion for parameter vector ``p`` (estimated coefficients after the
    seven of f and the pose)."""
    if estimate is None:
        return distortion
    from ..camera import Distortion, DistortionModel

    model = DistortionModel(estimate)
    if model is DistortionModel.DIVISION:
        return Distortion(k1=float(p[7]), division=True)
    k2 = float(p[8]) if model is DistortionModel.K1K2 else 0.0
    return Distortion(k1=float(p[7]), k2=k2)


def _project(p: np.ndarray, X: np.ndarray, pp, distortion, estimate) -> np.ndarray:
    import cv2

    f = float(p[0])
    R, _ = cv2.Rodrigues(np.asarray(p[1:4], dtype=float))
    Xc = X @ R.T + p[4:7]
    z = Xc[:, 2]
    u = np.column_stack([Xc[:, 0] / z, Xc[:, 1] / z]) * f + np.asarray(pp)
    d = _lens(p, distortion, estimate)
    if d is None or d.is_identity:
        return u
    return d.distort_points(u, f, pp)


def initial_focal(points_px: np.ndarray, X: np.ndarray, pp, f0: float) -> float:
    """f from the homography's two constraints with the principal point known
    (Zhang's h1' w h2 = 0 and h1' w h1 = h2' w h2 with w = diag(1/f^2, 1/f^2, 1)),
    least squares in 1/f^2; ``f0`` when they do not give a positive value."""
    import cv2

    H, _ = cv2.findHomography(X[:, :2], np.asarray(points_px) - np.asarray(pp))
    if H is None:
        return f0
    h1, h2 = H[:, 0], H[:, 1]
    a = np.array(
        [
            h1[0] * h2[0] + h1[1] * h2[1],
            h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2,
        ]
    )
    b = np.array([h1[2] * h2[2], h1[2] ** 2 - h2[2] ** 2])
    den = float(a @ a)
    u = -float(a @ b) / den if den > 0 else -1.0
    if not (u > 0 and math.isfinite(u)):
        return f0
    f = 1.0 / math.sqrt(u)
    return f if 0.05 * f0 < f < 50 * f0 else f0


def _least_squares(c, X, pp, distortion, estimate, p0):
    from scipy.optimize import least_squares

    def fun(p):
        return (_project(p, X, pp, distortion, estimate) - c).ravel()

    return least_squares(fun, p0, method="lm", x_scale="jac")


def _start(c, X, pp, distortion, estimate, f0):
    import cv2

    u = c
    if distortion is not None and not distortion.is_identity:
        u = distortion.undistort_points(c, f0, pp)
    f = initial_focal(u, X, pp, f0)
    K = np.array([[f, 0, pp[0]], [0, f, pp[1]], [0, 0, 1.0]])
    ok, r, t = cv2.solvePnP(X, u, K, None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        ok, r, t = cv2.solvePnP(X, u, K, None)
    return np.r_[f, np.ravel(r), np.ravel(t), np.zeros(_n_free(estimate))]


def focal_only(
    corners_px, board, principal_point, distortion=None, *, cell=(1.0, 1.0), f0
) -> float:
    """f_hat alone (no jackknife), for the camera file's central differences."""
    c = np.asarray(corners_px, dtype=float)
    X = board_points(board, cell)
    p0 = _start(c, X, principal_point, distortion, None, f0)
    return float(_least_squares(c, X, principal_point, distortion, None, p0).x[0])


def fit_board(
    corners_px: np.ndarray,
    board: tuple[int, int],
    principal_point: tuple[float, float],
    *,
    distortion=None,
    estimate=None,
    cell: tuple[float, float] = (1.0, 1.0),
    f0: float,
    jackknife: bool = True,
) -> BoardFit:
    """f and V[f] from every corner of a board of known size (module docstring).

    Args:
        corners_px (ndarray (cols * rows, 2)): observed corners, OpenCV's order.
        board (tuple[int, int]): inner corners (cols, rows).
        principal_point (tuple[float, float]): (cx, cy), held fixed.
        distortion (Distortion | None): known distortion (normalised by its
            ``reference_focal_px``, else by the f being estimated, as OpenCV).
        estimate (DistortionModel | None): estimate k1 (k1, k2; or the division
            model's lambda) with f instead.
        cell (tuple[float, float] | ndarray (2, 2)): cell width and height
            (only their ratio matters), or a printed cell's matrix (see
            :func:`board_points`). Defaults to square.
        f0 (float): fallback starting f (pixels).
        jackknife (bool): add the grouped jackknife. Defaults to True.

    Returns:
        BoardFit: the estimate.

    Raises:
        NotObservableError: f not determined (fronto-parallel board), or the
            distortion estimated from this view is significant (see
            :data:`ESTIMATED_DISTORTION_MAX_Z`).
    """
    c = np.asarray(corners_px, dtype=float)
    X = board_points(board, cell)
    if len(c) != len(X):
        raise InputError(f"expected {len(X)} corners, got {len(c)}")
    pp = tuple(float(v) for v in principal_point)
    p0 = _start(c, X, pp, distortion, estimate, f0)
    sol = _least_squares(c, X, pp, distortion, estimate, p0)
    J, res = sol.jac, sol.fun
    n_par = len(sol.x)
    dof = len(res) - n_par
    s2 = float(res @ res) / dof
    JtJ = J.T @ J
    try:
        cov = s2 * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cov = np.full((n_par, n_par), np.inf)
    f = float(sol.x[0])
    std_formal = math.sqrt(cov[0, 0]) if cov[0, 0] >= 0 else math.inf
    std, which, dof_used = std_formal, "formal", float(dof)
    std_jk = 0.0
    if jackknife and math.isfinite(std_formal):
        cols, rows = board
        idx = np.arange(len(X)).reshape(rows, cols)
        for name, groups in (
            ("rows", [idx[i] for i in range(rows)]),
            ("cols", [idx[:, j] for j in range(cols)]),
        ):
            fs = []
            for g in groups:
                keep = np.setdiff1d(np.arange(len(X)), g)
                s = _least_squares(c[keep], X[keep], pp, distortion, estimate, sol.x)
                fs.append(float(s.x[0]))
            fs = np.array(fs)
            G = len(fs)
            sj = math.sqrt((G - 1) / G * float(np.sum((fs - fs.mean()) ** 2)))
            std_jk = max(std_jk, sj)
            if sj > std:
                std, which, dof_used = sj, f"jackknife over {name}", float(G - 1)
    if estimate is None and (distortion is None or distortion.is_identity):
        _check_pinhole(c, X, pp, sol.x, f, board)
    import cv2

    R, _ = cv2.Rodrigues(sol.x[1:4])
    tilt = math.degrees(math.acos(min(1.0, abs(float(R[2, 2])))))
    used = _lens(sol.x, distortion, estimate)
    if estimate is not None:
        k = n_par - 7
        kcov = np.zeros((5, 5))
        kcov[:k, :k] = cov[7:, 7:]
        used = replace(used, cov=tuple(map(tuple, kcov.tolist())), std=None)
        used = replace(used, std=tuple(np.sqrt(np.clip(np.diag(kcov), 0, None))))
        z = abs(float(sol.x[7])) / math.sqrt(max(float(cov[7, 7]), 1e-300))
        if z > ESTIMATED_DISTORTION_MAX_Z:
            raise NotObservableError(
                f"the lens distorts (k1 = {sol.x[7]:+.4f} +- "
                f"{math.sqrt(cov[7, 7]):.4f} estimated from this view, normalised "
                f"by f = {f:.1f} px): one view of a {board[0]}x{board[1]} board "
                "does not pin the distortion down well enough for an honest "
                "interval (its higher-order terms bias f by per cents); give the "
                "lens with --camera-file FILE (e.g. from `focalgrid lens`) or "
                "--distortion K1,K2,P1,P2,K3, or --no-estimate-distortion for a "
                "pinhole"
            )
    return BoardFit(
        focal_length_px=f,
        std_px=std,
        std_formal_px=std_formal,
        std_jackknife_px=std_jk,
        dof=dof_used,
        sigma_px=math.sqrt(s2) if dof > 0 else math.nan,
        rotation=R,
        translation=np.asarray(sol.x[4:7], dtype=float),
        distortion=used,
        n_corners=len(c),
        tilt_deg=tilt,
        which=which,
    )


def _check_pinhole(c, X, pp, x0, f: float, board) -> None:
    """Refuse a pinhole the corners contradict: k1 fitted with f and the pose
    differs from 0 by more than :data:`ESTIMATED_DISTORTION_MAX_Z` standard
    errors (a distorting lens taken as a pinhole biases f by tens of per cent with
    an interval that does not show it)."""
    from ..camera import DistortionModel

    k = DistortionModel.K1
    sol = _least_squares(c, X, pp, None, k, np.r_[x0, 0.0])
    res = sol.fun
    s2 = float(res @ res) / (len(res) - len(sol.x))
    try:
        var = s2 * float(np.linalg.inv(sol.jac.T @ sol.jac)[7, 7])
    except np.linalg.LinAlgError:
        return
    z = abs(float(sol.x[7])) / math.sqrt(max(var, 1e-300))
    if z > ESTIMATED_DISTORTION_MAX_Z:
        raise NotObservableError(
            f"the corners contradict a pinhole: the lens distorts (k1 = "
            f"{sol.x[7]:+.4f} +- {math.sqrt(var):.4f}, normalised by f = {f:.1f} "
            f"px, {z:.0f} standard errors from 0), and f = {f:.1f} px taken as a "
            "pinhole would be biased; give the lens with --camera-file FILE (e.g. "
            "from `focalgrid lens`) or --distortion K1,K2,P1,P2,K3"
        )


def vanishing_points_px(fit: BoardFit, principal_point) -> np.ndarray:
    """The rows' and the columns' vanishing points (pixels; inf at infinity)."""
    out = []
    for k in (0, 1):
        d = fit.rotation[:, k]
        if abs(d[2]) < 1e-12:
            out.append([math.inf, math.inf])
        else:
            out.append(
                [
                    principal_point[0] + fit.focal_length_px * d[0] / d[2],
                    principal_point[1] + fit.focal_length_px * d[1] / d[2],
                ]
            )
    return np.array(out)
