"""Read a previous calibration's camera matrix and distortion from a file.

Used by ``--principal-point FILE`` (take cx, cy from it) and ``--camera-file FILE``
(principal point and distortion, the distortion normalised by the file's focal
length). Formats:

- OpenCV ``FileStorage`` YAML / XML / JSON (``cv2.FileStorage``), as written by
  OpenCV's calibration samples: keys ``camera_matrix`` / ``cameraMatrix`` / ``K`` /
  ``mtx`` (a 3x3 ``opencv-matrix``) and ``distortion_coefficients`` /
  ``dist_coeffs`` / ``distCoeffs`` / ``D`` / ``dist``; image size from
  ``image_width`` + ``image_height`` or ``image_size`` / ``imageSize``. ROS
  ``camera_info`` YAML (``camera_matrix: {rows, cols, data}``) is read the same way.
- Plain JSON: ``{"camera_matrix": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
  "dist_coeffs": [k1, k2, p1, p2, k3]}`` (same key aliases; a matrix may also be a
  flat list of 9 or a ``{"data": [...]}`` object), or ``{"fx", "fy", "cx", "cy"}``
  (and optionally ``k1`` ... ``k3``), optionally ``"image_size": [W, H]`` or
  ``"width"`` / ``"height"``.

Uncertainty of the calibration (optional; ``--camera-file`` propagates it into
f's interval):

- JSON ``"covariance": {"parameters": ["f", "cx", "cy", "k1", "k2", "p1", "p2",
  "k3"], "matrix": [[...]], "dof": n, "method": "..."}`` (any subset of those
  names, in any order), as ``focalgrid lens`` writes it;
- OpenCV's ``std_deviations_intrinsics`` / ``stdDeviationsIntrinsics``
  (``calibrateCameraExtended``'s order fx, fy, cx, cy, k1, k2, p1, p2, k3):
  standard deviations only, taken as independent;
- FileStorage YAML/XML: ``intrinsics_covariance`` (an 8x8 ``opencv-matrix`` in
  the order above) with ``covariance_dof``, or ``std_deviations_intrinsics``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .distortion import COEFFICIENT_NAMES
from .errors import InputError

_K_KEYS = (
    "camera_matrix",
    "cameraMatrix",
    "CameraMatrix",
    "K",
    "k",
    "mtx",
    "intrinsics",
)
_D_KEYS = (
    "distortion_coefficients",
    "dist_coeffs",
    "distCoeffs",
    "distortion",
    "D",
    "d",
    "dist",
)
_W_KEYS = ("image_width", "width", "imageWidth")
_H_KEYS = ("image_height", "height", "imageHeight")
_SIZE_KEYS = ("image_size", "imageSize", "size", "resolution")
_STD_KEYS = ("std_deviations_intrinsics", "stdDeviationsIntrinsics")
#: The calibration parameters a camera file's covariance may cover, in this order:
#: the focal length its distortion is normalised by, the principal point and
#: OpenCV's five distortion coefficients.
PARAMETERS: tuple[str, ...] = ("f", "cx", "cy", *COEFFICIENT_NAMES)


@dataclass(frozen=True)
class CameraUncertainty:
    """Covariance of a previous calibration's parameters (:data:`PARAMETERS`).

    Attributes:
        cov (ndarray (8, 8)): covariance over f (px), cx, cy (px) and k1, k2, p1,
            p2, k3; zero rows for parameters the file does not cover.
        dof (float): degrees of freedom of that estimate (a jackknife over n views:
            n - 1; inf when taken as known).
        method (str): how it was obtained, for the report.
    """

    cov: np.ndarray
    dof: float = math.inf
    method: str = ""

    def std(self) -> np.ndarray:
        """Standard deviations in the order of :data:`PARAMETERS`."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    def restricted(self, names) -> CameraUncertainty:
        """A copy covering only the parameters ``names`` (the others exact)."""
        keep = np.array([n in set(names) for n in PARAMETERS])
        cov = np.where(np.outer(keep, keep), self.cov, 0.0)
        return CameraUncertainty(cov, self.dof, self.method)

    def combined(self, other: CameraUncertainty | None) -> CameraUncertainty:
        """This and ``other`` (of other parameters) as independent: the covariances
        add, the degrees of freedom are the smaller."""
        if other is None:
            return self
        methods = "; ".join(m for m in (self.method, other.method) if m)
        return CameraUncertainty(
            self.cov + other.cov, min(self.dof, other.dof), methods
        )

    @property
    def is_zero(self) -> bool:
        return not np.any(np.diag(self.cov) > 0)


