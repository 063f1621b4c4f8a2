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

Hostile files are refused in one :class:`InputError`: a file is read only up to
:data:`MAX_CAMERA_FILE_BYTES` and nested at most :data:`MAX_CAMERA_FILE_DEPTH`
deep (both checked before parsing), integers have at most
:data:`~..core.MAX_INT_DIGITS` digits, and what is read is checked
(:func:`check_camera_file`): finite numbers of the right shapes, a positive
focal length, an image size of whole pixels, a principal point near the image
and a distortion that does not fold over inside it.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..core import (
    MAX_INT_DIGITS,
    InputError,
    bracket_depth,
    is_file,
    loads_json_capped,
    read_text_capped,
)
from .camerafile import (
    BLENDER_SCHEMA,
    CAMERA_SCHEMA,
    COLMAP_OFFSET_PX,
    COLMAP_PARAMS,
    PARAMETERS,
    CameraFile,
    CameraModel,
    CameraUncertainty,
)
from .distortion import COEFFICIENT_NAMES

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

#: A camera file is read only up to this size: real ones (OpenCV, ROS, Kalibr,
#: COLMAP, focalgrid's JSON with its 8x8 covariance) are 0.3-4 KB.
MAX_CAMERA_FILE_BYTES = 1 << 20
#: How deep a camera file may nest (maps, lists, XML elements): real ones nest
#: 3 (OpenCV's matrix: root, matrix, data) to 4 (a Kalibr T_cam_imu row, a
#: JSON covariance row).
MAX_CAMERA_FILE_DEPTH = 16
#: A matrix in a camera file may be at most this many rows or columns (the
#: largest real one is the 8x8 covariance).
MAX_MATRIX_SIDE = 64
#: An image side in a camera file may be at most this many pixels.
MAX_IMAGE_SIDE_PX = 1_000_000
#: A focal length may be at most this many times the image's longer side (a
#: field of view of 0.06 degrees; a 2000 mm lens on a 6 mm sensor is 330).
MAX_FOCAL_PER_SIDE = 1000.0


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
    names = cov.get("parameters", PARAMETERS)
    if not isinstance(names, (list, tuple)) or not all(
        isinstance(n, str) for n in names
    ):
        raise InputError(f"{path}: covariance parameters must be a list of names")
    names = list(names)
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


def _size(w, h, size, path: Path | str = "camera file") -> tuple[int, int] | None:
    if w is not None and h is not None:
        pair = [w, h]
    elif size is not None:
        pair = size
        if isinstance(pair, dict):
            pair = [pair.get("width"), pair.get("height")]
    else:
        return None
    try:
        s = np.asarray(pair, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"{path}: the image size must be two whole numbers of pixels"
        ) from exc
    if s.size != 2:
        return None
    if not np.all(np.isfinite(s)) or np.any(s != np.round(s)):
        raise InputError(
            f"{path}: the image size must be two whole numbers of pixels, got "
            f"{s.tolist()}"
        )
    if np.any(s < 1) or np.any(s > MAX_IMAGE_SIDE_PX):
        raise InputError(
            f"{path}: the image size {s[0]:.6g}x{s[1]:.6g} is not one a camera "
            f"makes (1 to {MAX_IMAGE_SIDE_PX} px a side)"
        )
    return (int(s[0]), int(s[1]))


def _first(d: dict, keys: tuple[str, ...]):
    for k in keys:
        if k in d and d[k] is not None:
            return d[k]
    return None


