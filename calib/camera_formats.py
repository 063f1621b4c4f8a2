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
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import InputError
from .intrinsics_io import PARAMETERS, CameraFile, CameraUncertainty

#: The export formats, in the order the help lists them.
FORMATS: tuple[str, ...] = ("opencv", "ros", "colmap", "kalibr", "json", "blender")
#: ``schema`` of the focalgrid camera JSON.
CAMERA_SCHEMA = "focalgrid.camera/1"
#: ``schema`` of the Blender camera JSON.
BLENDER_SCHEMA = "focalgrid.blender-camera/1"
#: The sensor size (mm) assumed along the frame's longer side when the sensor is not
#: known: a full-frame 36 mm, so the lens is the 35 mm-style equivalent of a 3:2
#: frame (Blender's default sensor width).
DEFAULT_SENSOR_MM = 36.0
#: The 35 mm film diagonal (mm) used for the 35 mm equivalent focal length.
FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)
#: COLMAP's image origin is the top-left corner of the top-left pixel, whose
#: centre is (0.5, 0.5); focalgrid's (and OpenCV's) is that centre: + this.
COLMAP_OFFSET_PX = 0.5

_COLMAP_PARAMS = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k1"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": (
        *("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
        *("k3", "k4", "k5", "k6"),
    ),
}


@dataclass(frozen=True)
class CameraModel:
    """A calibrated pinhole camera with OpenCV's five-coefficient distortion.

    Attributes:
        K (ndarray (3, 3)): the camera matrix, pixels, pixel (0, 0) the centre of
            the top-left pixel.
        dist (ndarray (5,) | None): k1, k2, p1, p2, k3 normalised by K[0, 0]
            (OpenCV's definition); None: no distortion (a pinhole).
        image_size (tuple[int, int] | None): (W, H) pixels.
        uncertainty (CameraUncertainty | None): covariance over
            :data:`~.intrinsics_io.PARAMETERS` (f, cx, cy, k1, k2, p1, p2, k3).
        interval_px (tuple[float, float] | None): f's interval at ``confidence``.
        confidence (float | None): the interval's level.
        estimated (tuple[str, ...]): the names of :data:`PARAMETERS` that were
            estimated (the others were given or fixed).
        division (bool): ``dist`` is the division model's lambda in k1 (only the
            ``json`` format can hold it).
        sensor_width_mm (float | None): the sensor width across the image's x axis
            when known (the Blender file's sensor).
        source (str): what produced it, for the files' comments.
    """

    K: np.ndarray
    dist: np.ndarray | None = None
    image_size: tuple[int, int] | None = None
    uncertainty: CameraUncertainty | None = field(default=None, repr=False)
    interval_px: tuple[float, float] | None = None
    confidence: float | None = None
    estimated: tuple[str, ...] = ()
    division: bool = False
    sensor_width_mm: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=float).reshape(3, 3)
        if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0):
            raise InputError("a camera matrix needs finite, positive focal lengths")
        object.__setattr__(self, "K", K)
        if self.dist is not None:
            d = np.zeros(5)
            a = np.asarray(self.dist, dtype=float).reshape(-1)
            d[: min(5, a.size)] = a[:5]
            object.__setattr__(self, "dist", d)
        if self.image_size is not None:
            w, h = (int(v) for v in self.image_size)
            object.__setattr__(self, "image_size", (w, h))
        bad = [n for n in self.estimated if n not in PARAMETERS]
        if bad:
            raise InputError(f"unknown estimated parameters {bad}")

    # ------------------------------------------------------------- accessors
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def coefficients(self) -> np.ndarray:
        """(k1, k2, p1, p2, k3); zeros for a pinhole."""
        return np.zeros(5) if self.dist is None else self.dist

    @property
    def std_px(self) -> float | None:
        """σ of f (pixels) when the covariance is known."""
        if self.uncertainty is None:
            return None
        return float(self.uncertainty.std()[0])

    def size(self, fmt: str) -> tuple[int, int]:
        if self.image_size is None:
            raise InputError(f"{fmt} needs the image size, and this camera has none")
        return self.image_size

    # ------------------------------------------------------------ builders
    @classmethod
    def from_calibration(
        cls,
        cal,
        *,
        camera_uncertainty: CameraUncertainty | None = None,
        source: str = "focalgrid calibrate",
    ) -> CameraModel:
        """The camera of a :class:`~.pipeline.Calibration`: f, the principal point
        it is conditional on, and the distortion re-expressed with f.

        The covariance holds f's variance (the whole budget: lines, distortion,
        camera file), an estimated distortion's covariance and, from
        ``camera_uncertainty`` (the camera file the photo used), the principal
        point's and a given distortion's; cross-covariances between those blocks
        are not carried.
        """
        f = float(cal.focal_length_px)
        cx, cy = (float(v) for v in cal.principal_point_px)
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        cov = np.zeros((len(PARAMETERS), len(PARAMETERS)))
        cov[0, 0] = float(cal.std_px) ** 2
        estimated = ["f"]
        dist, division = None, False
        d = cal.distortion
        if d is not None and hasattr(d, "with_reference_focal"):
            ref = d.reference_focal_px
            dd = d.with_reference_focal(f)
            dist, division = dd.coefficients, bool(dd.division)
            if d.estimated:
                cov[3:, 3:] = dd.covariance
                estimated += [
                    n for n, s in zip(PARAMETERS[3:], dd.std, strict=True) if s > 0
                ]
            elif camera_uncertainty is not None and ref is not None:
                q = f / ref
                g = np.array([q**2, q**4, q, q, q**6])
                cov[3:, 3:] = np.outer(g, g) * camera_uncertainty.cov[3:, 3:]
        if camera_uncertainty is not None:
            cov[1:3, 1:3] = camera_uncertainty.cov[1:3, 1:3]
        method = (
            f"{source}: var f from the interval's budget; other blocks from the "
            "estimate or the camera file; cross-covariances not carried"
        )
        unc = CameraUncertainty(cov, float(cal.dof), method)
        return cls(
            K,
            dist,
            tuple(cal.image_size),
            unc,
            tuple(float(v) for v in cal.ci_px),
            float(cal.confidence),
            tuple(estimated),
            division,
            cal.sensor_width_mm,
            source,
        )

    @classmethod
    def from_lens(cls, lens, *, confidence: float = 0.95) -> CameraModel:
        """The camera of a :class:`~.lens.LensCalibration` (jackknife covariance,
        n - 1 degrees of freedom; f's interval a Student t one)."""
        from .stats import quantile

        n = len(lens.views)
        unc = CameraUncertainty(
            np.asarray(lens.covariance, dtype=float),
            float(n - 1),
            f"jackknife over {n} views",
        )
        f, s = float(lens.camera_matrix[0, 0]), float(unc.std()[0])
        t = quantile(confidence, unc.dof)
        return cls(
            lens.camera_matrix,
            lens.dist_coeffs,
            tuple(lens.image_size),
            unc,
            (f - t * s, f + t * s),
            confidence,
            PARAMETERS,
            source="focalgrid lens",
        )

    @classmethod
    def from_camera_file(cls, cf: CameraFile, *, source: str = "") -> CameraModel:
        """A :class:`~.intrinsics_io.CameraFile` as a model."""
        return cls(
            cf.K,
            cf.dist,
            cf.image_size,
            cf.uncertainty,
            division=bool(getattr(cf, "division", False)),
            source=source,
        )

    def camera_file(self) -> CameraFile:
        """The model as :func:`~.intrinsics_io.read_camera_file` returns it."""
        return CameraFile(
            self.K.copy(),
            None if self.dist is None else self.dist.copy(),
            self.image_size,
            self.uncertainty,
            division=self.division,
        )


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
    params = " ".join(_num(value[p]) for p in _COLMAP_PARAMS[name])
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


