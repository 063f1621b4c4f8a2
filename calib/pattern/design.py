"""The optimal pattern for a given camera (the paper's section 9), in millimetres.

:func:`design_pattern` turns a camera and a few wishes into a :class:`Design`: the
inclined plate and its pose in front of the camera, the trapezoidal grid region whose
image is the frame less a margin (9.2), the two families of strokes crossing the
centre line at points whose images are equidistant (9.4), each stroke widening with
distance so that its image has one width everywhere (9.3), and the light box under
the plate (9.6). The :class:`Design` is the single source of truth that the Blender
rig, the fabrication files and the verification read; its JSON schema
(``focalgrid.design/1``) is documented in ``docs/conventions.md``.

Everything is computed exactly by projection and back-projection; the paper's
closed forms (eqs. 60-65) are kept as documented comparisons.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..core import InputError
from ..estimate import ALPHA_STAR_DEG, optimal_beta
from .pose import pose_matrix

SCHEMA = "focalgrid.design/1"

#: Default width of the plate (mm) when neither a distance nor a plate size is given.
DEFAULT_PLATE_WIDTH_MM = 300.0
#: The smallest clear gap (px) allowed between neighbouring strokes of one family.
MIN_GAP_PX = 4.0
#: Default centre-to-centre spacing of neighbouring strokes, in stroke widths.
DEFAULT_SPACING_WIDTHS = 8.0
#: The far edge of the grid may be at most this many times as far as the near edge.
MAX_DEPTH_RATIO = 25.0
#: Defaults of the maker's limits: FDM nozzle width, laser kerf, printer resolution.
DEFAULT_NOZZLE_MM = 0.4
DEFAULT_KERF_MM = 0.15
DEFAULT_DPI = 300.0
#: A printed stroke must be at least this many printer dots wide.
PRINT_MIN_DOTS = 2.0


# --------------------------------------------------------------------------- geometry
def plate_to_image(
    camera: Camera, T_cam_plate: np.ndarray, pts: np.ndarray
) -> np.ndarray:
    """Project plate points (z = 0) to pixels.

    Args:
        camera (Camera): the camera.
        T_cam_plate (ndarray (4, 4)): plate → camera.
        pts (ndarray (..., 2)): plate points (mm).

    Returns:
        ndarray (..., 2): pixels.
    """
    p = np.asarray(pts, dtype=float)
    Xc = p[..., :1] * T_cam_plate[:3, 0] + p[..., 1:2] * T_cam_plate[:3, 1]
    return camera.project(Xc + T_cam_plate[:3, 3])


def image_to_plate(
    camera: Camera, T_cam_plate: np.ndarray, px: np.ndarray
) -> np.ndarray:
    """Back-project pixels onto the plate plane z = 0.

    Args:
        camera (Camera): the camera.
        T_cam_plate (ndarray (4, 4)): plate → camera.
        px (ndarray (..., 2)): pixels.

    Returns:
        ndarray (..., 2): plate points (mm).

    Raises:
        InputError: if a pixel's ray misses the plate (looks above its horizon).
    """
    d = camera.rays(px)
    R, t = T_cam_plate[:3, :3], T_cam_plate[:3, 3]
    n = R[:, 2]
    denom = d @ n
    lam = (t @ n) / np.where(denom == 0, np.nan, denom)
    if not np.all(np.isfinite(lam) & (lam > 0)):
        raise InputError(
            "part of the frame looks above the plate's horizon: reduce β or use a "
            "longer lens"
        )
    X = lam[..., None] * d - t
    return (X @ R)[..., :2]


def plate_jacobian(
    camera: Camera, T_cam_plate: np.ndarray, p: np.ndarray
) -> np.ndarray:
    """d(pixel)/d(plate xy) at plate points.

    Returns:
        ndarray (..., 2, 2): J[..., i, j] = ∂u_i/∂q_j.
    """
    p = np.asarray(p, dtype=float)
    R, t = T_cam_plate[:3, :3], T_cam_plate[:3, 3]
    Xc = p[..., :1] * R[:, 0] + p[..., 1:2] * R[:, 1] + t
    Z = Xc[..., 2:3]
    f = camera.focal_length_px
    cols = []
    for j in range(2):
        a = R[:, j]
        cols.append(f / Z * (a[:2] - Xc[..., :2] / Z * a[2]))
    return np.stack(cols, axis=-1)


def image_width_to_plate(
    camera: Camera,
    T_cam_plate: np.ndarray,
    p: np.ndarray,
    direction: np.ndarray,
    width_px: float,
) -> np.ndarray:
    """The plate width (mm) of a stroke along ``direction`` at ``p`` that images with
    width ``width_px`` (first order in the width: w_plate = w_px |J d| / |det J|)."""
    J = plate_jacobian(camera, T_cam_plate, p)
    Jd = J @ np.asarray(direction, dtype=float)
    return width_px * np.linalg.norm(Jd, axis=-1) / np.abs(np.linalg.det(J))


def clip_line_to_polygon(
    point: np.ndarray, direction: np.ndarray, polygon: np.ndarray
) -> tuple[float, float] | None:
    """Parameters [t0, t1] of the part of the line point + t·direction inside a convex
    polygon (Cyrus-Beck), or None if it misses the polygon."""
    t0, t1 = -math.inf, math.inf
    n = len(polygon)
    area = 0.5 * sum(
        polygon[i, 0] * polygon[(i + 1) % n, 1]
        - polygon[(i + 1) % n, 0] * polygon[i, 1]
        for i in range(n)
    )
    sign = 1.0 if area > 0 else -1.0
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        e = b - a
        inward = sign * np.array([-e[1], e[0]])
        num = inward @ (point - a)
        den = inward @ direction
        if abs(den) < 1e-15:
            if num < 0:
                return None
            continue
        t = -num / den
        if den > 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
    if t1 - t0 <= 1e-12:
        return None
    return t0, t1


# --------------------------------------------------------------- the paper's formulas
def trapezoid_eq62_64(omega: float, beta: float, distance: float = 1.0) -> dict:
    """Eqs. 60-64 for a square frame of half angle of view Ω (comparison only).

    Returns:
        dict: ``a`` and ``b`` (half-widths of the near and far edges), ``l`` (height
        along the slope) for OQ = distance, and ``near_far_width_ratio`` =
        cos(Ω+β)/cos(Ω−β) (9.3).
    """
    s = math.sin(omega)
    a = s * math.cos(beta) / math.cos(omega - beta) * distance
    b = s * math.cos(beta) / math.cos(omega + beta) * distance
    l_ = s * (1.0 / math.cos(omega + beta) + 1.0 / math.cos(omega - beta)) * distance
    return {
        "a": a,
        "b": b,
        "l": l_,
        "near_far_width_ratio": math.cos(omega + beta) / math.cos(omega - beta),
    }


def crossings_eq65(
    omega: float, beta: float, n_steps: int, length: float
) -> np.ndarray:
    """Eq. 65 as printed: distances PP_k, k = 0..N, along the centre line.

    The paper spaces the viewing rays at equal *angles* (2Ω/N apart), which is
    equidistant on the image only to first order; :func:`design_pattern` uses exact
    back-projection instead. Kept for comparison (see the tests).
    """
    k = np.arange(n_steps + 1)
    phi = omega - 2.0 * omega * k / n_steps
    cp, cm = math.cos(omega + beta), math.cos(omega - beta)
    return (
        length
        * cp
        / (cp + cm)
        * (
            1.0
            - np.sin(phi)
            * cm
            / (math.sin(omega) * np.cos(omega - beta - 2.0 * omega * k / n_steps))
        )
    )


# ------------------------------------------------------------------------ the design
@dataclass(frozen=True)
class Stroke:
    """One stroke: the quadrilateral p0 ± width0/2·ν, p1 ± width1/2·ν on the plate."""

    p0_mm: tuple[float, float]
    p1_mm: tuple[float, float]
    width0_mm: float
    width1_mm: float

    def polygon(self) -> np.ndarray:
        """Corners (4, 2) in plate mm: p0−, p1−, p1+, p0+ (counter-clockwise)."""
        p0, p1 = np.array(self.p0_mm), np.array(self.p1_mm)
        d = (p1 - p0) / np.linalg.norm(p1 - p0)
        nu = np.array([-d[1], d[0]])
        h0, h1 = self.width0_mm / 2.0, self.width1_mm / 2.0
        return np.array([p0 - h0 * nu, p1 - h1 * nu, p1 + h1 * nu, p0 + h0 * nu])


@dataclass(frozen=True)
class Family:
    """A family of parallel strokes; ``direction_deg`` from the plate's +x axis."""

    direction_deg: float
    strokes: tuple[Stroke, ...]

    @property
    def direction(self) -> np.ndarray:
        """Unit direction (2,) in the plate's xy plane."""
        a = math.radians(self.direction_deg)
        return np.array([math.cos(a), math.sin(a)])