def _scalar(value, what: str, path: Path) -> float:
    """A JSON number (not a bool, a string or a list)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{path}: {what} must be a number, got {value!r:.40}")
    return float(value)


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
        fx = _scalar(data["fx"], "fx", path)
        fy = _scalar(data.get("fy", fx), "fy", path)
        cx, cy = _scalar(data["cx"], "cx", path), _scalar(data["cy"], "cy", path)
        K = _camera_matrix(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), path)
    else:
        raise InputError(
            f"{path}: no camera matrix (camera_matrix / K, or fx, fy, cx, cy)"
        )
    d = _first(data, _D_KEYS)
    if d is None and any(n in data for n in COEFFICIENT_NAMES):
        d = [_scalar(data.get(n, 0.0), n, path) for n in COEFFICIENT_NAMES]
    dist = _dist(None if d is None else _matrix(d, "distortion", path), path)
    size = _size(
        _first(data, _W_KEYS), _first(data, _H_KEYS), _first(data, _SIZE_KEYS), path
    )
    division = str(data.get("distortion_model", "")).lower() == "division"
    if division and (dist is None or np.any(dist[1:] != 0)):
        raise InputError(f"{path}: the division model has one coefficient (k1)")
    return CameraFile(K, dist, size, _uncertainty_from_json(data, path), division)


def _open_filestorage(text: str, path: Path):
    """``cv2.FileStorage`` of the text (with a YAML header added when it has
    none), its root a map; InputError when OpenCV cannot parse it."""
    import cv2

    attempts = [text]
    if not text.lstrip().startswith(("%YAML", "<?xml", "<opencv", "{")):
        attempts.append("%YAML:1.0\n---\n" + text)
    for t in attempts:
        try:
            fs = cv2.FileStorage(t, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
        except (cv2.error, SystemError):  # SystemError: cv2's parser, some inputs
            continue
        if fs.isOpened() and not fs.root().empty():
            if not fs.root().isMap():
                fs.release()
                raise InputError(f"{path}: a camera file is a map of named values")
            return fs
    raise InputError(
        f"{path}: cannot read as an OpenCV YAML/XML file (nor as ROS "
        "camera_info, COLMAP cameras.txt, Kalibr camchain or focalgrid / Blender "
        "camera JSON)"
    )


class _Nodes:
    """A FileStorage's named values as numbers, read field by field: cv2's own
    ``FileNode.mat()`` corrupts the heap on a negative size (``rows: 5, cols:
    -1``), so it is never called."""

    def __init__(self, fs, path: Path):
        self.fs, self.path = fs, path

    def value(self, name: str):
        """A number, a list of numbers or a matrix; None when absent."""
        n = self.fs.getNode(name)
        if n.empty():
            return None
        if n.isString():
            raise InputError(f"{self.path}: {name} must be numbers, got text")
        if n.isMap() and not n.getNode("data").empty():
            # OpenCV matrices have a `dt` key; ROS maps do not
            if not n.getNode("dt").empty():
                return self._matrix(n, name)
            return self._seq(n.getNode("data"), name)
        if n.isSeq():
            return self._seq(n, name)
        if n.isReal() or n.isInt():
            return n.real()
        raise InputError(f"{self.path}: {name} must be numbers")

    def first(self, keys: tuple[str, ...]):
        """The value of the first of ``keys`` present, or None."""
        return next((v for k in keys if (v := self.value(k)) is not None), None)

    def _shape(self, n, name: str) -> tuple[int, int]:
        sizes = n.getNode("sizes")  # !!opencv-nd-matrix (OpenCV 5's 1-D arrays)
        if sizes.isSeq():
            dims = [sizes.at(i) for i in range(sizes.size())]
            if not (1 <= len(dims) <= 2 and all(d.isInt() for d in dims)):
                raise InputError(f"{self.path}: {name}'s sizes must be 1 or 2 integers")
            shape = [int(d.real()) for d in dims]
            return shape[0], shape[1] if len(shape) == 2 else 1
        rows, cols = n.getNode("rows"), n.getNode("cols")
        if not (rows.isInt() and cols.isInt()):
            raise InputError(f"{self.path}: {name}'s rows and cols must be integers")
        return int(rows.real()), int(cols.real())

    def _matrix(self, n, name: str) -> np.ndarray:
        r, c = self._shape(n, name)
        dt = n.getNode("dt")
        m = re.fullmatch(r"([1-4]?)([ucwsifdh])", dt.string() if dt.isString() else "")
        if not m:
            raise InputError(f"{self.path}: {name} has no OpenCV element type (dt)")
        channels = int(m.group(1) or 1)
        if not (1 <= r <= MAX_MATRIX_SIDE and 1 <= c <= MAX_MATRIX_SIDE):
            raise InputError(
                f"{self.path}: {name} is {r}x{c}; a camera file's matrices are 1 to "
                f"{MAX_MATRIX_SIDE} a side"
            )
        data = self._seq(n.getNode("data"), name)
        if len(data) != r * c * channels:
            raise InputError(
                f"{self.path}: {name} holds {len(data)} numbers for {r}x{c}x{channels}"
            )
        return np.asarray(data, dtype=float).reshape(r, c * channels)

    def _seq(self, n, name: str) -> list[float]:
        if not n.isSeq():
            raise InputError(f"{self.path}: {name} must be a list of numbers")
        items = [n.at(i) for i in range(n.size())]
        if not all(i.isReal() or i.isInt() for i in items):
            raise InputError(f"{self.path}: {name} must be a list of numbers")
        return [i.real() for i in items]


def _filestorage_matrix(nodes: _Nodes, path: Path) -> np.ndarray:
    for key in _K_KEYS:
        v = nodes.value(key)
        if v is not None and np.asarray(v).size == 9:
            return _camera_matrix(np.asarray(v, dtype=float), path)
    fx = nodes.value("fx")
    cx, cy = nodes.value("cx"), nodes.value("cy")
    if fx is None or cx is None or cy is None:
        raise InputError(f"{path}: no camera matrix (camera_matrix / K) found")
    fy = nodes.value("fy") or fx
    return _camera_matrix(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), path)


def _filestorage_uncertainty(nodes: _Nodes, path: Path) -> CameraUncertainty | None:
    c = nodes.value("intrinsics_covariance")
    if c is None:
        std = nodes.first(_STD_KEYS)
        return None if std is None else _uncertainty_from_std(std, path)
    c = np.asarray(c, dtype=float)
    n = len(PARAMETERS)
    if c.size != n * n:
        raise InputError(
            f"{path}: intrinsics_covariance must be an {n}x{n} matrix over "
            f"{', '.join(PARAMETERS)}"
        )
    c = _check_cov(c.reshape(n, n), path, "intrinsics_covariance")
    dof = nodes.value("covariance_dof")
    return CameraUncertainty(c, math.inf if dof is None else float(dof), "")


def _read_filestorage(path: Path, text: str) -> CameraFile:
    fs = _open_filestorage(text, path)
    try:
        nodes = _Nodes(fs, path)
        K = _filestorage_matrix(nodes, path)
        d = nodes.first(_D_KEYS)
        dist = _dist(None if d is None else np.asarray(d, dtype=float), path)
        size = _size(
            nodes.first(_W_KEYS), nodes.first(_H_KEYS), nodes.first(_SIZE_KEYS), path
        )
        return CameraFile(K, dist, size, _filestorage_uncertainty(nodes, path))
    finally:
        fs.release()


def read_camera_file(path: str | Path) -> CameraFile:
    """Read a calibration file: camera matrix, distortion, image size and, when the
    file has it, the calibration's uncertainty.

    Args:
        path (str | Path): OpenCV FileStorage YAML/XML/JSON, ROS camera_info YAML,
            plain JSON (see the module docstring), or a COLMAP cameras.txt, Kalibr
            camchain or Blender camera JSON (:mod:`.camera_formats`).

    Returns:
        CameraFile: K (3x3, pixels), dist ((5,) or None), image size ((W, H) or
        None) and uncertainty (:class:`CameraUncertainty` or None), checked
        (:func:`check_camera_file`).

    Raises:
        InputError: if the file is missing, larger than
            :data:`MAX_CAMERA_FILE_BYTES`, nested deeper than
            :data:`MAX_CAMERA_FILE_DEPTH`, holds no usable camera matrix, or
            anything in it is malformed or implausible.
    """
    p = Path(path)
    text = _camera_text(p)
    try:
        cf = _parse_camera_text(p, text)
    except InputError:
        raise
    except (
        RecursionError,
        ValueError,
        TypeError,
        KeyError,
        IndexError,
        OverflowError,
        SystemError,
    ) as exc:
        raise InputError(
            f"{p}: not a camera file focalgrid can read ({_why(exc)})"
        ) from exc
    except Exception as exc:
        import cv2

        if isinstance(exc, cv2.error):
            raise InputError(
                f"{p}: not a camera file focalgrid can read (OpenCV's parser: "
                f"{_why(exc)})"
            ) from exc
        raise
    return check_camera_file(cf, p)


def _why(exc: BaseException) -> str:
    """An exception's message on one line, short."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 120 else text[:117] + "..."


