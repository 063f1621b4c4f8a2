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


def detect_checkerboard_lines(grey: np.ndarray, *, min_lines: int = 3):
    """Steps 2-3 for a checkerboard: both families of lines through the corners.

    Returns:
        _Detection: fitted lines per family and the rejects.
    """
    from .calibrate import detect_lines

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
    )
