"""Checkerboards: their edges and inner corners as two families of lines
(:mod:`.corners`), the fit of a board of known size (:mod:`.board`) and the lens
calibration from several photos with OpenCV (:mod:`.lens_calibration`). Uses
``core``, ``camera`` and ``grid``.
"""

from __future__ import annotations

from .board import (
    BoardFit,
    board_points,
    fit_board,
    focal_only,
    index_frame_mirrored,
    vanishing_points_px,
)
from .corners import (
    detect_board_lines,
    detect_checkerboard_lines,
    find_board_corners,
    find_board_size,
    parse_board,
)
from .lens_calibration import calibrate_lens

__all__ = [
    "BoardFit",
    "board_points",
    "calibrate_lens",
    "detect_board_lines",
    "detect_checkerboard_lines",
    "find_board_corners",
    "find_board_size",
    "fit_board",
    "focal_only",
    "index_frame_mirrored",
    "parse_board",
    "vanishing_points_px",
]