@dataclass(frozen=True)
class CameraFile:
    """What a calibration file holds (see :func:`read_camera_file`)."""

    K: np.ndarray
    dist: np.ndarray | None
    image_size: tuple[int, int] | None
    uncertainty: CameraUncertainty | None = None
    #: ``dist`` is the division model's lambda in k1 (``focalgrid.camera/1``'s
    #: ``"distortion_model": "division"``), not OpenCV's k1.
    division: bool = False

    @property
    def principal_point(self) -> tuple[float, float]:
        return (float(self.K[0, 2]), float(self.K[1, 2]))


def _check_cov(c: np.ndarray, path: Path, what: str) -> np.ndarray:
    if not np.all(np.isfinite(c)):
        raise InputError(f"{path}: {what} must be finite")
    c = 0.5 * (c + c.T)
    if np.any(np.diag(c) < 0) or np.linalg.eigvalsh(c).min() < -1e-9 * max(
        1e-300, float(np.abs(c).max())
    ):
        raise InputError(f"{path}: {what} is not positive semi-definite")
    return c


def _uncertainty_from_std(std, path: Path) -> CameraUncertainty:
    """OpenCV's ``stdDeviationsIntrinsics`` (fx, fy, cx, cy, k1, k2, p1, p2, k3,
    ...)."""
    s = np.asarray(std, dtype=float).reshape(-1)
    if s.size < 4 or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise InputError(
            f"{path}: std_deviations_intrinsics must hold >= 4 finite, non-negative "
            "values (fx, fy, cx, cy, k1, ...)"
        )
    v = np.zeros(len(PARAMETERS))
    v[0] = max(s[0], s[1])  # fx's is 0 when OpenCV fixed the aspect ratio
    v[1:3] = s[2:4]
    n = min(5, s.size - 4)
    v[3 : 3 + n] = s[4 : 4 + n]
    return CameraUncertainty(
        np.diag(v**2), math.inf, "standard deviations only (correlations unknown)"
    )


def _uncertainty_from_json(data, path: Path) -> CameraUncertainty | None:
    cov = data.get("covariance")
    if cov is None:
        std = _first(data, _STD_KEYS)
        return None if std is None else _uncertainty_from_std(std, path)
    if not isinstance(cov, dict):
        raise InputError(f"{path}: covariance must be an object with a matrix")
    names = list(cov.get("parameters", PARAMETERS))
    bad = [n for n in names if n not in PARAMETERS]
    if bad or len(set(names)) != len(names):
        raise InputError(
            f"{path}: covariance parameters must be distinct names of "
            f"{', '.join(PARAMETERS)}, got {names}"
        )
    m = _matrix(cov.get("matrix"), "covariance matrix", path)
    if m.shape != (len(names), len(names)):
        raise InputError(
            f"{path}: covariance matrix must be {len(names)}x{len(names)}, got "
            f"shape {m.shape}"
        )
    m = _check_cov(m, path, "the covariance matrix")
    full = np.zeros((len(PARAMETERS), len(PARAMETERS)))
    idx = [PARAMETERS.index(n) for n in names]
    full[np.ix_(idx, idx)] = m
    try:
        dof = float(cov.get("dof", math.inf))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: covariance dof must be a number") from exc
    if not dof > 0:
        raise InputError(f"{path}: covariance dof must be positive, got {dof}")
    return CameraUncertainty(full, dof, str(cov.get("method", "")))


def _matrix(value, name: str, path: Path) -> np.ndarray:
    if isinstance(value, dict):
        value = value.get("data", value.get("values"))
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: {name} is not numeric") from exc
    return a


def _camera_matrix(a: np.ndarray, path: Path) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.size != 9:
        raise InputError(f"{path}: camera matrix must have 9 entries, got {a.size}")
    K = a.reshape(3, 3)
    if not np.all(np.isfinite(K)) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"{path}: camera matrix has no positive focal lengths")
    if abs(K[2, 2]) > 0 and K[2, 2] != 1.0:
        K = K / K[2, 2]
    return K