@dataclass(frozen=True)
class Plate:
    """The plate rectangle in plate coordinates (mm) and its thickness."""

    x_min_mm: float
    x_max_mm: float
    y_min_mm: float
    y_max_mm: float
    border_mm: float
    thickness_mm: float

    @property
    def width_mm(self) -> float:
        """Extent along the tilt axis."""
        return self.x_max_mm - self.x_min_mm

    @property
    def length_mm(self) -> float:
        """Extent along the slope."""
        return self.y_max_mm - self.y_min_mm

    def corners(self) -> np.ndarray:
        """(4, 2): near-left, near-right, far-right, far-left."""
        return np.array(
            [
                [self.x_min_mm, self.y_min_mm],
                [self.x_max_mm, self.y_min_mm],
                [self.x_max_mm, self.y_max_mm],
                [self.x_min_mm, self.y_max_mm],
            ]
        )


@dataclass(frozen=True)
class LightBox:
    """The wedge-shaped light box under the plate (mm, degrees); see conventions.md."""

    width_mm: float
    depth_mm: float
    front_height_mm: float
    back_height_mm: float
    incline_deg: float
    camera_height_mm: float
    camera_distance_mm: float


class Process(StrEnum):
    """How the pattern is made: each has a smallest feature it can hold."""

    FDM = "fdm"  # 3D printed: a stroke is at least one nozzle width
    LASER = "laser"  # laser engraved or cut: at least the beam's kerf
    PRINT = "print"  # printed on paper or film: at least PRINT_MIN_DOTS dots


class Adapt(StrEnum):
    """What a design enlarges when its narrowest stroke is under the process's
    smallest feature: the whole plate (same image, bigger and farther) or the
    strokes (same plate, strokes wider in the image, same number of lines)."""

    PLATE = "plate"
    STROKES = "strokes"