def _camera_text(p: Path) -> str:
    """The file's text, size and nesting checked before any parser sees it."""
    text = read_text_capped(p, "camera file", MAX_CAMERA_FILE_BYTES, errors="replace")
    if not text.strip():
        raise InputError(f"camera file {p} is empty")
    long_int = _LONG_INTEGER.search(text)
    if long_int:
        raise InputError(
            f"{p} holds a number of {len(long_int.group())} digits; camera files "
            f"hold at most {MAX_INT_DIGITS}"
        )
    depth = camera_file_depth(text)
    if depth > MAX_CAMERA_FILE_DEPTH:
        raise InputError(
            f"{p} nests {depth} levels deep; a camera file nests at most "
            f"{MAX_CAMERA_FILE_DEPTH} (real ones 3 or 4)"
        )
    return text


def _parse_camera_text(p: Path, text: str) -> CameraFile:
    other = read_other_format(p, text)
    if other is not None:
        return other
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            data = loads_json_capped(text, str(p), max_depth=MAX_CAMERA_FILE_DEPTH)
        except InputError:
            data = None
        # OpenCV FileStorage JSON stores matrices as {"type_id": "opencv-matrix", ...}
        if isinstance(data, dict) and "opencv-matrix" not in text:
            return _from_json(data, p)
    return _read_filestorage(p, text)


#: A run of digits longer than any number a camera file holds (not a fraction's).
_LONG_INTEGER = re.compile(rf"(?<![\d.])\d{{{MAX_INT_DIGITS + 1},}}(?![\d.])")
_XML_TAG = re.compile(r"<(/?)[A-Za-z_][^<>]*?(/?)>")


