"""The camera model and its files: the pinhole camera and Blender's camera
as pixels (:mod:`.model`), OpenCV's lens distortion and the division model
(:mod:`.distortion`), what a camera file holds (:mod:`.camerafile`), and apart from
the model the readers (:mod:`.readers`: OpenCV, ROS, JSON, COLMAP, Kalibr, Blender)
and the writers (:mod:`.writers`: every ``--export`` format). Uses ``core``.
"""

from __future__ import annotations

from .camerafile import PARAMETERS, CameraModel, CameraUncertainty
from .distortion import (
    COEFFICIENT_NAMES,
    FREE_COEFFICIENTS,
    Distortion,
    DistortionModel,
    as_principal_point,
    division_undistort,
    undistort_normalised,
)
from .model import (
    BlenderIntrinsics,
    Camera,
    SensorFit,
    blender_intrinsics,
    image_centre,
    lens_mm_from_focal_px,
)
from .readers import (
    parse_principal_point,
    principal_point_uncertainty,
    read_camera,
    read_camera_file,
)
from .writers import blender_settings, check_exports, export_files, write_exports

__all__ = [
    "COEFFICIENT_NAMES",
    "FREE_COEFFICIENTS",
    "PARAMETERS",
    "BlenderIntrinsics",
    "Camera",
    "CameraModel",
    "CameraUncertainty",
    "Distortion",
    "DistortionModel",
    "SensorFit",
    "as_principal_point",
    "blender_intrinsics",
    "blender_settings",
    "check_exports",
    "division_undistort",
    "export_files",
    "image_centre",
    "lens_mm_from_focal_px",
    "parse_principal_point",
    "principal_point_uncertainty",
    "read_camera",
    "read_camera_file",
    "undistort_normalised",
    "write_exports",
]
