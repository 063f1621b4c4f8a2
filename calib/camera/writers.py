"""A calibrated camera written to, and read back from, the formats other tools use.

One typed :class:`CameraModel` (K, distortion, image size, the covariance, σ and
interval of f when known, and which parameters were estimated) and one writer per
format (:data:`FORMATS`):

- ``opencv``: OpenCV ``FileStorage`` YAML (``camera_matrix``,
  ``distortion_coefficients``, ``image_width``, ``image_height``; σ, interval and
  covariance as extra nodes), written by ``cv2.FileStorage`` itself;
- ``ros``: a ``camera_info`` YAML as ``camera_calibration_parsers`` writes it
  (``plumb_bob``; K, D, R = I, P = [K | 0]);
- ``colmap``: ``cameras.txt``, the model chosen from the distortion terms that are
  present (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV),
  the principal point moved by +0.5 px to COLMAP's pixel convention;
- ``kalibr``: a camchain YAML (``cam0``: ``pinhole``, ``radtan``);
- ``json``: ``focalgrid.camera/1`` (documented in ``docs/conventions.md``), with
  the covariance; it is also a plain camera_matrix/dist_coeffs JSON;
- ``blender``: ``focalgrid.blender-camera/1``, the Blender camera settings
  (sensor fit and size, lens, shift, resolution, pixel aspect).

A Movie Clip's tracking camera (:class:`~.tracking.TrackingCamera`, the plain
numbers the add-on reads from ``clip.tracking.camera``) is written in any of these
formats by :func:`write_tracking_camera`.

Every one of them is read back by :func:`~.intrinsics_io.read_camera_file` (and so
by ``--camera-file`` and :mod:`.photo`); :func:`read_camera` returns the
:class:`CameraModel`. Pixel conventions are in ``docs/conventions.md``: in this
module, as in the rest of focalgrid, pixel (0, 0) is the centre of the top-left
pixel.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import InputError
from .camerafile import (
    BLENDER_SCHEMA,
    CAMERA_SCHEMA,
    COLMAP_OFFSET_PX,
    COLMAP_PARAMS,
    DEFAULT_SENSOR_MM,
    FULL_FRAME_DIAGONAL_MM,
    PARAMETERS,
    CameraModel,
)
from .tracking import TrackingCamera

#: The export formats, in the order the help lists them.
FORMATS: tuple[str, ...] = ("opencv", "ros", "colmap", "kalibr", "json", "blender")


# ------------------------------------------------------------------ writers
def _num(v: float) -> str:
    """Shortest text that reads back to the same double."""
    v = float(v)
    if not math.isfinite(v):
        raise InputError(f"cannot write the non-finite value {v}")
    return repr(v + 0.0)  # + 0.0: no "-0.0"


def _list(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _opencv_only(model: CameraModel, fmt: str) -> None:
    if model.division:
        raise InputError(
            f"{fmt} cannot hold the division distortion model; export json, or "
            "calibrate with k1 or k1k2"
        )


def write_opencv(model: CameraModel) -> str:
    """OpenCV FileStorage YAML (written by ``cv2.FileStorage``)."""
    import cv2

    _opencv_only(model, "opencv")
    w, h = model.size("opencv")
    fs = cv2.FileStorage(
        "camera.yml",
        cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML,
    )
    fs.write("image_width", int(w))
    fs.write("image_height", int(h))
    fs.write("camera_matrix", model.K)
    if model.dist is not None:
        fs.write("distortion_coefficients", model.dist.reshape(1, 5))
    fs.write("pixel_origin", "centre of the top-left pixel at (0, 0)")
    if model.std_px is not None:
        fs.write("focal_std_px", model.std_px)
    if model.interval_px is not None:
        fs.write("focal_interval_px", np.array([model.interval_px], dtype=float))
    if model.confidence is not None:
        fs.write("focal_confidence", float(model.confidence))
    if model.estimated:
        fs.write("estimated_parameters", " ".join(model.estimated))
    if model.uncertainty is not None:
        fs.write("intrinsics_covariance", np.asarray(model.uncertainty.cov))
        if math.isfinite(model.uncertainty.dof):
            fs.write("covariance_dof", float(model.uncertainty.dof))
        fs.write("covariance_parameters", " ".join(PARAMETERS))
    return fs.releaseAndGetString()


def write_ros(model: CameraModel) -> str:
    """ROS ``camera_info`` YAML (``plumb_bob``; R = I, P = [K | 0])."""
    _opencv_only(model, "ros")
    w, h = model.size("ros")
    K = model.K
    P = np.hstack([K, np.zeros((3, 1))])

    def mat(name: str, rows: int, cols: int, values) -> str:
        return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: {_list(values)}\n"

    return (
        f"image_width: {w}\n"
        f"image_height: {h}\n"
        "camera_name: focalgrid\n"
        + mat("camera_matrix", 3, 3, K.ravel())
        + "distortion_model: plumb_bob\n"
        + mat("distortion_coefficients", 1, 5, model.coefficients)
        + mat("rectification_matrix", 3, 3, np.eye(3).ravel())
        + mat("projection_matrix", 3, 4, P.ravel())
    )


def colmap_model(model: CameraModel) -> str:
    """The COLMAP camera model that holds ``model``'s terms with the fewest
    parameters."""
    _opencv_only(model, "colmap")
    present = {
        n
        for n, v in zip(PARAMETERS[3:], model.coefficients, strict=True)
        if v != 0 or n in model.estimated
    }
    if model.dist is None:
        present = set()
    square = model.fx == model.fy
    if "k3" in present:
        return "FULL_OPENCV"
    if present & {"p1", "p2"} or (present and not square):
        return "OPENCV"
    if present == {"k1"}:
        return "SIMPLE_RADIAL"
    if present:
        return "RADIAL"
    return "SIMPLE_PINHOLE" if square else "PINHOLE"


def write_colmap(model: CameraModel) -> str:
    """COLMAP ``cameras.txt`` with one camera (``CAMERA_ID MODEL WIDTH HEIGHT
    PARAMS[]``), principal point + 0.5 px."""
    w, h = model.size("colmap")
    name = colmap_model(model)
    k1, k2, p1, p2, k3 = model.coefficients
    value = {
        "f": model.fx,
        "fx": model.fx,
        "fy": model.fy,
        "cx": model.cx + COLMAP_OFFSET_PX,
        "cy": model.cy + COLMAP_OFFSET_PX,
        **{"k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3},
        **{"k4": 0.0, "k5": 0.0, "k6": 0.0},
    }
    params = " ".join(_num(value[p]) for p in COLMAP_PARAMS[name])
    return (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n"
        "# focalgrid: principal point in COLMAP's pixel convention "
        "(focalgrid's / OpenCV's + 0.5)\n"
        f"1 {name} {w} {h} {params}\n"
    )


def write_kalibr(model: CameraModel) -> str:
    """Kalibr camchain YAML: ``cam0`` pinhole, radtan [k1, k2, r1, r2]."""
    _opencv_only(model, "kalibr")
    w, h = model.size("kalibr")
    k1, k2, p1, p2, k3 = model.coefficients
    if k3 != 0:
        raise InputError(
            "kalibr's radtan model has no k3, and this camera's k3 is "
            f"{k3:g}; calibrate the lens with focalgrid lens --fix-k3 (k3 = 0), or "
            "export opencv, ros, colmap or json instead"
        )
    return (
        "cam0:\n"
        "  camera_model: pinhole\n"
        f"  intrinsics: {_list([model.fx, model.fy, model.cx, model.cy])}\n"
        "  distortion_model: radtan\n"
        f"  distortion_coeffs: {_list([k1, k2, p1, p2])}\n"
        f"  resolution: [{w}, {h}]\n"
        "  cam_overlaps: []\n"
        "  rostopic: /cam0/image_raw\n"
    )


def equivalent_35mm(focal_px: float, image_size: tuple[int, int]) -> float:
    """The 35 mm equivalent focal length (mm): f scaled so the image diagonal
    spans the 43.27 mm diagonal of a 36 x 24 mm frame."""
    return float(focal_px) * FULL_FRAME_DIAGONAL_MM / math.hypot(*image_size)


def camera_dict(model: CameraModel) -> dict:
    """The ``focalgrid.camera/1`` object (see ``docs/conventions.md``)."""
    out: dict = {
        "schema": CAMERA_SCHEMA,
        "pixel_origin": "centre of the top-left pixel at (0, 0), y down",
        "camera_matrix": [[float(v) for v in row] for row in model.K],
        "distortion_model": (
            "none"
            if model.dist is None
            else ("division" if model.division else "opencv")
        ),
        "dist_coeffs": None if model.dist is None else [float(v) for v in model.dist],
        "image_size": None if model.image_size is None else list(model.image_size),
        "focal_length_px": model.fx,
        "estimated": list(model.estimated),
    }
    if model.image_size is not None:
        out["focal_35mm_equivalent_mm"] = equivalent_35mm(model.fx, model.image_size)
    if model.std_px is not None:
        out["std_px"] = model.std_px
    if model.interval_px is not None:
        out["interval_px"] = [float(v) for v in model.interval_px]
        out["confidence"] = float(model.confidence)
    if model.uncertainty is not None:
        u = model.uncertainty
        out["covariance"] = {
            "parameters": list(PARAMETERS),
            "matrix": [[float(v) for v in row] for row in u.cov],
            "method": u.method,
        }
        if math.isfinite(u.dof):  # absent: infinite (the values taken as known)
            out["covariance"]["dof"] = float(u.dof)
    if model.sensor_width_mm is not None:
        out["sensor_width_mm"] = float(model.sensor_width_mm)
    if model.source:
        out["source"] = model.source
    return out


def write_json(model: CameraModel) -> str:
    """``focalgrid.camera/1`` JSON text."""
    return json.dumps(camera_dict(model), indent=1) + "\n"


def blender_settings(model: CameraModel) -> dict:
    """The Blender camera and render settings that reproduce K (see
    ``docs/conventions.md``): an explicit sensor fit, so the lens means one thing.

    With a known sensor width (across the image's x axis) the fit is HORIZONTAL;
    without, the frame's longer side spans :data:`DEFAULT_SENSOR_MM` (HORIZONTAL
    for landscape, VERTICAL for portrait, as Blender's AUTO does with a 36 mm
    sensor). Non-square pixels (fx != fy) go into the pixel aspect.
    """
    w, h = model.size("blender")
    if model.sensor_width_mm is not None:
        fit, sw = "HORIZONTAL", float(model.sensor_width_mm)
        sh = sw * h / w
    elif w >= h:
        fit, sw, sh = "HORIZONTAL", DEFAULT_SENSOR_MM, DEFAULT_SENSOR_MM * h / w
    else:
        fit, sw, sh = "VERTICAL", DEFAULT_SENSOR_MM * w / h, DEFAULT_SENSOR_MM
    ycor = model.fx / model.fy  # pixel_aspect_y / pixel_aspect_x
    ax, ay = (1.0, ycor) if ycor >= 1 else (1.0 / ycor, 1.0)
    viewfac = w if fit == "HORIZONTAL" else ycor * h
    sensor = sw if fit == "HORIZONTAL" else sh
    lens = model.fx * sensor / viewfac
    out = {
        "schema": BLENDER_SCHEMA,
        "sensor_fit": fit,
        "sensor_width_mm": sw,
        "sensor_height_mm": sh,
        "lens_mm": lens,
        "shift_x": (w / 2.0 - 0.5 - model.cx) / viewfac,
        "shift_y": (model.cy - (h / 2.0 - 0.5)) * ycor / viewfac,
        "resolution": [w, h],
        "resolution_percentage": 100,
        "pixel_aspect": [ax, ay],
        "focal_length_px": model.fx,
        "distortion_model": "none" if model.dist is None else "opencv",
        "dist_coeffs": None if model.dist is None else [float(v) for v in model.dist],
        "note": (
            "Blender's camera is a pinhole: dist_coeffs are kept for the round "
            "trip; undistort the photo before matching it"
        ),
    }
    if model.interval_px is not None:
        mm = lens / model.fx
        out["lens_interval_mm"] = [float(v) * mm for v in model.interval_px]
        out["confidence"] = float(model.confidence)
    return out


def write_blender(model: CameraModel) -> str:
    """``focalgrid.blender-camera/1`` JSON text."""
    _opencv_only(model, "blender")
    return json.dumps(blender_settings(model), indent=1) + "\n"


_WRITERS = {
    "opencv": write_opencv,
    "ros": write_ros,
    "colmap": write_colmap,
    "kalibr": write_kalibr,
    "json": write_json,
    "blender": write_blender,
}


def format_camera(model: CameraModel, fmt: str) -> str:
    """``model`` as the text of format ``fmt`` (one of :data:`FORMATS`).

    Raises:
        InputError: an unknown format, or a camera the format cannot hold
            (no image size; the division model; k3 for kalibr).
    """
    if fmt not in _WRITERS:
        raise InputError(f"unknown camera format {fmt!r}; one of {', '.join(FORMATS)}")
    return _WRITERS[fmt](model)


def write_tracking_camera(camera: TrackingCamera, fmt: str = "opencv") -> str:
    """A Movie Clip's tracking camera as the text of format ``fmt`` (one of
    :data:`FORMATS`): its focal length, OpenCV's principal point (Blender's
    ``principal_point_pixels`` converted, ``docs/conventions.md``), the
    distortion (POLYNOMIAL and BROWN as OpenCV's k1, k2, p1, p2, k3; DIVISION as
    focalgrid's division model, fitted: only ``json`` holds it), the clip's size
    and its sensor width. ``--camera-file`` reads the file back.

    Raises:
        InputError: a format that cannot hold the camera, or a tracking camera
            OpenCV's model cannot hold (:meth:`~.tracking.TrackingCamera.to_model`).
    """
    return format_camera(camera.to_model(), fmt)


# ------------------------------------------------------------------ exports
@dataclass(frozen=True)
class Export:
    """One ``--export FORMAT=PATH``."""

    format: str
    path: Path


def parse_export(text: str) -> Export:
    """``"FORMAT=PATH"`` -> :class:`Export` (not yet checked for writing).

    Raises:
        InputError: no ``=``, an unknown format or an empty path.
    """
    fmt, sep, path = str(text).partition("=")
    fmt = fmt.strip().lower()
    if not sep or not path.strip():
        raise InputError(
            f"--export expects FORMAT=PATH (FORMAT one of {', '.join(FORMATS)}), "
            f"got {text!r}"
        )
    if fmt not in FORMATS:
        raise InputError(
            f"--export: unknown format {fmt!r}; one of {', '.join(FORMATS)}"
        )
    return Export(fmt, Path(path.strip()))


def check_exports(texts) -> list[Export]:
    """Parse every ``--export`` value and check that each path can be written:
    its folder exists and is writable, it is not a folder, and no two exports
    share a path.

    Raises:
        InputError: the first problem found (nothing has been written).
    """
    exports = [parse_export(t) for t in (texts or ())]
    seen: dict[str, str] = {}
    for e in exports:
        key = os.path.abspath(e.path)
        if key in seen:
            raise InputError(
                f"--export: {e.path} is given twice ({seen[key]} and {e.format})"
            )
        seen[key] = e.format
        parent = e.path.parent
        if parent.exists() and not parent.is_dir():
            raise InputError(f"--export {e.format}: {parent} is not a folder")
        if not parent.is_dir():
            raise InputError(
                f"--export {e.format}: the folder of {e.path} does not exist"
            )
        if e.path.is_dir():
            raise InputError(f"--export {e.format}: {e.path} is a folder")
        if not os.access(parent, os.W_OK | os.X_OK) or (
            e.path.exists() and not os.access(e.path, os.W_OK)
        ):
            raise InputError(f"--export {e.format}: {e.path} is not writable")
    return exports


def export_files(model: CameraModel, exports) -> list[tuple[Path, str]]:
    """The (path, text) of every export, nothing written: a camera a format
    cannot hold fails here.

    Raises:
        InputError: a format cannot hold the camera.
    """
    return [(e.path, format_camera(model, e.format)) for e in exports]


def write_exports(model: CameraModel, exports) -> list[Export]:
    """Write ``model`` in every export's format: all texts are made first (so a
    camera a format cannot hold writes nothing), then written together
    (:func:`~.fileio.write_texts_atomic`).

    Raises:
        InputError: a format cannot hold the camera, or a file cannot be written
            (then none is).
    """
    from ..core import write_texts_atomic

    exports = list(exports)
    write_texts_atomic(export_files(model, exports))
    return exports