def _dist(a: np.ndarray | None, path: Path) -> np.ndarray | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=float).reshape(-1)
    if a.size == 0:
        return None
    if a.size < 4 or not np.all(np.isfinite(a)):
        raise InputError(f"{path}: distortion vector must have >= 4 finite entries")
    if a.size > 5 and np.any(a[5:] != 0):
        raise InputError(
            f"{path}: only OpenCV's five-coefficient distortion model is supported "
            "(this file uses rational / thin-prism / tilt terms)"
        )
    out = np.zeros(5)
    out[: min(5, a.size)] = a[:5]
    return out


def _size(w, h, size) -> tuple[int, int] | None:
    if w is not None and h is not None:
        return (round(float(w)), round(float(h)))
    if size is not None:
        s = np.asarray(size, dtype=float).reshape(-1)
        if s.size == 2:
            return (round(float(s[0])), round(float(s[1])))
    return None


def _first(d: dict, keys: tuple[str, ...]):
    for k in keys:
        if k in d and d[k] is not None:
            return d[k]
    return None


def _from_json(data: dict, path: Path):
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    for nest in ("camera", "intrinsics", "calibration"):
        if isinstance(data.get(nest), dict) and _first(data, _K_KEYS) is None:
            inner = dict(data[nest])
            inner.update({k: v for k, v in data.items() if k != nest})
            data = inner
            break
    k = _first(data, _K_KEYS)
    if k is not None and not isinstance(k, (int, float)):
        K = _camera_matrix(_matrix(k, "camera matrix", path), path)
    elif all(n in data for n in ("fx", "cx", "cy")):
        fx = float(data["fx"])
        fy = float(data.get("fy", fx))
        K = _camera_matrix(
            np.array([[fx, 0, data["cx"]], [0, fy, data["cy"]], [0, 0, 1]]), path
        )
    else:
        raise InputError(
            f"{path}: no camera matrix (camera_matrix / K, or fx, fy, cx, cy)"
        )
    d = _first(data, _D_KEYS)
    if d is None and any(n in data for n in COEFFICIENT_NAMES):
        d = [float(data.get(n, 0.0)) for n in COEFFICIENT_NAMES]
    dist = _dist(None if d is None else _matrix(d, "distortion", path), path)
    size = _size(_first(data, _W_KEYS), _first(data, _H_KEYS), _first(data, _SIZE_KEYS))
    division = str(data.get("distortion_model", "")).lower() == "division"
    if division and (dist is None or np.any(dist[1:] != 0)):
        raise InputError(f"{path}: the division model has one coefficient (k1)")
    return CameraFile(K, dist, size, _uncertainty_from_json(data, path), division)


def _read_filestorage(path: Path):
    import cv2

    text = path.read_text(errors="replace")
    attempts = [text]
    if not text.lstrip().startswith(("%YAML", "<?xml", "<opencv", "{")):
        attempts.append("%YAML:1.0\n---\n" + text)
    fs = None
    for t in attempts:
        try:
            fs = cv2.FileStorage(t, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
        except (cv2.error, SystemError):  # SystemError: cv2's parser, some inputs
            fs = None
            continue
        if fs.isOpened() and not fs.root().empty():
            break
        fs = None
    if fs is None:
        raise InputError(
            f"{path}: cannot read as an OpenCV YAML/XML file (nor as ROS "
            "camera_info, COLMAP cameras.txt, Kalibr camchain or focalgrid / Blender "
            "camera JSON)"
        )

    def node_value(name):
        n = fs.getNode(name)
        if n.empty():
            return None
        if n.isMap() and not n.getNode("data").empty():
            # OpenCV matrices have a `dt` key and read with mat(); ROS maps do not.
            if not n.getNode("dt").empty():
                return n.mat()
            return _seq(n.getNode("data"))
        if n.isSeq():
            return _seq(n)
        if n.isReal() or n.isInt():
            return n.real()
        m = n.mat()
        return m

    def _seq(n):
        return [n.at(i).real() for i in range(n.size())]

    K = None
    for key in _K_KEYS:
        v = node_value(key)
        if v is not None and np.asarray(v).size == 9:
            K = _camera_matrix(np.asarray(v, dtype=float), path)
            break
    if K is None:
        fx = node_value("fx")
        cx, cy = node_value("cx"), node_value("cy")
        if fx is None or cx is None or cy is None:
            raise InputError(f"{path}: no camera matrix (camera_matrix / K) found")
        fy = node_value("fy") or fx
        K = _camera_matrix(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), path)
    d = None
    for key in _D_KEYS:
        v = node_value(key)
        if v is not None:
            d = np.asarray(v, dtype=float)
            break
    dist = _dist(d, path)
    w = next((node_value(k) for k in _W_KEYS if node_value(k) is not None), None)
    h = next((node_value(k) for k in _H_KEYS if node_value(k) is not None), None)
    s = next((node_value(k) for k in _SIZE_KEYS if node_value(k) is not None), None)
    unc = None
    c = node_value("intrinsics_covariance")
    if c is not None:
        c = np.asarray(c, dtype=float)
        n = len(PARAMETERS)
        if c.size != n * n:
            raise InputError(
                f"{path}: intrinsics_covariance must be an {n}x{n} matrix over "
                f"{', '.join(PARAMETERS)}"
            )
        c = _check_cov(c.reshape(n, n), path, "intrinsics_covariance")
        dof = node_value("covariance_dof")
        unc = CameraUncertainty(c, math.inf if dof is None else float(dof), "")
    else:
        std = next((v for k in _STD_KEYS if (v := node_value(k)) is not None), None)
        if std is not None:
            unc = _uncertainty_from_std(std, path)
    fs.release()
    return CameraFile(K, dist, _size(w, h, s), unc)


