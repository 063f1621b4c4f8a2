"""Checkerboards (the paper's fig. 13b): the two families of lines through the
corner grid.

Every grid line of a checkerboard, between its outermost corners, is an edge
between a dark and a light cell (the polarity flips at each corner). The edges'
gradient magnitude is therefore a ridge along each line through the corners, and
the stroke machinery applies unchanged: the ridge is found, split into the two
concurrent families, and each line fitted to the grey-level weighted centroids of
gradient profiles across it, with the corners themselves masked (there the
perpendicular edge crosses). This uses every edge pixel rather than one point per
corner, and needs no board size. The board's outer edges (the margin, the plate) are
parallel to a family in the scene, so they are legitimate members of it.
"""

from __future__ import annotations

import numpy as np

from ..core import InputError
from ..grid import Detection, RidgeLine, detect_lines, fit_points


def edge_response(grey: np.ndarray, *, sigma_px: float = 1.0) -> np.ndarray:
    """Gradient magnitude after Gaussian smoothing (float32).

    Args:
        grey (ndarray (H, W) float32): image in [0, 1].
        sigma_px (float): smoothing. Defaults to 1.

    Returns:
        ndarray (H, W) float32: |grad|, per pixel.
    """
    import cv2

    g = cv2.GaussianBlur(grey, (0, 0), sigma_px) if sigma_px > 0 else grey
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    return cv2.magnitude(gx, gy)


def detect_checkerboard_lines(
    grey: np.ndarray, *, min_lines: int = 3, recentre: bool = False
) -> Detection:
    """Steps 2-3 for a checkerboard: both families of lines through the corners.

    ``recentre``: see :func:`.lines.refine_lines` (for distorted, curved edges).

    Returns:
        Detection: fitted lines per family and the rejects.
    """

    def coarse(small, scale):
        return edge_response(small, sigma_px=1.0)

    return detect_lines(
        grey,
        coarse_response=coarse,
        fine_response=edge_response(grey, sigma_px=1.0),
        fine_response_small=lambda small: edge_response(small, sigma_px=1.0),
        max_half_window_px=6.0,
        min_lines=min_lines,
        what="checkerboard edges",
        crossing_margin_px=4.0,
        recentre=recentre,
    )


#: The most inner corners a side a board may have (printed boards have up to
#: about 50; OpenCV's detector slows down with the corner count).
MAX_BOARD_CORNERS = 200


def parse_board(board) -> tuple[int, int]:
    """``(cols, rows)`` of inner corners from ``"9x6"`` or a pair of integers.

    Raises:
        InputError: if it is not two integers >= 3.
    """
    from ..core import parse_pair

    cols, rows = parse_pair(
        board,
        int,
        f"board size must be COLSxROWS inner corners (e.g. 9x6), got {board!r}",
    )
    if cols < 3 or rows < 3:
        raise InputError(f"a board needs >= 3x3 inner corners, got {cols}x{rows}")
    if cols > MAX_BOARD_CORNERS or rows > MAX_BOARD_CORNERS:
        raise InputError(
            f"a board has at most {MAX_BOARD_CORNERS} inner corners a side, got "
            f"{cols}x{rows}"
        )
    return (cols, rows)


def find_board_corners(grey: np.ndarray, board: tuple[int, int]) -> np.ndarray:
    """Inner corners of a ``board = (cols, rows)`` checkerboard, OpenCV's order.

    ``cv2.findChessboardCorners`` (adaptive threshold) refined by ``cornerSubPix``
    (11 x 11 window), falling back to ``cv2.findChessboardCornersSB``.

    Args:
        grey (ndarray (H, W) float32): image in [0, 1].
        board (tuple[int, int]): inner corners (cols, rows).

    Returns:
        ndarray (cols * rows, 2): corners (pixels), row by row.

    Raises:
        PatternNotFoundError: if the board is not found.
    """
    import cv2

    from ..core import PatternNotFoundError

    g8 = np.clip(np.round(grey * 255.0), 0, 255).astype(np.uint8)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, c = cv2.findChessboardCorners(g8, tuple(board), flags=flags)
    if ok:
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
        c = cv2.cornerSubPix(g8, c, (11, 11), (-1, -1), crit)
        return c.reshape(-1, 2).astype(float)
    ok, c = cv2.findChessboardCornersSB(
        g8, tuple(board), flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    )
    if not ok:
        raise PatternNotFoundError(
            f"no checkerboard with {board[0]}x{board[1]} inner corners found"
        )
    return c.reshape(-1, 2).astype(float)