def write_exports(model: CameraModel, exports) -> list[Export]:
    """Write ``model`` in every export's format: all texts are made first (so a
    camera a format cannot hold writes nothing), then written together
    (:func:`~.fileio.write_texts_atomic`).

    Raises:
        InputError: a format cannot hold the camera, or a file cannot be written.
    """
    from .fileio import write_texts_atomic

    exports = list(exports)
    texts = [(e.path, format_camera(model, e.format)) for e in exports]
    try:
        write_texts_atomic(texts)
    except OSError as exc:
        raise InputError(f"--export: cannot write: {exc}") from exc
    return exports


# ------------------------------------------------------------------ readers
def _colmap_lines(text: str) -> list[list[str]] | None:
    rows = [
        line.split()
        for line in text.splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        return None
    for r in rows:
        if len(r) < 5 or not r[0].isdigit() or not re.fullmatch(r"[A-Z_]+", r[1]):
            return None
    return rows


def _read_colmap(rows: list[list[str]], path: Path) -> CameraFile:
    if len(rows) != 1:
        raise InputError(
            f"{path}: a COLMAP cameras.txt with {len(rows)} cameras; focalgrid reads "
            "one camera per file"
        )
    _, name, w, h, *values = rows[0]
    if name not in _COLMAP_PARAMS:
        raise InputError(
            f"{path}: COLMAP camera model {name} is not supported (one of "
            f"{', '.join(_COLMAP_PARAMS)})"
        )
    names = _COLMAP_PARAMS[name]
    if len(values) != len(names):
        raise InputError(
            f"{path}: COLMAP {name} has {len(names)} parameters, got {len(values)}"
        )
    try:
        p = dict(zip(names, (float(v) for v in values), strict=True))
        size = (int(w), int(h))
    except ValueError as exc:
        raise InputError(f"{path}: COLMAP camera line is not numeric") from exc
    if any(p.get(k, 0.0) != 0 for k in ("k4", "k5", "k6")):
        raise InputError(
            f"{path}: FULL_OPENCV with k4-k6 (the rational model) is not supported"
        )
    fx = p.get("fx", p.get("f"))
    fy = p.get("fy", fx)
    cx, cy = p["cx"] - COLMAP_OFFSET_PX, p["cy"] - COLMAP_OFFSET_PX
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if not (fx > 0 and fy > 0):
        raise InputError(f"{path}: COLMAP camera has no positive focal length")
    dist = None
    if len(names) > 3 + (name == "PINHOLE"):
        dist = np.array([p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")])
    return CameraFile(K, dist, size, None)


def _yaml_scalar(text: str):
    t = text.strip()
    if t.startswith("["):
        try:
            return json.loads(t)
        except json.JSONDecodeError:
            inner = t.strip("[]").strip()
            return [_yaml_scalar(v) for v in inner.split(",")] if inner else []
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    low = t.lower()
    if low in ("null", "~", ""):
        return None
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def parse_simple_yaml(text: str, path: Path | str = "YAML") -> dict:
    """A strict reader for the YAML subset camera files use: block maps by
    indentation, scalars, flow sequences and block sequences of scalars or flow
    sequences (Kalibr's ``T_cam_imu``). Anything else is an error.

    Raises:
        InputError: text outside that subset.
    """
    lines: list[tuple[int, str]] = []
    for raw in text.splitlines():
        s = re.sub(r"(^|\s)#.*$", "", raw).rstrip()
        if not s.strip() or s.startswith("%") or s.strip() in ("---", "..."):
            continue
        if "\t" in s[: len(s) - len(s.lstrip())]:
            raise InputError(f"{path}: tabs in YAML indentation")
        lines.append((len(s) - len(s.lstrip(" ")), s.strip()))
    pos = 0

    def is_item(s: str) -> bool:
        return s == "-" or s.startswith("- ")

    def block(indent: int):
        nonlocal pos
        if is_item(lines[pos][1]):
            out_list = []
            while (
                pos < len(lines) and lines[pos][0] == indent and is_item(lines[pos][1])
            ):
                item = lines[pos][1][1:].strip()
                if re.match(r"^[^\[\"']+:\s", item + " "):
                    raise InputError(f"{path}: maps inside YAML lists are not read")
                out_list.append(_yaml_scalar(item))
                pos += 1
            return out_list
        out: dict = {}
        while pos < len(lines) and lines[pos][0] == indent:
            s = lines[pos][1]
            m = re.match(r"^([^:\[\]{}]+?|\"[^\"]*\"|'[^']*'):(\s+(.*))?$", s)
            if not m or is_item(s):
                raise InputError(f"{path}: cannot read YAML line {s!r}")
            key = m.group(1).strip().strip("'\"")
            rest = (m.group(3) or "").strip()
            pos += 1
            if rest and not rest.startswith(("!", "&", "*", "|", ">", "{")):
                out[key] = _yaml_scalar(rest)
            elif rest:
                raise InputError(f"{path}: YAML feature {rest[:1]!r} is not read")
            elif pos < len(lines) and (
                lines[pos][0] > indent
                or (lines[pos][0] == indent and is_item(lines[pos][1]))
            ):
                out[key] = block(lines[pos][0])
            else:
                out[key] = None
        return out

    if not lines:
        raise InputError(f"{path}: empty YAML")
    result = block(lines[0][0])
    if pos != len(lines) or not isinstance(result, dict):
        raise InputError(
            f"{path}: cannot read YAML line {lines[min(pos, len(lines) - 1)][1]!r}"
        )
    return result


def _numbers(value, n: int | None, what: str, path: Path) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: {what} is not numeric") from exc
    if (n is not None and a.size != n) or not np.all(np.isfinite(a)):
        raise InputError(f"{path}: {what} must be {n} finite numbers")
    return a


def _read_kalibr(data: dict, path: Path) -> CameraFile:
    cams = sorted(k for k in data if re.fullmatch(r"cam\d+", str(k)))
    if len(cams) != 1:
        raise InputError(
            f"{path}: a Kalibr camchain with {len(cams)} cameras; focalgrid reads "
            "one camera per file"
        )
    cam = data[cams[0]]
    if not isinstance(cam, dict):
        raise InputError(f"{path}: {cams[0]} is not a map")
    if str(cam.get("camera_model", "pinhole")) != "pinhole":
        raise InputError(
            f"{path}: Kalibr camera_model {cam.get('camera_model')!r} is not "
            "supported (pinhole)"
        )
    fu, fv, pu, pv = _numbers(cam.get("intrinsics"), 4, "intrinsics", path)
    model = str(cam.get("distortion_model", "none"))
    coeffs = cam.get("distortion_coeffs") or []
    if model == "radtan":
        d4 = _numbers(coeffs, 4, "radtan distortion_coeffs", path)
        dist = np.concatenate([d4, [0.0]])
    elif model == "none":
        dist = None
    else:
        raise InputError(
            f"{path}: Kalibr distortion_model {model!r} is not supported (radtan)"
        )
    w, h = _numbers(cam.get("resolution"), 2, "resolution", path)
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    if not (fu > 0 and fv > 0):
        raise InputError(f"{path}: Kalibr intrinsics have no positive focal length")
    return CameraFile(K, dist, (round(w), round(h)), None)


def _read_blender(data: dict, path: Path) -> CameraFile:
    from .camera import blender_intrinsics

    try:
        w, h = (int(v) for v in data["resolution"])
        ax, ay = (float(v) for v in data.get("pixel_aspect", (1.0, 1.0)))
        bi = blender_intrinsics(
            float(data["lens_mm"]),
            float(data["sensor_width_mm"]),
            w,
            h,
            sensor_height_mm=float(data.get("sensor_height_mm", 24.0)),
            sensor_fit=str(data.get("sensor_fit", "AUTO")),
            resolution_percentage=float(data.get("resolution_percentage", 100)),
            pixel_aspect_x=ax,
            pixel_aspect_y=ay,
            shift_x=float(data.get("shift_x", 0.0)),
            shift_y=float(data.get("shift_y", 0.0)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: incomplete Blender camera file ({exc})") from exc
    K = np.array([[bi.fx, 0.0, bi.cx], [0.0, bi.fy, bi.cy], [0.0, 0.0, 1.0]])
    d = data.get("dist_coeffs")
    dist = None if d is None else _numbers(d, 5, "dist_coeffs", path)
    return CameraFile(K, dist, (bi.width_px, bi.height_px), None)


def read_other_format(path: Path, text: str) -> CameraFile | None:
    """A COLMAP cameras.txt, Kalibr camchain or Blender camera JSON, or None when
    ``text`` is none of those (the OpenCV, ROS and plain JSON readers of
    :func:`~.intrinsics_io.read_camera_file` then apply)."""
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError:
            return None
        if isinstance(data, dict) and data.get("schema") == BLENDER_SCHEMA:
            return _read_blender(data, path)
        return None
    rows = _colmap_lines(text)
    if rows is not None:
        return _read_colmap(rows, path)
    if re.search(r"(?m)^cam\d+:\s*$", text) and "intrinsics:" in text:
        return _read_kalibr(parse_simple_yaml(text, path), path)
    return None


def read_camera(path: str | Path) -> CameraModel:
    """Any camera file :func:`~.intrinsics_io.read_camera_file` reads (every
    format of :data:`FORMATS`), as a :class:`CameraModel`; a focalgrid JSON's
    interval and estimated parameters come along."""
    from .intrinsics_io import read_camera_file

    p = Path(path)
    cf = read_camera_file(p)
    model = CameraModel.from_camera_file(cf, source=str(p))
    try:
        data = json.loads(p.read_text())
    except (ValueError, OSError):
        return model
    if isinstance(data, dict) and data.get("schema") == BLENDER_SCHEMA:
        # the sensor across the image's x axis, when the file's fit says it is
        fit = str(data.get("sensor_fit", "AUTO")).upper()
        w, h = cf.image_size
        if fit == "HORIZONTAL" or (fit == "AUTO" and w >= h):
            return replace(model, sensor_width_mm=float(data["sensor_width_mm"]))
        return model
    if isinstance(data, dict) and data.get("schema") == CAMERA_SCHEMA:
        iv, conf = data.get("interval_px"), data.get("confidence")
        est = tuple(n for n in data.get("estimated", ()) if n in PARAMETERS)
        sensor = data.get("sensor_width_mm")
        sensor = None if sensor is None else float(sensor)
        return CameraModel(
            cf.K,
            cf.dist,
            cf.image_size,
            cf.uncertainty,
            None if iv is None else (float(iv[0]), float(iv[1])),
            None if conf is None else float(conf),
            est,
            model.division,
            sensor,
            str(data.get("source", p)),
        )
    return model