@dataclass(frozen=True)
class MakerLimits:
    """The maker's process and its smallest feature.

    Args:
        process (Process | str): fdm, laser or print.
        nozzle_mm (float): FDM nozzle width. Defaults to 0.4.
        kerf_mm (float): laser kerf (engraved line width). Defaults to 0.15.
        dpi (float): printer resolution. Defaults to 300 (a feature is 2 dots).
    """

    process: Process
    nozzle_mm: float = DEFAULT_NOZZLE_MM
    kerf_mm: float = DEFAULT_KERF_MM
    dpi: float = DEFAULT_DPI

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "process", Process(str(self.process).lower()))
        except ValueError:
            raise InputError(
                f"unknown process {self.process!r} (use fdm, laser or print)"
            ) from None
        for name in ("nozzle_mm", "kerf_mm", "dpi"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name.replace('_mm', '')} must be positive")

    @property
    def min_feature_mm(self) -> float:
        """The narrowest stroke the process holds (mm)."""
        if self.process is Process.FDM:
            return float(self.nozzle_mm)
        if self.process is Process.LASER:
            return float(self.kerf_mm)
        return PRINT_MIN_DOTS * 25.4 / float(self.dpi)

    def describe(self) -> str:
        """E.g. "the 0.4 mm FDM nozzle"."""
        if self.process is Process.FDM:
            return f"the {self.nozzle_mm:g} mm FDM nozzle"
        if self.process is Process.LASER:
            return f"the {self.kerf_mm:g} mm laser kerf"
        return (
            f"{PRINT_MIN_DOTS:g} dots at {self.dpi:g} dpi "
            f"({self.min_feature_mm:.3f} mm)"
        )


@dataclass(frozen=True)
class DesignParams:
    """What a user asks for.

    Args:
        camera (Camera): the camera to calibrate (focal length in px, frame,
            principal point).
        alpha_deg (float): angle between the families on the plate. Defaults to α*.
        beta_deg (float | None): plate inclination to the image plane. Defaults to
            the optimum for α (Corollary 1).
        lines_per_family (int | None): N. Defaults to the largest odd N whose
            strokes are DEFAULT_SPACING_WIDTHS stroke widths apart in the image.
        stroke_width_px (float): stroke width in the image. Defaults to 4.
        margin_frac (float): free margin on every side, as a fraction of the
            shorter frame side. Defaults to 0.05.
        distance_mm (float | None): camera centre to the plate origin along the
            optical axis. Give this or ``plate_width_mm``, not both.
        plate_width_mm (float | None): width of the whole plate (grid region plus
            border). Defaults to 300 when no distance is given.
        border_mm (float): plate border around the grid region. Defaults to 10.
        plate_thickness_mm (float): Defaults to 3.
        box_front_height_mm (float): light box front face height. Defaults to 60.
        lens_mm (float | None): recorded in the JSON when known.
        sensor_width_mm (float | None): recorded in the JSON when known.
        limits (MakerLimits | None): the process the plate is made with; the
            narrowest stroke must be at least its smallest feature. Defaults to
            None (no check).
        adapt (Adapt | None): what to enlarge when a stroke is too narrow for
            ``limits``. Defaults to None: refuse.
    """

    camera: Camera
    alpha_deg: float = ALPHA_STAR_DEG
    beta_deg: float | None = None
    lines_per_family: int | None = None
    stroke_width_px: float = 4.0
    margin_frac: float = 0.05
    distance_mm: float | None = None
    plate_width_mm: float | None = None
    border_mm: float = 10.0
    plate_thickness_mm: float = 3.0
    box_front_height_mm: float = 60.0
    lens_mm: float | None = None
    sensor_width_mm: float | None = None
    limits: MakerLimits | None = None
    adapt: Adapt | None = None


