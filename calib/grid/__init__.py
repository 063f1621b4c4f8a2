"""Finding the pattern's strokes and fitting lines to them: the stroke
response and the Hough search, the sub-pixel refinement (:mod:`.lines`, sampling in
:mod:`.sampling`), the fixed point that makes it independent of its start
(:mod:`.fixed_point`), the split into two families (:mod:`.families`), the detection
stage that strings them together (:mod:`.detection`) and the defocus correction
(:mod:`.defocus`, stroke moments in :mod:`.profiles`). Uses ``core``.
"""

from __future__ import annotations

from .defocus import correct_detection
from .detection import (
    Detection,
    centroid_corrected,
    detect_grid_lines,
    detect_lines,
    perpendicular_vanishing_points,
    prior_lines,
    resplit_undistorted,
)
from .lines import RidgeLine, fit_points, refit_lines
from .profiles import profile_variances

__all__ = [
    "Detection",
    "RidgeLine",
    "centroid_corrected",
    "correct_detection",
    "detect_grid_lines",
    "detect_lines",
    "fit_points",
    "perpendicular_vanishing_points",
    "prior_lines",
    "profile_variances",
    "refit_lines",
    "resplit_undistorted",
]
