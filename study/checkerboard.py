"""A checkerboard rig for the OpenCV baseline of the verification study.

The board is what a user would otherwise print: ``inner_corners`` = (columns, rows)
inner corners, black squares on a white, emissive (backlit-looking) plate with a
white border one square wide, tilted about the camera's horizontal axis by
``tilt_deg`` (the angle between the board's normal and the optical axis, far edge
up, as the focalgrid plate), its centre on the optical axis. Its outer width is
given in mm (the study uses the focalgrid plate's width); the distance is chosen so
that the whole board fills the frame less a margin, the best a user could do.

The geometry and the OpenCV calibration (:func:`board_geometry`,
:func:`object_points`, :func:`opencv_calibrate`) are pure numpy/OpenCV; the board
is built in Blender by :func:`addon.checkerboard.build_checkerboard`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..calib.camera import Camera
from ..calib.core import InputError
from ..calib.pattern import pose_matrix

#: Maps the camera frame (x right, y down, z forward) to the world frame used for
#: the checkerboard scene (x right, y forward, z up), camera at the world origin.
WORLD_FROM_CAM = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


@dataclass(frozen=True)
class CheckerboardParams:
    """The checkerboard and its pose.

    Args:
        inner_corners (tuple[int, int]): inner corners (columns along the tilt
            axis, rows up the slope). Defaults to (9, 6).
        width_mm (float): outer width of the board, white border included.
            Defaults to 300.
        tilt_deg (float): angle between the board normal and the optical axis.
            Defaults to 45.
        margin_frac (float): frame margin left free, as a fraction of the shorter
            frame side (as the focalgrid design's). Defaults to 0.05.
        border_squares (float): white border around the squares, in squares.
            Defaults to 1.
    """

    inner_corners: tuple[int, int] = (9, 6)
    width_mm: float = 300.0
    tilt_deg: float = 45.0
    margin_frac: float = 0.05
    border_squares: float = 1.0

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        d = asdict(self)
        d["inner_corners"] = list(self.inner_corners)
        return d


@dataclass(frozen=True)
class BoardGeometry:
    """The board laid out for one camera.

    Attributes:
        square_mm (float): side of one square.
        distance_mm (float): camera centre to the board centre along the axis.
        T_cam_board (ndarray (4, 4)): board (z = 0 plane) → camera, mm.
        outer_mm (ndarray (4, 2)): the outer plate's corners in board mm.
    """

    square_mm: float
    distance_mm: float
    T_cam_board: np.ndarray
    outer_mm: np.ndarray


def _outer_half(params: CheckerboardParams) -> tuple[float, float, float]:
    cols, rows = params.inner_corners
    n_x, n_y = (
        cols + 1 + 2 * params.border_squares,
        rows + 1 + 2 * params.border_squares,
    )
    square = params.width_mm / n_x
    return square, 0.5 * n_x * square, 0.5 * n_y * square


def board_geometry(camera: Camera, params: CheckerboardParams) -> BoardGeometry:
    """Place the board so that its image fills the frame less the margin.

    Args:
        camera (Camera): the camera.
        params (CheckerboardParams): the board.

    Returns:
        BoardGeometry: square size, distance and pose.

    Raises:
        InputError: bad parameters, or a tilt at which the board cannot be seen.
    """
    cols, rows = params.inner_corners
    if cols < 2 or rows < 2 or int(cols) != cols or int(rows) != rows:
        raise InputError("a checkerboard needs at least 2x2 inner corners")
    if not 0.0 <= params.tilt_deg < 85.0:
        raise InputError(f"the tilt must be in [0°, 85°), got {params.tilt_deg:g}°")
    if not params.width_mm > 0:
        raise InputError("the board width must be positive")
    square, hx, hy = _outer_half(params)
    outer = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    beta = math.radians(params.tilt_deg)
    margin = params.margin_frac * min(camera.width_px, camera.height_px)
    c = camera.frame_corners(margin)
    x_lo, x_hi, y_lo, y_hi = c[0, 0], c[1, 0], c[2, 1], c[0, 1]

    def fits(r: float) -> bool:
        T = pose_matrix(beta, r)
        X = outer[:, :1] * T[:3, 0] + outer[:, 1:] * T[:3, 1] + T[:3, 3]
        if np.any(X[:, 2] <= 1e-6 * r):
            return False
        p = camera.project(X)
        return bool(
            np.all((p[:, 0] >= x_lo) & (p[:, 0] <= x_hi))
            and np.all((p[:, 1] >= y_lo) & (p[:, 1] <= y_hi))
        )

    lo, hi = 1e-3 * params.width_mm, 1e3 * params.width_mm
    if not fits(hi):
        raise InputError("the checkerboard cannot be fitted into the frame")
    for _ in range(80):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return BoardGeometry(square, hi, pose_matrix(beta, hi), outer)


def object_points(params: CheckerboardParams, square_mm: float) -> np.ndarray:
    """The inner corners in board coordinates, row by row (OpenCV's order).

    Returns:
        ndarray (rows*cols, 3) float32: (x, y, 0) in mm, centred on the board.
    """
    cols, rows = params.inner_corners
    j, i = np.mgrid[0:rows, 0:cols]
    x = (i.ravel() - (cols - 1) / 2.0) * square_mm
    y = (j.ravel() - (rows - 1) / 2.0) * square_mm
    return np.column_stack([x, y, np.zeros_like(x)]).astype(np.float32)


def square_polygons(params: CheckerboardParams, square_mm: float) -> list[np.ndarray]:
    """The black squares, each ndarray (4, 2) in board mm (counter-clockwise)."""
    cols, rows = params.inner_corners
    nx, ny = cols + 1, rows + 1
    x0, y0 = -nx * square_mm / 2.0, -ny * square_mm / 2.0
    out = []
    for j in range(ny):
        for i in range(nx):
            if (i + j) % 2:
                continue
            a, b = x0 + i * square_mm, y0 + j * square_mm
            s = square_mm
            out.append(np.array([[a, b], [a + s, b], [a + s, b + s], [a, b + s]]))
    return out


def one_view_calibration(
    obj: np.ndarray,
    corners: np.ndarray,
    size: tuple[int, int],
    initial_focal_px: float,
    principal_point: tuple[float, float],
    *,
    with_std: bool = False,
):
    """OpenCV's ``calibrateCamera`` of one view under focalgrid's assumptions:
    the principal point fixed, aspect 1, no distortion, f started from
    ``initial_focal_px`` (100 iterations to 1e-12); ``calibrateCameraExtended``
    with ``with_std`` (the same fit, and the intrinsics' standard deviations).

    Returns:
        tuple: what OpenCV's function returns (rms, K, dist, rvecs, tvecs, ...).
    """
    import cv2

    f0 = float(initial_focal_px)
    K0 = np.array(
        [[f0, 0.0, principal_point[0]], [0.0, f0, principal_point[1]], [0, 0, 1.0]]
    )
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_ZERO_TANGENT_DIST
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
        | cv2.CALIB_FIX_K4
        | cv2.CALIB_FIX_K5
        | cv2.CALIB_FIX_K6
    )
    run = cv2.calibrateCameraExtended if with_std else cv2.calibrateCamera
    return run(
        [obj],
        [corners.reshape(-1, 1, 2).astype(np.float32)],
        tuple(size),
        K0,
        np.zeros(5),
        flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12),
    )


def opencv_calibrate(
    image: np.ndarray,
    params: CheckerboardParams,
    square_mm: float,
    principal_point: tuple[float, float],
    *,
    initial_focal_px: float | None = None,
    accuracy: bool = True,
) -> dict:
    """OpenCV's answer from one view: ``findChessboardCornersSB`` then
    ``calibrateCamera`` with the principal point fixed, aspect 1, no distortion.

    Args:
        image (ndarray (H, W) uint8): the grey image.
        params (CheckerboardParams): the board (its inner corners).
        square_mm (float): side of one square.
        principal_point (tuple[float, float]): (cx, cy), px (fixed).
        initial_focal_px (float | None): the initial guess of f
            (CALIB_USE_INTRINSIC_GUESS). Defaults to the larger frame side.
        accuracy (bool): pass CALIB_CB_ACCURACY to the corner finder (sub-pixel
            refinement on an upsampled image). Defaults to True.

    Returns:
        dict: ``found`` (bool), ``focal_length_px`` (or None), ``rms_px`` (the
        reprojection RMS), ``seconds`` (corner finding + calibration),
        ``find_seconds``.
    """
    import cv2

    h, w = image.shape[:2]
    cols, rows = params.inner_corners
    f0 = float(initial_focal_px) if initial_focal_px else float(max(w, h))
    flags_cb = cv2.CALIB_CB_NORMALIZE_IMAGE | (cv2.CALIB_CB_ACCURACY if accuracy else 0)
    t0 = time.perf_counter()
    found, corners = cv2.findChessboardCornersSB(image, (cols, rows), flags=flags_cb)
    t_find = time.perf_counter() - t0
    if not found or corners is None or len(corners) != cols * rows:
        return {
            "found": False,
            "focal_length_px": None,
            "rms_px": None,
            "seconds": time.perf_counter() - t0,
            "find_seconds": t_find,
        }
    obj = object_points(params, square_mm)
    rms, K, _dist, _r, _t = one_view_calibration(
        obj, corners, (w, h), f0, principal_point
    )
    return {
        "found": True,
        "focal_length_px": float(K[0, 0]),
        "rms_px": float(rms),
        "seconds": time.perf_counter() - t0,
        "find_seconds": t_find,
    }