@dataclass(frozen=True)
class Design:
    """The optimal pattern, its plate, light box and camera pose (schema
    ``focalgrid.design/1``; lengths in mm)."""

    camera: Camera
    alpha_deg: float
    beta_deg: float
    lines_per_family: int
    stroke_width_px: float
    margin_px: float
    distance_mm: float
    T_cam_plate: np.ndarray
    T_world_plate: np.ndarray
    region_mm: np.ndarray
    crossings_mm: np.ndarray
    families: tuple[Family, Family]
    plate: Plate
    light_box: LightBox
    lens_mm: float | None = None
    sensor_width_mm: float | None = None
    extra: dict = field(default_factory=dict)

    # ---------------------------------------------------------------- derived
    @property
    def T_world_cam(self) -> np.ndarray:
        """Camera → world (4, 4): the camera's pose on the table."""
        return self.T_world_plate @ np.linalg.inv(self.T_cam_plate)

    def stroke_polygons(self) -> list[list[np.ndarray]]:
        """Both families' stroke quadrilaterals, each (4, 2) in plate mm."""
        return [[s.polygon() for s in fam.strokes] for fam in self.families]

    def to_image(self, pts_mm: np.ndarray) -> np.ndarray:
        """Project plate points (..., 2) mm to pixels (..., 2)."""
        return plate_to_image(self.camera, self.T_cam_plate, pts_mm)

    def vanishing_points_px(self) -> np.ndarray:
        """The two families' vanishing points (2, 2) in pixels (None-free: raises
        if a family is parallel to the image plane)."""
        out = []
        for fam in self.families:
            d3 = self.T_cam_plate[:3, :2] @ fam.direction
            if abs(d3[2]) < 1e-12:
                raise InputError("a family is parallel to the image plane")
            out.append(self.camera.project(d3))
        return np.array(out)

    def image_segments_px(self) -> list[np.ndarray]:
        """Each family's stroke centre lines in the image: two arrays (n, 2, 2)."""
        return [
            self.to_image(np.array([[s.p0_mm, s.p1_mm] for s in fam.strokes]))
            for fam in self.families
        ]

    @cached_property
    def reference_square(self):
        """The reference square every fabricated output carries
        (:class:`.asmade.ReferenceSquare`), or None if the plate has no room."""
        from .asmade import reference_square

        try:
            return reference_square(self)
        except InputError:
            return None

    @cached_property
    def tolerances(self):
        """The fabrication error budget (:class:`.tolerances.Tolerances`; computed
        once, about 50 ms)."""
        from .tolerances import fabrication_tolerances

        return fabrication_tolerances(self)

    # ------------------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        """The JSON object (schema ``focalgrid.design/1``)."""
        cam = self.camera.to_dict()
        if self.lens_mm is not None:
            cam["lens_mm"] = self.lens_mm
        if self.sensor_width_mm is not None:
            cam["sensor_width_mm"] = self.sensor_width_mm
        return {
            "schema": SCHEMA,
            "camera": cam,
            "alpha_deg": self.alpha_deg,
            "beta_deg": self.beta_deg,
            "lines_per_family": self.lines_per_family,
            "stroke_width_px": self.stroke_width_px,
            "margin_px": self.margin_px,
            "distance_mm": self.distance_mm,
            "T_cam_plate": self.T_cam_plate.tolist(),
            "T_world_plate": self.T_world_plate.tolist(),
            "T_world_cam": self.T_world_cam.tolist(),
            "region_mm": self.region_mm.tolist(),
            "crossings_mm": self.crossings_mm.tolist(),
            "families": [
                {
                    "direction_deg": fam.direction_deg,
                    "strokes": [
                        {
                            "p0_mm": list(s.p0_mm),
                            "p1_mm": list(s.p1_mm),
                            "width0_mm": s.width0_mm,
                            "width1_mm": s.width1_mm,
                        }
                        for s in fam.strokes
                    ],
                }
                for fam in self.families
            ],
            "plate": {
                "x_min_mm": self.plate.x_min_mm,
                "x_max_mm": self.plate.x_max_mm,
                "y_min_mm": self.plate.y_min_mm,
                "y_max_mm": self.plate.y_max_mm,
                "border_mm": self.plate.border_mm,
                "thickness_mm": self.plate.thickness_mm,
            },
            "light_box": {
                "width_mm": self.light_box.width_mm,
                "depth_mm": self.light_box.depth_mm,
                "front_height_mm": self.light_box.front_height_mm,
                "back_height_mm": self.light_box.back_height_mm,
                "incline_deg": self.light_box.incline_deg,
                "camera_height_mm": self.light_box.camera_height_mm,
                "camera_distance_mm": self.light_box.camera_distance_mm,
            },
            **({"extra": self.extra} if self.extra else {}),
            **self._derived_blocks(),
        }

    def _derived_blocks(self) -> dict:
        """``reference_square`` and ``tolerances``: derived from the rest, written
        for the reader, never read back (like ``T_world_cam``)."""
        sq = self.reference_square
        out = {} if sq is None else {"reference_square": sq.to_dict()}
        out["tolerances"] = self.tolerances.to_dict()
        return out

    def to_json(self, indent: int | None = 2) -> str:
        """Serialise to JSON text."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: dict) -> Design:
        """Read a design object; raises InputError on a malformed one: a missing
        or mistyped field, a number that is not finite, a shape that is wrong, a
        length that is not positive (:func:`_checked_design`)."""
        if not isinstance(d, dict):
            raise InputError("a design must be a JSON object")
        if d.get("schema") != SCHEMA:
            raise InputError(f"not a focalgrid design (schema must be {SCHEMA!r})")
        try:
            return _checked_design(cls, d)
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, OverflowError, IndexError) as exc:
            raise InputError(f"malformed design: {type(exc).__name__}: {exc}") from exc

    @classmethod
    def from_json(cls, text: str) -> Design:
        """Parse JSON text; raises InputError if it is not a valid design (nested
        deeper than :data:`MAX_DESIGN_DEPTH`, integers too long, malformed)."""
        from ..core import loads_json_capped

        return cls.from_dict(
            loads_json_capped(text, "the design", max_depth=MAX_DESIGN_DEPTH)
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the JSON atomically (temporary file + rename)."""
        from ..core import write_text_atomic

        return write_text_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Design:
        """Read a design file; raises InputError if missing, larger than
        :data:`MAX_DESIGN_BYTES` or malformed."""
        from ..core import read_text_capped

        text = read_text_capped(path, "design file", MAX_DESIGN_BYTES)
        try:
            return cls.from_json(text)
        except InputError as exc:
            raise InputError(f"design file {path}: {exc}") from exc


#: A design file is read only up to this size: a design of 301 lines per family
#: for an 8K frame is 0.2 MB.
MAX_DESIGN_BYTES = 16 << 20
#: How deep a design file may nest: the schema nests 6 (families, strokes,
#: points), its extra and optics blocks less.
MAX_DESIGN_DEPTH = 32
#: At most this many strokes per family (the designer draws at most 10000).
MAX_STROKES = 10000


def _finite(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(
            f"malformed design: {name} must be a number, got {value!r:.40}"
        )
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"malformed design: {name} must be finite, got {v}")
    return v


def _positive_field(value, name: str) -> float:
    v = _finite(value, name)
    if v <= 0:
        raise InputError(f"malformed design: {name} must be positive, got {v:g}")
    return v


