"""A lens calibration from several photos of a checkerboard, with an honest covariance.

The single-view focal length of :func:`~.pipeline.calibrate` removes a *given*
lens distortion before fitting lines; paper §9.6 says that distortion must be
calibrated separately. :func:`calibrate_lens` does that with OpenCV
(``findChessboardCorners`` + ``cornerSubPix`` via
:func:`~.checkerboard.find_board_corners`, then ``cv2.calibrateCamera`` with the
aspect ratio fixed) and adds what a later single-view interval needs: the
covariance of (f, cx, cy, k1, k2, p1, p2, k3). With ``fix_k3`` (OpenCV's
``CALIB_FIX_K3``), k3 is held at 0 and has no variance: the four-coefficient
radtan model that Kalibr's camchain holds.

Two covariances are computed:

- *formal*: s² (JᵀJ)⁻¹ at the solution (``cv2.projectPoints``' Jacobian over the
  shared parameters and every view's pose), i.e. OpenCV's
  ``stdDeviationsIntrinsics`` with the correlations kept. It assumes the model is
  right and the corner errors independent.
- *jackknife over views* (the default written to the camera file): the spread of
  the n leave-one-view-out calibrations, (n − 1)/n Σ (θ₋ᵢ − θ̄)(θ₋ᵢ − θ̄)ᵀ, with
  n − 1 degrees of freedom. It also carries what differs from view to view and the
  model does not describe (board flex, corner bias, the lens beyond five
  coefficients). On OpenCV's twelve sample photos it is 1.3-2.8 × the formal
  standard deviations (p1: 2.8 ×).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..camera import PARAMETERS
from ..core import InputError, PatternNotFoundError

#: Fewest views with the board found for a lens calibration (five distortion
#: coefficients, f and the principal point need several poses; the jackknife
#: needs its n - 1 to mean something).
MIN_VIEWS = 4


@dataclass(frozen=True)
class LensCalibration:
    """The result of :func:`calibrate_lens`.

    Attributes:
        camera_matrix (ndarray (3, 3)): K (fx = fy, pixels).
        dist_coeffs (ndarray (5,)): OpenCV's k1, k2, p1, p2, k3 (normalised by fx).
        image_size (tuple[int, int]): (W, H).
        rms_px (float): OpenCV's RMS reprojection error.
        views (list[str]): the views used.
        per_view_rms_px (ndarray (n,)): each view's RMS reprojection error.
        skipped (list[tuple[str, str]]): views not used, and why.
        covariance (ndarray (8, 8)): the jackknife covariance over
            :data:`~.intrinsics_io.PARAMETERS`.
        formal_covariance (ndarray (8, 8)): s² (JᵀJ)⁻¹ over the same.
        leave_one_out (ndarray (n, 8)): the leave-one-view-out parameters.
        board (tuple[int, int]): inner corners (cols, rows).
        fixed (tuple[str, ...]): parameters held fixed (``("k3",)`` with
            ``fix_k3``; their rows and columns of both covariances are 0).
        colour (dict | None): colour photos: the channel calibrated (green by
            default), f per channel and the lateral CA (:func:`channel_focals`);
            None for grey photos.
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int]
    rms_px: float
    views: list[str]
    per_view_rms_px: np.ndarray
    skipped: list[tuple[str, str]]
    covariance: np.ndarray = field(repr=False)
    formal_covariance: np.ndarray = field(repr=False)
    leave_one_out: np.ndarray = field(repr=False)
    board: tuple[int, int] = (9, 6)
    fixed: tuple[str, ...] = ()
    colour: dict | None = field(default=None, repr=False)

    @property
    def parameters(self) -> np.ndarray:
        """(f, cx, cy, k1, k2, p1, p2, k3)."""
        K = self.camera_matrix
        return np.concatenate([[K[0, 0], K[0, 2], K[1, 2]], self.dist_coeffs])

    def std(self, which: str = "jackknife") -> np.ndarray:
        """Standard deviations of :attr:`parameters` (``"jackknife"`` or
        ``"formal"``)."""
        c = self.covariance if which == "jackknife" else self.formal_covariance
        return np.sqrt(np.clip(np.diag(c), 0.0, None))

    def to_dict(self) -> dict:
        """The camera file (JSON; read back by ``--camera-file``)."""
        n = len(self.views)

        def cov(c: np.ndarray, dof: float, method: str) -> dict:
            return {
                "parameters": list(PARAMETERS),
                "matrix": [[float(v) for v in row] for row in c],
                "dof": dof,
                "method": method,
            }

        out = {
            "camera_matrix": [[float(v) for v in row] for row in self.camera_matrix],
            "dist_coeffs": [float(v) for v in self.dist_coeffs],
            "image_size": [int(v) for v in self.image_size],
            "rms_px": float(self.rms_px),
            "board": [int(v) for v in self.board],
            "views": list(self.views),
            "fixed": list(self.fixed),
            "per_view_rms_px": [float(v) for v in self.per_view_rms_px],
            "skipped": [{"view": v, "reason": r} for v, r in self.skipped],
            "covariance": cov(
                self.covariance, float(n - 1), f"jackknife over {n} views"
            ),
            "formal_covariance": cov(
                self.formal_covariance,
                float(self._residual_dof()),
                "formal (s^2 (J^T J)^-1)",
            ),
        }
        if self.colour is not None:
            out.update(self.colour)
        return out

    def _residual_dof(self) -> int:
        n = len(self.views)
        free = len(PARAMETERS) - len(self.fixed)
        return 2 * self.board[0] * self.board[1] * n - (free + 6 * n)