def read_camera_file(path: str | Path) -> CameraFile:
    """Read a calibration file: camera matrix, distortion, image size and, when the
    file has it, the calibration's uncertainty.

    Args:
        path (str | Path): OpenCV FileStorage YAML/XML/JSON, ROS camera_info YAML,
            plain JSON (see the module docstring), or a COLMAP cameras.txt, Kalibr
            camchain or Blender camera JSON (:mod:`.camera_formats`).

    Returns:
        CameraFile: K (3x3, pixels), dist ((5,) or None), image size ((W, H) or
        None) and uncertainty (:class:`CameraUncertainty` or None).

    Raises:
        InputError: if the file is missing or holds no usable camera matrix, or
            its covariance is malformed.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"camera file not found: {p}")
    text = p.read_text(errors="replace")
    from .camera_formats import read_other_format

    other = read_other_format(p, text)
    if other is not None:
        return other
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError:
            data = None
        # OpenCV FileStorage JSON stores matrices as {"type_id": "opencv-matrix", ...}
        if isinstance(data, dict) and "opencv-matrix" not in text:
            return _from_json(data, p)
    return _read_filestorage(p)


def load_camera_file(
    path: str | Path,
) -> tuple[np.ndarray, np.ndarray | None, tuple[int, int] | None]:
    """Read a camera matrix, distortion and image size from a calibration file.

    Args:
        path (str | Path): OpenCV FileStorage YAML/XML/JSON, ROS camera_info YAML or
            plain JSON (see the module docstring).

    Returns:
        tuple: K (ndarray (3, 3), pixels), dist (ndarray (5,) k1, k2, p1, p2, k3, or
        None if the file has none), image_size ((W, H) or None).

    Raises:
        InputError: if the file is missing or holds no usable camera matrix.
    """
    cf = read_camera_file(path)
    return cf.K, cf.dist, cf.image_size


def principal_point_uncertainty(text: str) -> CameraUncertainty | None:
    """The principal point's covariance when ``--principal-point`` names a file
    that has one (None for 'cx,cy' or a file without)."""
    t = str(text).strip()
    if not Path(t).is_file():
        return None
    unc = read_camera_file(t).uncertainty
    return None if unc is None else unc.restricted(("cx", "cy"))


def principal_point_from_file(path: str | Path) -> tuple[float, float]:
    """(cx, cy) pixels from a calibration file (see :func:`load_camera_file`)."""
    K, _, _ = load_camera_file(path)
    return (float(K[0, 2]), float(K[1, 2]))


def parse_principal_point(text: str) -> tuple[float, float]:
    """``--principal-point`` value: ``"cx,cy"`` in pixels, or a calibration file.

    Raises:
        InputError: if it is neither two numbers nor a readable file.
    """
    t = str(text).strip()
    parts = [s for s in t.replace(",", " ").split() if s]
    if len(parts) == 2:
        try:
            cx, cy = float(parts[0]), float(parts[1])
        except ValueError:
            pass
        else:
            if math.isfinite(cx) and math.isfinite(cy):
                return (cx, cy)
    if Path(t).is_file():
        return principal_point_from_file(t)
    raise InputError(
        f"--principal-point expects 'cx,cy' (pixels) or a calibration file, got {t!r}"
    )