def _points(value, shape, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != len(shape) or any(
        n is not None and a.shape[i] != n for i, n in enumerate(shape)
    ):
        raise InputError(f"malformed design: {name} has the shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"malformed design: {name} must be finite numbers")
    return a


def _stroke(s: dict) -> Stroke:
    p0 = _points(s["p0_mm"], (2,), "a stroke's p0_mm")
    p1 = _points(s["p1_mm"], (2,), "a stroke's p1_mm")
    if np.array_equal(p0, p1):
        raise InputError("malformed design: a stroke has equal ends")
    return Stroke(
        tuple(p0.tolist()),
        tuple(p1.tolist()),
        _positive_field(s["width0_mm"], "a stroke's width0_mm"),
        _positive_field(s["width1_mm"], "a stroke's width1_mm"),
    )


def _family(f: dict) -> Family:
    strokes = f["strokes"]
    if not isinstance(strokes, list) or not 1 <= len(strokes) <= MAX_STROKES:
        raise InputError(f"malformed design: a family has 1 to {MAX_STROKES} strokes")
    return Family(
        _finite(f["direction_deg"], "a family's direction_deg"),
        tuple(_stroke(s) for s in strokes),
    )


def _checked_design(cls, d: dict) -> Design:
    """The :class:`Design` of a design object, every field checked."""
    cam = d["camera"]
    if not isinstance(cam, dict):
        raise InputError("malformed design: camera must be an object")
    if not isinstance(d["families"], list) or len(d["families"]) != 2:
        raise InputError("a design has exactly two families")
    fams = tuple(_family(f) for f in d["families"])
    alpha = _finite(d["alpha_deg"], "alpha_deg")
    beta = _finite(d["beta_deg"], "beta_deg")
    if not (0 < alpha < 180 and 0 < beta < 90):
        raise InputError(
            f"malformed design: alpha must be in (0, 180) and beta in (0, 90) "
            f"degrees, got {alpha:g} and {beta:g}"
        )
    lines = d["lines_per_family"]
    if (
        isinstance(lines, bool)
        or not isinstance(lines, int)
        or not (1 <= lines <= MAX_STROKES)
    ):
        raise InputError(
            f"malformed design: lines_per_family must be 1 to {MAX_STROKES}"
        )
    plate = {k: _finite(v, f"plate.{k}") for k, v in d["plate"].items()}
    box = {k: _finite(v, f"light_box.{k}") for k, v in d["light_box"].items()}
    plate = Plate(**plate)
    if not (plate.width_mm > 0 and plate.length_mm > 0 and plate.thickness_mm > 0):
        raise InputError("malformed design: the plate must have positive sizes")
    extra = d.get("extra", {})
    if not isinstance(extra, dict):
        raise InputError("malformed design: extra must be an object")
    lens, sensor = cam.get("lens_mm"), cam.get("sensor_width_mm")
    return cls(
        camera=Camera.from_dict(cam),
        alpha_deg=alpha,
        beta_deg=beta,
        lines_per_family=lines,
        stroke_width_px=_positive_field(d["stroke_width_px"], "stroke_width_px"),
        margin_px=_finite(d["margin_px"], "margin_px"),
        distance_mm=_positive_field(d["distance_mm"], "distance_mm"),
        T_cam_plate=_matrix(d["T_cam_plate"], "T_cam_plate"),
        T_world_plate=_matrix(d["T_world_plate"], "T_world_plate"),
        region_mm=_points(d["region_mm"], (4, 2), "region_mm"),
        crossings_mm=_points(d["crossings_mm"], (None, 2), "crossings_mm"),
        families=fams,
        plate=plate,
        light_box=LightBox(**box),
        lens_mm=None if lens is None else _positive_field(lens, "camera.lens_mm"),
        sensor_width_mm=None
        if sensor is None
        else _positive_field(sensor, "camera.sensor_width_mm"),
        extra=dict(extra),
    )


def _matrix(v, name: str) -> np.ndarray:
    m = np.asarray(v, dtype=float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise InputError(f"{name} must be a 4x4 matrix of numbers")
    return m


# ------------------------------------------------------------------- the algorithm
def _check(params: DesignParams) -> tuple[float, float]:
    alpha_deg = float(params.alpha_deg)
    if not (0.0 < alpha_deg < 180.0):
        raise InputError(f"α must be between 0° and 180°, got {alpha_deg:g}°")
    alpha = math.radians(alpha_deg)
    beta = (
        optimal_beta(alpha)
        if params.beta_deg is None
        else math.radians(float(params.beta_deg))
    )
    if not (0.0 < beta < math.pi / 2) or not math.isfinite(beta):
        raise InputError(
            f"β must be between 0° and 90° (got {math.degrees(beta):g}°): at 0° the "
            "plate faces the camera and f is not observable, at 90° it is seen edge-on"
        )
    if not (math.isfinite(params.stroke_width_px) and params.stroke_width_px > 0):
        raise InputError("the stroke width must be a positive number of pixels")
    if not (0.0 <= params.margin_frac < 0.4):
        raise InputError("the margin must be a fraction of the frame in [0, 0.4)")
    for name in ("border_mm", "plate_thickness_mm", "box_front_height_mm"):
        v = getattr(params, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name.removesuffix('_mm')} must be a positive length")
    if params.distance_mm is not None and params.plate_width_mm is not None:
        raise InputError("give either the distance or the plate width, not both")
    for name in ("distance_mm", "plate_width_mm"):
        v = getattr(params, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(f"{name.removesuffix('_mm')} must be a positive length")
    return alpha, beta


def _family_direction(alpha: float, sign: int) -> np.ndarray:
    return np.array([sign * math.sin(alpha / 2.0), math.cos(alpha / 2.0)])


def _image_spacing_factor(
    camera: Camera, T: np.ndarray, alpha: float, centre_px: np.ndarray
) -> float:
    """sin of the angle between each family's image line and the image's vertical
    centre line at ``centre_px``: perpendicular spacing = this × vertical step."""
    vals = []
    for sign in (1, -1):
        d3 = T[:3, :2] @ _family_direction(alpha, sign)
        vp = camera.project(d3)
        v = vp - centre_px
        vals.append(abs(v[0]) / np.linalg.norm(v))
    return min(vals)


def design_pattern(params: DesignParams) -> Design:
    """Design the optimal pattern for ``params.camera`` (the paper's section 9).

    With ``params.limits``, the narrowest stroke must be at least the process's
    smallest feature: the design refuses, or with ``params.adapt`` enlarges the
    plate or the strokes, and records what it did in ``extra["fabrication"]``
    (see :func:`fit_to_limits`).

    Args:
        params (DesignParams): the camera and the user's wishes.

    Returns:
        Design: the complete design, in millimetres.

    Raises:
        InputError: on bad input, or a pose/frame that the pattern cannot fill,
            or a stroke too narrow for the process (without ``adapt``).
    """
    design = _design_pattern(params)
    if params.limits is None:
        if params.adapt is not None:
            raise InputError("adapting to a process needs the process (--process)")
        return design
    return fit_to_limits(design, params.limits, params.adapt, params=params)


def narrowest_stroke_mm(design: Design) -> float:
    """The narrowest stroke width of a design (mm)."""
    return min(
        min(s.width0_mm, s.width1_mm) for fam in design.families for s in fam.strokes
    )


def params_of(design: Design) -> DesignParams:
    """The :class:`DesignParams` that re-derive ``design`` (at its distance)."""
    cam = design.camera
    return DesignParams(
        camera=cam,
        alpha_deg=design.alpha_deg,
        beta_deg=design.beta_deg,
        lines_per_family=design.lines_per_family,
        stroke_width_px=design.stroke_width_px,
        margin_frac=design.margin_px / min(cam.width_px, cam.height_px),
        distance_mm=design.distance_mm,
        border_mm=design.plate.border_mm,
        plate_thickness_mm=design.plate.thickness_mm,
        box_front_height_mm=design.light_box.front_height_mm,
        lens_mm=design.lens_mm,
        sensor_width_mm=design.sensor_width_mm,
    )


def _same_strokes(a: Design, b: Design, tol_mm: float = 1e-6) -> bool:
    sa = [s for f in a.families for s in f.strokes]
    sb = [s for f in b.families for s in f.strokes]
    if len(sa) != len(sb):
        return False
    pa = np.array([[*s.p0_mm, *s.p1_mm, s.width0_mm, s.width1_mm] for s in sa])
    pb = np.array([[*s.p0_mm, *s.p1_mm, s.width0_mm, s.width1_mm] for s in sb])
    return bool(np.max(np.abs(pa - pb)) <= tol_mm)


def _ceil_to(x: float, step: float) -> float:
    return round(math.ceil(x / step - 1e-9) * step, 9)


def fit_to_limits(
    design: Design,
    limits: MakerLimits,
    adapt: Adapt | str | None = None,
    *,
    params: DesignParams | None = None,
) -> Design:
    """``design`` checked against the maker's smallest feature, adapted if asked.

    Every stroke width is proportional both to the plate's scale (the distance)
    and to the stroke width in the image, so the narrowest stroke w reaches the
    smallest feature m with a plate (and distance) m/w times as large, rounded up
    to 0.1 mm (``Adapt.PLATE``), or with strokes m/w times as wide in the image,
    rounded up to 0.01 px, keeping the number of lines (``Adapt.STROKES``).

    Args:
        design (Design): the design.
        limits (MakerLimits): the process.
        adapt (Adapt | str | None): what to enlarge; None refuses.
        params (DesignParams | None): the parameters ``design`` came from.
            Defaults to :func:`params_of` (``design`` is then re-derived first,
            and refused if that does not reproduce its strokes).

    Returns:
        Design: the design (adapted or not) with ``extra["fabrication"]``:
        ``process``, ``min_feature_mm``, ``narrowest_stroke_mm``, ``adapted``
        (null, "plate" or "strokes") and, when adapted, ``narrowest_before_mm``.

    Raises:
        InputError: a stroke is too narrow and ``adapt`` is None, or the adapted
            design is not possible (e.g. strokes too wide for their spacing).
    """
    mf = limits.min_feature_mm
    narrow = narrowest_stroke_mm(design)
    record = {
        "process": limits.process.value,
        "min_feature_mm": mf,
        "narrowest_stroke_mm": narrow,
        "adapted": None,
    }
    if narrow >= mf * (1 - 1e-9):
        prior = design.extra.get("fabrication") or {}
        if (
            prior.get("process") == record["process"]
            and prior.get("min_feature_mm") == mf
        ):
            return design  # already fitted to this process: keep its record
        return replace(design, extra={**design.extra, "fabrication": record})
    k = mf / narrow
    base = params_of(design) if params is None else replace(params, limits=None)
    plate_pw = _ceil_to(
        (design.plate.width_mm - 2 * design.plate.border_mm) * k
        + 2 * design.plate.border_mm,
        0.1,
    )
    plate_d = _ceil_to(design.distance_mm * k, 0.1)
    width_px = _ceil_to(design.stroke_width_px * k, 0.01)
    if adapt is None:
        raise InputError(
            f"the narrowest stroke is {narrow:.3f} mm, under {limits.describe()}: "
            f"use --adapt plate (plate {plate_pw:.1f} mm wide) or --adapt strokes "
            f"({width_px:.2f} px strokes), or a finer process"
        )
    try:
        adapt = Adapt(str(adapt).lower())
    except ValueError:
        raise InputError(
            f"unknown adaptation {adapt!r} (use plate or strokes)"
        ) from None
    if params is None and not _same_strokes(_design_pattern(base), design):
        raise InputError(
            "this design cannot be re-derived to adapt it: run focalgrid design "
            f"with --process {limits.process.value} --adapt {adapt.value}"
        )
    if adapt is Adapt.PLATE:
        if base.distance_mm is not None:
            new = replace(base, distance_mm=plate_d)
        else:
            new = replace(base, plate_width_mm=plate_pw)
    else:
        new = replace(
            base, stroke_width_px=width_px, lines_per_family=design.lines_per_family
        )
    try:
        out = _design_pattern(new)
    except InputError as exc:
        raise InputError(f"cannot adapt the {adapt.value}: {exc}") from None
    record.update(
        narrowest_stroke_mm=narrowest_stroke_mm(out),
        adapted=adapt.value,
        narrowest_before_mm=narrow,
    )
    return replace(out, extra={**out.extra, "fabrication": record})


def _design_pattern(params: DesignParams) -> Design:
    """:func:`design_pattern` without the maker's limits."""
    alpha, beta = _check(params)
    cam = params.camera
    margin_px = params.margin_frac * min(cam.width_px, cam.height_px)
    corners_px = _frame_corners(cam, beta, margin_px)  # BL, BR, TR, TL
    y_top, y_bot = corners_px[2, 1], corners_px[0, 1]
    T1 = pose_matrix(beta, 1.0)  # unit distance; everything scales with it
    region1 = _unit_region(cam, T1, corners_px)
    w = float(params.stroke_width_px)
    n_lines = _lines_per_family(params, cam, T1, alpha, y_bot - y_top, w)
    # Crossing points: equidistant on the image centre column, back-projected.
    ys = np.linspace(y_bot, y_top, n_lines)
    cross_px = np.column_stack([np.full(n_lines, cam.cx), ys])
    cross1 = image_to_plate(cam, T1, cross_px)
    cross1[:, 0] = 0.0  # exactly on the centre line (x_cam = 0 ⇔ x_plate = 0)
    fams1 = _unit_strokes(cam, T1, alpha, region1, cross1, w)
    border = float(params.border_mm)
    r = _distance_mm(params, region1, border)
    region = region1 * r
    families = tuple(
        Family(
            ddeg,
            tuple(
                Stroke(tuple(p0 * r), tuple(p1 * r), float(w0 * r), float(w1 * r))
                for p0, p1, w0, w1 in strokes
            ),
        )
        for ddeg, strokes in fams1
    )
    plate = Plate(
        x_min_mm=float(region[:, 0].min() - border),
        x_max_mm=float(region[:, 0].max() + border),
        y_min_mm=float(region[:, 1].min() - border),
        y_max_mm=float(region[:, 1].max() + border),
        border_mm=border,
        thickness_mm=float(params.plate_thickness_mm),
    )
    T_world_plate, box = _light_box(plate, beta, r, float(params.box_front_height_mm))
    return Design(
        camera=cam,
        alpha_deg=math.degrees(alpha),
        beta_deg=math.degrees(beta),
        lines_per_family=n_lines,
        stroke_width_px=w,
        margin_px=margin_px,
        distance_mm=r,
        T_cam_plate=pose_matrix(beta, r),
        T_world_plate=T_world_plate,
        region_mm=region,
        crossings_mm=cross1 * r,
        families=families,
        plate=plate,
        light_box=box,
        lens_mm=params.lens_mm,
        sensor_width_mm=params.sensor_width_mm,
    )


def _frame_corners(cam: Camera, beta: float, margin_px: float) -> np.ndarray:
    """The frame's corners less the margin (BL, BR, TR, TL; pixels), checked: the
    principal point inside them and the top below the plate's horizon.

    Raises:
        InputError: when the pattern cannot fill the frame.
    """
    corners_px = cam.frame_corners(margin_px)  # BL, BR, TR, TL
    x_lo, x_hi = corners_px[0, 0], corners_px[1, 0]
    y_top, y_bot = corners_px[2, 1], corners_px[0, 1]
    if not (x_lo < cam.cx < x_hi and y_top < cam.cy < y_bot):
        raise InputError(
            "the principal point must lie inside the frame less its margin (the "
            "pattern's centre line runs through it)"
        )
    # Horizon of the plate: image y where rays become parallel to it.
    horizon_y = cam.cy - cam.focal_length_px / math.tan(beta)
    if y_top <= horizon_y:
        raise InputError(
            f"with β = {math.degrees(beta):.2f}° the top of the frame looks above the "
            "plate's horizon: the pattern cannot fill the frame (use a smaller β or a "
            "longer lens)"
        )
    return corners_px


def _unit_region(cam: Camera, T1: np.ndarray, corners_px: np.ndarray) -> np.ndarray:
    """The grid region on the plate at unit distance (the frame's corners back-
    projected), checked for the depth ratio of its far and near edges.

    Raises:
        InputError: β too steep for the field of view.
    """
    region1 = image_to_plate(cam, T1, corners_px)
    depth = lambda q: (T1[:3, :2] @ q + T1[:3, 3])[2]  # noqa: E731
    ratio = depth(region1[2]) / depth(region1[0])
    if ratio > MAX_DEPTH_RATIO:
        raise InputError(
            f"the far edge of the pattern would be {ratio:.0f} times as far as the "
            f"near edge (at most {MAX_DEPTH_RATIO:g}): β is too steep for this field "
            "of view"
        )
    return region1


def _lines_per_family(
    params: DesignParams, cam: Camera, T1: np.ndarray, alpha: float, span, w: float
) -> int:
    """The lines per family: as asked, or as many (odd) as keep the strokes
    :data:`DEFAULT_SPACING_WIDTHS` widths apart over the image ``span``.

    Raises:
        InputError: not a whole number ≥ 3, or strokes closer than
            :data:`MIN_GAP_PX` in the image.
    """
    spacing_factor = _image_spacing_factor(cam, T1, alpha, np.array([cam.cx, cam.cy]))

    def perp_spacing(n: int) -> float:
        return span / (n - 1) * spacing_factor

    if params.lines_per_family is None:
        target = max(DEFAULT_SPACING_WIDTHS * w, w + MIN_GAP_PX)
        n = int(span * spacing_factor / target) + 1
        n = n if n % 2 == 1 else n - 1
        n_lines = max(n, 3)
    else:
        n_lines = int(params.lines_per_family)
        if n_lines != params.lines_per_family or n_lines < 3:
            raise InputError("lines per family must be a whole number ≥ 3")
    if perp_spacing(n_lines) - w < MIN_GAP_PX:
        raise InputError(
            f"{n_lines} lines of {w:g} px would be {perp_spacing(n_lines) - w:.1f} px "
            f"apart in the image (at least {MIN_GAP_PX:g} px needed): use fewer lines, "
            "thinner strokes or a larger frame"
        )
    return n_lines


def _unit_strokes(cam, T1, alpha: float, region1, cross1, w: float) -> list:
    """Both families' strokes at unit distance: through every crossing point,
    clipped to the region, their widths graded to ``w`` px in the image; stubs
    shorter than 2 w in the image are left out.

    Returns:
        list: per family (direction in degrees, [(p0, p1, w0, w1), ...]).
    """
    fams1 = []
    for sign in (1, -1):
        d = _family_direction(alpha, sign)
        strokes = []
        for P in cross1:
            tt = clip_line_to_polygon(P, d, region1)
            if tt is None:
                continue
            p0, p1 = P + tt[0] * d, P + tt[1] * d
            ends = np.array([p0, p1])
            seg_px = plate_to_image(cam, T1, ends)
            if np.linalg.norm(seg_px[1] - seg_px[0]) < 2 * w:
                continue  # a stub at a corner: too short to fit
            widths = image_width_to_plate(cam, T1, ends, d, w)
            strokes.append((p0, p1, widths[0], widths[1]))
        fams1.append((math.degrees(math.atan2(d[1], d[0])), strokes))
    return fams1


def _distance_mm(params: DesignParams, region1: np.ndarray, border: float) -> float:
    """The camera's distance (mm), which scales the unit design: as asked, or the
    one that makes the plate :data:`DEFAULT_PLATE_WIDTH_MM` (or the width asked)
    wide with its borders.

    Raises:
        InputError: a plate narrower than its two borders.
    """
    if params.distance_mm is not None:
        return float(params.distance_mm)
    xs = region1[:, 0]
    pw = (
        DEFAULT_PLATE_WIDTH_MM
        if params.plate_width_mm is None
        else params.plate_width_mm
    )
    grid_w = pw - 2.0 * border
    if grid_w <= 0:
        raise InputError("the plate is narrower than its two borders")
    return grid_w / (xs.max() - xs.min())


def _light_box(plate: Plate, beta: float, r: float, h_front: float):
    """The light box under the plate and the plate's pose in the world frame (see
    docs/conventions.md).

    Returns:
        tuple: T_world_plate (4, 4) and the :class:`LightBox`.

    Raises:
        InputError: the camera would be inside the box.
    """
    cb, sb = math.cos(beta), math.sin(beta)
    x_p = np.array([1.0, 0.0, 0.0])
    y_p = np.array([0.0, sb, cb])
    z_p = np.array([0.0, -cb, sb])
    x_mid = 0.5 * (plate.x_min_mm + plate.x_max_mm)
    t = plate.thickness_mm
    origin = np.array([-x_mid, 0.0, h_front]) - plate.y_min_mm * y_p + t * z_p
    T_world_plate = np.eye(4)
    T_world_plate[:3, 0], T_world_plate[:3, 1], T_world_plate[:3, 2] = x_p, y_p, z_p
    T_world_plate[:3, 3] = origin
    cam_world = origin - r * np.array([0.0, 1.0, 0.0])
    if cam_world[1] >= 0:
        raise InputError(
            "the camera would be inside the light box: increase the distance"
        )
    L = plate.length_mm
    box = LightBox(
        width_mm=plate.width_mm,
        depth_mm=L * sb,
        front_height_mm=h_front,
        back_height_mm=h_front + L * cb,
        incline_deg=math.degrees(beta),
        camera_height_mm=float(cam_world[2]),
        camera_distance_mm=float(-cam_world[1]),
    )
    return T_world_plate, box


def default_camera() -> tuple[Camera, float, float]:
    """The built-in default camera: a 35 mm lens on a 36 mm sensor at 1920×1080.

    Returns:
        tuple: (Camera, lens_mm, sensor_width_mm).
    """
    lens, sensor = 35.0, 36.0
    return Camera(lens / sensor * 1920, 1920, 1080), lens, sensor
