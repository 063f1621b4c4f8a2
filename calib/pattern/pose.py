"""The standard pose of the plate in front of the camera (docs/conventions.md), apart
from the design so that the design's derived parts (:mod:`.tolerances`) can use it."""

from __future__ import annotations

import math

import numpy as np


def pose_matrix(beta: float, distance: float) -> np.ndarray:
    """T_cam_plate for the standard pose: tilt about the camera's x axis by β, the
    plate origin on the optical axis at ``distance``.

    Returns:
        ndarray (4, 4): maps plate coordinates to camera coordinates.
    """
    cb, sb = math.cos(beta), math.sin(beta)
    T = np.eye(4)
    T[:3, 0] = (1.0, 0.0, 0.0)  # plate x = tilt axis = camera x
    T[:3, 1] = (0.0, -cb, sb)  # plate y: up the slope, receding
    T[:3, 2] = (0.0, -sb, -cb)  # plate normal, toward the camera
    T[:3, 3] = (0.0, 0.0, distance)
    return T


__all__ = ["pose_matrix"]