def corner_line(points: np.ndarray) -> RidgeLine:
    """A :class:`~.lines.RidgeLine` through one row or column of corners (no
    outlier rejection: every corner is a point of the line; ``density`` is one
    over the mean corner spacing, ``index`` the corner number)."""
    p = np.asarray(points, dtype=float)
    n = len(p)
    step = float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    density = 1.0 / max(step, 1e-9)
    fit = fit_points(p, np.arange(n), density, robust=False, min_points=2)
    if fit is None:
        raise InputError(f"a corner line needs at least 2 corners, got {n}")
    return RidgeLine(
        midpoint=fit["midpoint"],
        direction=fit["direction"],
        length=fit["length"],
        extent=fit["extent"],
        points=p,
        index=np.arange(n),
        residuals=fit["residuals"],
        width_px=1.0,
        density=density,
        robust=False,
    )


def detect_board_lines(grey: np.ndarray, board: tuple[int, int]) -> Detection:
    """Steps 2-3 from the corners of a checkerboard of known size: its ``rows`` rows
    are one family and its ``cols`` columns the other.

    Returns:
        Detection: one line per row (family 1) and per column (family 2).
    """

    cols, rows = board
    g = find_board_corners(grey, board).reshape(rows, cols, 2)
    fam_rows = [corner_line(g[i]) for i in range(rows)]
    fam_cols = [corner_line(g[:, j]) for j in range(cols)]
    return Detection((fam_rows, fam_cols), np.zeros((0, 2, 2)))


#: Inner-corner sizes of common printed boards, tried besides the sizes the
#: detector suggests (OpenCV's samples 9x6 and 7x6, calib.io's, A4 prints).
COMMON_BOARDS = ((9, 6), (7, 6), (8, 6), (9, 7), (10, 7), (11, 8), (7, 5), (6, 4))


def find_board_size(grey: np.ndarray) -> tuple[int, int] | None:
    """The inner corners (cols, rows) of the largest checkerboard corner grid in
    the image that two detectors agree on, or None.

    Candidates come from ``cv2.findChessboardCornersSBWithMeta`` with
    ``CALIB_CB_LARGER`` (the grid it finds may be a part of the board, or take in
    a row of the board's outer edge): its size in both orientations and one row
    or column less. A candidate counts only if both OpenCV detectors find exactly
    that size (the classic ``findChessboardCorners`` and
    ``findChessboardCornersSB`` with ``CALIB_CB_ACCURACY``: on OpenCV's sample
    photos each alone accepts sizes one row too large, together they do not).
    The sizes of :data:`COMMON_BOARDS` no larger than the largest candidate are
    tried too (the image scaled to 800 pixels at most: the size is all that is
    wanted here). Any part of a board is a
    square grid, so a part found gives a right f, only a less precise one.
    """
    import cv2

    # findChessboardCornersSB draws from OpenCV's RNG: the same answer every run
    cv2.setRNGSeed(0)
    g8 = np.clip(np.round(grey * 255.0), 0, 255).astype(np.uint8)
    scale = 800.0 / max(g8.shape)
    if scale < 1.0:
        # the size, not the corners: a smaller image is enough and much faster
        g8 = cv2.resize(g8, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE

    def confirmed(size) -> bool:
        size = tuple(int(v) for v in size)
        if min(size) < 3:
            return False
        ok, _ = cv2.findChessboardCorners(
            g8, size, flags=flags | cv2.CALIB_CB_FAST_CHECK
        )
        if not ok:
            return False
        sb = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        sb |= cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, _ = cv2.findChessboardCornersSB(g8, size, flags=sb)
        return bool(ok)

    candidates: set[tuple[int, int]] = set()
    largest = 0
    for extra in (cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY, 0):
        ok, _, meta = cv2.findChessboardCornersSBWithMeta(
            g8, (3, 3), cv2.CALIB_CB_LARGER | extra
        )
        if ok and meta is not None:
            h, w = (int(v) for v in meta.shape[:2])
            largest = max(largest, (w + 1) * (h + 1))
            for a in (w - 1, w, w + 1):
                for b in (h - 1, h, h + 1):
                    candidates |= {(a, b), (b, a)}
    candidates |= {
        s for c in COMMON_BOARDS for s in (c, c[::-1]) if c[0] * c[1] <= largest
    }
    for size in sorted(candidates, key=lambda s: (-s[0] * s[1], -s[0])):
        if confirmed(size):
            return size
    return None
