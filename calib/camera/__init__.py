"""The camera model and its files: the pinhole camera and Blender's camera
as pixels (:mod:`.model`), OpenCV's lens distortion and the division model
(:mod:`.distortion`), what a camera file holds (:mod:`.camerafile`), Blender's Movie
Clip tracking camera and its conversions (:mod:`.tracking`), and apart from the
model the readers (:mod:`.readers`: OpenCV, ROS, JSON, COLMAP, Kalibr, Blender) and
the writers (:mod:`.writers`: every ``--export`` format, and the tracking camera's).
Uses ``core``.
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
from .tracking import (
    TRACKING_COEFFICIENTS,
    DivisionFit,
    TrackingCamera,
    blender_division,
    blender_principal_point,
    focalgrid_division,
    opencv_principal_point,
)
from .writers import (
    FORMATS,
    blender_settings,
    check_exports,
    export_files,
    write_exports,
    write_tracking_camera,
)

__all__ = [
    "COEFFICIENT_NAMES",
    "FORMATS",
    "FREE_COEFFICIENTS",
    "PARAMETERS",
    "TRACKING_COEFFICIENTS",
    "BlenderIntrinsics",
    "Camera",
    "CameraModel",
    "CameraUncertainty",
    "Distortion",
    "DistortionModel",
    "DivisionFit",
    "SensorFit",
    "TrackingCamera",
    "as_principal_point",
    "blender_division",
    "blender_intrinsics",
    "blender_principal_point",
    "blender_settings",
    "check_exports",
    "division_undistort",
    "export_files",
    "focalgrid_division",
    "image_centre",
    "lens_mm_from_focal_px",
    "opencv_principal_point",
    "parse_principal_point",
    "principal_point_uncertainty",
    "read_camera",
    "read_camera_file",
    "undistort_normalised",
    "write_exports",
    "write_tracking_camera",
]
