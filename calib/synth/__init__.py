"""Synthetic images with known truth, for tests, the study and benchmarks:
exact renders of a design or a checkerboard and simulated line fits
(:mod:`.synthetic`), the image-formation chain of a camera (:mod:`.degrade`; a
colour camera's lens, sensor and ISP in :mod:`.camera`) and renders through a
distorting lens (:mod:`.lensrender`). Uses every room below it;
no stage of the calibrator uses it.
"""

from __future__ import annotations

from .camera import (
    BAYER_ORDERS,
    CAMERA_PRESETS,
    DEMOSAICS,
    CameraPipeline,
    CameraRanges,
    RollingShutter,
    bayer_code,
    camera_from_render,
    camera_image,
    cfa_masks,
    jpeg_bytes,
    lateral_ca,
    parse_camera,
    random_camera,
)
from .degrade import Degradation, degrade, gradient_field, trial_rng
from .lensrender import LensModel, SourceFrame, render_through_lens, source_frame
from .synthetic import (
    design_radiance,
    optimal_grid_trials,
    path_traced,
    render_checkerboard,
    render_design_defocus,
)

__all__ = [
    "BAYER_ORDERS",
    "CAMERA_PRESETS",
    "DEMOSAICS",
    "CameraPipeline",
    "CameraRanges",
    "Degradation",
    "LensModel",
    "RollingShutter",
    "SourceFrame",
    "bayer_code",
    "camera_from_render",
    "camera_image",
    "cfa_masks",
    "degrade",
    "design_radiance",
    "gradient_field",
    "jpeg_bytes",
    "lateral_ca",
    "optimal_grid_trials",
    "parse_camera",
    "path_traced",
    "random_camera",
    "render_checkerboard",
    "render_design_defocus",
    "render_through_lens",
    "source_frame",
    "trial_rng",
]
