"""Finding the pattern's strokes and fitting lines to them: the stroke
response and the Hough search, the sub-pixel refinement (:mod:`.lines`, sampling in
:mod:`.sampling`), the fixed point that makes it independent of its start
(:mod:`.fixed_point`), the split into two families (:mod:`.families`), the detection
stage that strings them together (:mod:`.detection`) and the defocus correction
(:mod:`.defocus`, stroke moments in :mod:`.profiles`), and a colour photo's planes
(:mod:`.colour`: the demosaic's green sites, the other planes' offsets from the
lines; :mod:`.flatfield`: the plane divided by its illumination). Uses ``core``.
"""

from __future__ import annotations

from .colour import (
    ChannelOffsets,
    ColourInput,
    GreenPhase,
    Magnification,
    channel_offsets,
    colour_view,
    fit_magnification,
    green_phase,
    mean_of_four,
    regreen,
)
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
from .flatfield import backlight, flat_field
from .jpegtrace import TRACE_THRESHOLD, jpeg_trace, was_jpeg
from .lines import RidgeLine, fit_points, refit_lines
from .profiles import profile_variances
from .sampling import signed_weights
from .unsharp import UnsharpMask, estimate_unsharp

__all__ = [
    "TRACE_THRESHOLD",
    "ChannelOffsets",
    "ColourInput",
    "Detection",
    "GreenPhase",
    "Magnification",
    "RidgeLine",
    "UnsharpMask",
    "backlight",
    "centroid_corrected",
    "channel_offsets",
    "colour_view",
    "correct_detection",
    "detect_grid_lines",
    "detect_lines",
    "estimate_unsharp",
    "fit_magnification",
    "fit_points",
    "flat_field",
    "green_phase",
    "jpeg_trace",
    "mean_of_four",
    "perpendicular_vanishing_points",
    "prior_lines",
    "profile_variances",
    "refit_lines",
    "regreen",
    "resplit_undistorted",
    "signed_weights",
    "was_jpeg",
]