def camera_file_depth(text: str) -> int:
    """How deep a camera file's text nests, whatever its format: JSON's and flow
    YAML's brackets, block YAML's indentation, XML's elements."""
    depth = bracket_depth(text)
    stack: list[int] = []
    for line in text.splitlines():
        body = line.lstrip(" ")
        if not body or body.startswith("#"):
            continue
        indent = len(line) - len(body)
        while stack and stack[-1] >= indent:
            stack.pop()
        stack.append(indent)
        depth = max(depth, len(stack))
    if "<" in text:
        level = 0
        for m in _XML_TAG.finditer(text):
            if m.group(1):
                level -= 1
            elif not m.group(2):
                level += 1
                depth = max(depth, level)
    return depth


def check_camera_file(cf: CameraFile, path: Path | str) -> CameraFile:
    """Refuse what no camera has: a camera matrix that is not finite, not of the
    form [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0 and within
    :data:`MAX_FOCAL_PER_SIDE` of the image; a principal point far outside the
    image; non-finite distortion coefficients. (Whether the distortion folds
    over inside the image is checked where it is used, with the photo's size:
    :meth:`~..options.LensOptions.check`.)

    Returns:
        CameraFile: ``cf``.

    Raises:
        InputError: what is wrong, naming the file.
    """
    K = np.asarray(cf.K, dtype=float)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError(f"{path}: the camera matrix must be 3x3 finite numbers")
    if K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise InputError(f"{path}: the camera matrix's last row must be 0 0 1")
    if K[1, 0] != 0:
        raise InputError(f"{path}: the camera matrix's [1, 0] entry must be 0")
    fx, fy = float(K[0, 0]), float(K[1, 1])
    if not (fx > 0 and fy > 0):
        raise InputError(f"{path}: the camera matrix has no positive focal lengths")
    if not 0.1 <= fy / fx <= 10:
        raise InputError(
            f"{path}: fx = {fx:.6g} and fy = {fy:.6g} px differ more than 10 times"
        )
    if cf.image_size is not None:
        w, h = cf.image_size
        if max(fx, fy) > MAX_FOCAL_PER_SIDE * max(w, h):
            raise InputError(
                f"{path}: a focal length of {max(fx, fy):.6g} px is more than "
                f"{MAX_FOCAL_PER_SIDE:g} times the {w}x{h} image's longer side"
            )
        cx, cy = float(K[0, 2]), float(K[1, 2])
        if not (-2 * w <= cx <= 3 * w and -2 * h <= cy <= 3 * h):
            raise InputError(
                f"{path}: the principal point ({cx:.6g}, {cy:.6g}) px is far "
                f"outside the {w}x{h} image"
            )
    if cf.dist is not None:
        d = np.asarray(cf.dist, dtype=float).reshape(-1)
        if d.shape != (5,) or not np.all(np.isfinite(d)):
            raise InputError(f"{path}: the distortion must be 5 finite numbers")
    return cf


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
    if not is_file(t):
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
    if is_file(t):
        return principal_point_from_file(t)
    raise InputError(
        f"--principal-point expects 'cx,cy' (pixels) or a calibration file, got {t!r}"
    )


# ---------------------------------------- COLMAP, Kalibr and the Blender JSON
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
    if name not in COLMAP_PARAMS:
        raise InputError(
            f"{path}: COLMAP camera model {name} is not supported (one of "
            f"{', '.join(COLMAP_PARAMS)})"
        )
    names = COLMAP_PARAMS[name]
    if len(values) != len(names):
        raise InputError(
            f"{path}: COLMAP {name} has {len(names)} parameters, got {len(values)}"
        )
    try:
        p = dict(zip(names, (float(v) for v in values), strict=True))
        size = _size(int(w), int(h), None, path)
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

    def block(indent: int, depth: int = 1):
        nonlocal pos
        if depth > MAX_CAMERA_FILE_DEPTH:
            raise InputError(
                f"{path}: YAML nested more than {MAX_CAMERA_FILE_DEPTH} levels deep"
            )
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
                out[key] = block(lines[pos][0], depth + 1)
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
    size = _size(*_numbers(cam.get("resolution"), 2, "resolution", path), None, path)
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    if not (fu > 0 and fv > 0):
        raise InputError(f"{path}: Kalibr intrinsics have no positive focal length")
    return CameraFile(K, dist, size, None)


def _read_blender(data: dict, path: Path) -> CameraFile:
    from .model import blender_intrinsics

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
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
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
            data = loads_json_capped(text, str(path), max_depth=MAX_CAMERA_FILE_DEPTH)
        except InputError:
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
    p = Path(path)
    cf = read_camera_file(p)
    model = CameraModel.from_camera_file(cf, source=str(p))
    try:
        data = loads_json_capped(
            _camera_text(p), str(p), max_depth=MAX_CAMERA_FILE_DEPTH
        )
    except InputError:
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