def _object_points(board: tuple[int, int]) -> np.ndarray:
    cols, rows = board
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2)
    return obj


def _calibrate(obj, corners, size, fix_k3: bool = False) -> tuple:
    import cv2

    flags = cv2.CALIB_FIX_ASPECT_RATIO | (cv2.CALIB_FIX_K3 if fix_k3 else 0)
    K0 = np.array([[1.0, 0, (size[0] - 1) / 2], [0, 1.0, (size[1] - 1) / 2], [0, 0, 1]])
    K0[0, 0] = K0[1, 1] = float(max(size))
    out = cv2.calibrateCameraExtended(
        [obj] * len(corners),
        [c.reshape(-1, 1, 2).astype(np.float32) for c in corners],
        tuple(size),
        K0,
        np.zeros(5),
        flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS,
    )
    rms, K, d, rv, tv = out[:5]
    per_view = np.ravel(out[7])
    return float(rms), K, np.ravel(d)[:5].astype(float), rv, tv, per_view


def _theta(K: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.concatenate([[K[0, 0], K[0, 2], K[1, 2]], d[:5]])


def _formal_covariance(
    obj, corners, K, d, rvecs, tvecs, fixed: tuple[str, ...] = ()
) -> np.ndarray:
    """s² (JᵀJ)⁻¹ over (f, cx, cy, k1..k3) with every view's pose free; the
    ``fixed`` parameters' rows and columns 0."""
    import cv2

    n = len(corners)
    m = len(obj)
    P = len(PARAMETERS)
    J = np.zeros((2 * m * n, P + 6 * n))
    res = []
    for i in range(n):
        proj, jac = cv2.projectPoints(obj, rvecs[i], tvecs[i], K, d)
        res.append((corners[i].reshape(-1, 2) - proj.reshape(-1, 2)).ravel())
        rows = slice(2 * m * i, 2 * m * (i + 1))
        J[rows, P + 6 * i : P + 6 * i + 6] = jac[:, 0:6]
        J[rows, 0] = jac[:, 6] + jac[:, 7]  # fx = fy
        J[rows, 1:3] = jac[:, 8:10]
        J[rows, 3:P] = jac[:, 10:15]
    r = np.concatenate(res)
    free = np.ones(J.shape[1], dtype=bool)
    free[[PARAMETERS.index(name) for name in fixed]] = False
    J = J[:, free]
    dof = len(r) - J.shape[1]
    s2 = float(r @ r) / max(dof, 1)
    cov = np.zeros((len(free), len(free)))
    cov[np.ix_(free, free)] = s2 * np.linalg.pinv(J.T @ J)
    return cov[:P, :P]


def calibrate_lens(
    images: Sequence[str | Path],
    board: tuple[int, int] | str = (9, 6),
    *,
    fix_k3: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
    channel: str = "auto",
) -> LensCalibration:
    """Calibrate a lens from several photos of a checkerboard (see the module
    docstring). Colour photos are calibrated on green (``channel``: or ``r``,
    ``b``, ``luma``), and the other planes give f per channel
    (:func:`channel_focals`).

    Args:
        images (Sequence[str | Path]): the photos (all the same size).
        board (tuple[int, int] | str): inner corners (cols, rows), or "9x6".
            Defaults to (9, 6).
        fix_k3 (bool): hold k3 at 0 (``cv2.CALIB_FIX_K3``). Defaults to False.
        progress (Callable | None): called as ``progress(done, total, what)``.
        channel (str): a colour photo's plane (``auto``: green; ``r``, ``g``,
            ``b``, ``luma``). Defaults to auto.

    Returns:
        LensCalibration: K, distortion, the covariances and per-view errors.

    Raises:
        InputError: unreadable photos, photos of different sizes, or fewer than
            :data:`MIN_VIEWS` views with the board found.
    """
    from ..grid import colour_view
    from .corners import find_board_corners, parse_board

    board = parse_board(board)
    paths = [Path(p) for p in images]
    if not paths:
        raise InputError("no photos given")
    corners, names, skipped, colours = [], [], [], []
    size = None
    total = len(paths) + 1
    for k, path in enumerate(paths):
        if progress:
            progress(k, total, f"corners {path.name}")
        grey, colour = colour_view(path, channel)
        hw = grey.shape[::-1]
        if size is None:
            size = hw
        elif hw != size:
            raise InputError(
                f"{path}: {hw[0]}x{hw[1]} px, but the first photo is "
                f"{size[0]}x{size[1]}: a lens calibration needs one image size"
            )
        try:
            corners.append(find_board_corners(grey, board))
            names.append(path.stem)
            colours.append(colour)
        except PatternNotFoundError as exc:
            skipped.append((path.stem, str(exc)))
    if len(corners) < MIN_VIEWS:
        raise InputError(
            f"the {board[0]}x{board[1]} board was found in {len(corners)} of "
            f"{len(paths)} photos; a lens calibration needs at least {MIN_VIEWS}"
        )
    if progress:
        progress(len(paths), total, f"calibrating {len(corners)} views")
    out = calibrate_lens_corners(
        corners, size, board, names=names, skipped=skipped, fix_k3=fix_k3
    )
    if colours and all(c is not None for c in colours):
        out = replace(out, colour=channel_focals(out, corners, colours, fix_k3))
    if progress:
        progress(total, total, "done")
    return out


def refine_corners(plane: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Corners found in one plane refined in another (float32 in [0, 1]) by
    ``cv2.cornerSubPix`` from where they are, with the window
    :func:`.corners.find_board_corners` uses (11 × 11)."""
    import cv2

    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    c = np.asarray(corners, np.float32).reshape(-1, 1, 2).copy()
    c = cv2.cornerSubPix(np.asarray(plane, np.float32), c, (11, 11), (-1, -1), crit)
    return c.reshape(-1, 2).astype(float)


def _scaled_focal(obj, corners, size, theta: np.ndarray) -> float:
    """f of corners found in another plane, with the principal point and the
    distortion held at ``theta``'s (f, cx, cy, k1, k2, p1, p2, k3): the plane's
    magnification about the principal point as a focal length (a magnification
    by 1 + a is f (1 + a) with the same coefficients, which are normalised by
    f)."""
    import cv2

    f, cx, cy = (float(v) for v in theta[:3])
    K0 = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
        | cv2.CALIB_FIX_TANGENT_DIST
    )
    K = cv2.calibrateCamera(
        [obj] * len(corners),
        [c.reshape(-1, 1, 2).astype(np.float32) for c in corners],
        tuple(size),
        K0,
        np.asarray(theta[3:8], float),
        flags=flags,
    )[1]
    return float(K[0, 0])


def channel_focals(cal: LensCalibration, corners, colours, fix_k3: bool) -> dict:
    """Colour photos: the corners found in the calibrated plane refined in each
    other plane (:func:`refine_corners`), and each plane's f with the principal
    point and the distortion held at the calibrated plane's
    (:func:`_scaled_focal`: its magnification, the lateral CA), with the
    jackknife over views of the ratio to green's f (each leave-one-out fit
    against that of the calibrated plane).

    Returns:
        dict: ``channel``, ``focal_length_px_by_channel``, ``std_px_by_channel``
        and ``lateral_ca`` (``reference`` g; r and b: ``scale``, ``std``,
        ``percent``), as ``focalgrid calibrate --json`` has them.
    """
    ref = colours[0].channel
    obj = _object_points(cal.board)
    size = cal.image_size
    n = len(corners)
    theta = cal.parameters
    f = {ref: float(theta[0])}
    loo = {ref: cal.leave_one_out[:, 0]}
    for c in ("r", "g", "b"):
        if c == ref:
            continue
        cc = [
            refine_corners(col.plane(c), cn)
            for col, cn in zip(colours, corners, strict=True)
        ]
        f[c] = _scaled_focal(obj, cc, size, theta)
        loo[c] = np.array(
            [
                _scaled_focal(obj, cc[:i] + cc[i + 1 :], size, cal.leave_one_out[i])
                for i in range(n)
            ]
        )
    del fix_k3  # (the held coefficients are the calibration's, k3 too)

    def jack(v: np.ndarray) -> float:
        return float(math.sqrt((n - 1) / n * np.sum((v - v.mean()) ** 2)))

    sd = {c: jack(loo[c]) for c in f}
    ca: dict = {"reference": "g"}
    for c in ("r", "b"):
        ratio = loo[c] / loo["g"]  # (each pair of one leave-one-out)
        scale = f[c] / f["g"] - 1.0
        ca[c] = {
            "scale": scale,
            "std": jack(ratio),
            "percent": 100 * scale,
            "n_views": n,
        }
    return {
        "channel": ref,
        "focal_length_px_by_channel": {c: f[c] for c in ("r", "g", "b")},
        "std_px_by_channel": {c: sd[c] for c in ("r", "g", "b")},
        "lateral_ca": ca,
    }


def calibrate_lens_corners(
    corners: Sequence[np.ndarray],
    image_size: tuple[int, int],
    board: tuple[int, int],
    *,
    names: Sequence[str] | None = None,
    skipped: Sequence[tuple[str, str]] = (),
    fix_k3: bool = False,
) -> LensCalibration:
    """:func:`calibrate_lens` from detected corners: one (cols * rows, 2) array per
    view, OpenCV's order (row by row), pixels (``fix_k3``: k3 held at 0).

    Raises:
        InputError: fewer than :data:`MIN_VIEWS` views, or arrays of the wrong
            size.
    """
    cols, rows = board
    corners = [np.asarray(c, dtype=float).reshape(-1, 2) for c in corners]
    if len(corners) < MIN_VIEWS:
        raise InputError(
            f"a lens calibration needs at least {MIN_VIEWS} views, got {len(corners)}"
        )
    for c in corners:
        if len(c) != cols * rows or not np.all(np.isfinite(c)):
            raise InputError(
                f"each view needs {cols * rows} finite corners, got {len(c)}"
            )
    names = [f"view{i + 1}" for i in range(len(corners))] if names is None else names
    size = (int(image_size[0]), int(image_size[1]))
    obj = _object_points(board)
    rms, K, d, rv, tv, per_view = _calibrate(obj, corners, size, fix_k3)
    n = len(corners)
    loo = np.array(
        [
            _theta(*_calibrate(obj, corners[:i] + corners[i + 1 :], size, fix_k3)[1:3])
            for i in range(n)
        ]
    )
    mean = loo.mean(axis=0)
    jack = (n - 1) / n * (loo - mean).T @ (loo - mean)
    fixed = ("k3",) if fix_k3 else ()
    formal = _formal_covariance(obj, corners, K, d, rv, tv, fixed)
    if not (np.all(np.isfinite(jack)) and math.isfinite(rms)):
        raise InputError("the lens calibration did not converge")
    return LensCalibration(
        camera_matrix=K,
        dist_coeffs=d,
        image_size=size,
        rms_px=rms,
        views=list(names),
        per_view_rms_px=np.asarray(per_view, dtype=float),
        skipped=list(skipped),
        covariance=jack,
        formal_covariance=formal,
        leave_one_out=loo,
        board=board,
        fixed=fixed,
    )
