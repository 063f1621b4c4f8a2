"""Blender's Movie Clip tracking camera (``MovieTrackingCamera``) as plain numbers,
and its conversions to and from focalgrid's (OpenCV's) camera.

No ``bpy`` here: :class:`TrackingCamera` is what the add-on writes into
``clip.tracking.camera`` and reads back from it (``addon/clip.py``). The
conversions were measured with Blender's own undistortion (the Movie Distortion
node, bpy 4.5.18 and 5.3.1; ``docs/conventions.md``, *Blender's Movie Clip
tracking camera*):

- **focal length**: ``focal_length_pixels`` is OpenCV's f (pixels), and the
  coefficients of every model are normalised by it, as OpenCV's are;
- **principal point**: ``principal_point_pixels`` counts from the frame's
  bottom-left *corner* with y up: x_B = cx + 0.5, y_B = H - cy - 0.5, where
  (cx, cy) is OpenCV's (pixel centres, y down) (:func:`blender_principal_point`);
- **POLYNOMIAL** takes OpenCV's k1, k2, k3 unchanged (no tangential terms);
- **BROWN** takes OpenCV's k1, k2, k3 as ``brown_k1..k3`` (``brown_k4`` = 0) and
  the tangential terms swapped, one negated: ``brown_p1`` = p2,
  ``brown_p2`` = -p1 (y up in Blender);
- **DIVISION** is a division in the *undistorted* radius,
  r_d = r_u / (1 + k1 r_u^2 + k2 r_u^4), while focalgrid's division model
  (Fitzgibbon's, :mod:`.distortion`) divides in the *distorted* one,
  r_u = r_d / (1 + lambda r_d^2). No (k1, k2) is exact; :func:`blender_division`
  fits them by least squares over the frame's radii and says how far the fit is
  from the model (:class:`DivisionFit`, pixels), and :func:`focalgrid_division`
  fits lambda the other way.

Which model a camera becomes (:meth:`TrackingCamera.from_model`): POLYNOMIAL for
OpenCV's radial terms (p1 = p2 = 0, and for a pinhole), BROWN as soon as a
tangential term is not zero (it holds all five exactly), DIVISION for the division
model. The pixel aspect is 1: the calibrator assumes square pixels, and a camera
with fx != fy is refused (how Blender's ``pixel_aspect`` enters its distortion was
not measured).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core import InputError
from .camerafile import CameraModel

#: Blender's distortion models and the tracking camera's coefficients of each
#: (RNA names; Blender 5.x's NUKE also has nuke_p1, nuke_p2).
TRACKING_COEFFICIENTS: dict[str, tuple[str, ...]] = {
    "POLYNOMIAL": ("k1", "k2", "k3"),
    "DIVISION": ("division_k1", "division_k2"),
    "NUKE": ("nuke_k1", "nuke_k2"),
    "BROWN": ("brown_k1", "brown_k2", "brown_k3", "brown_k4", "brown_p1", "brown_p2"),
}

#: Every coefficient focalgrid writes (the others' are set to 0 with them, so that
#: switching the model in Blender's Lens panel shows no stale numbers).
ALL_COEFFICIENTS: tuple[str, ...] = (
    TRACKING_COEFFICIENTS["POLYNOMIAL"]
    + TRACKING_COEFFICIENTS["DIVISION"]
    + TRACKING_COEFFICIENTS["BROWN"]
)

#: Radii sampled by the division fits.
_FIT_SAMPLES = 512

#: A pixel aspect this close to 1 is square (the RNA value is a float32).
_SQUARE_TOL = 1e-6


def blender_principal_point(
    principal_point: Sequence[float], height_px: int
) -> tuple[float, float]:
    """OpenCV's (cx, cy) (pixel centres, y down) -> Blender's
    ``principal_point_pixels`` (from the bottom-left corner, y up)."""
    cx, cy = (float(v) for v in principal_point)
    return cx + 0.5, float(height_px) - cy - 0.5


def opencv_principal_point(
    principal_point_blender: Sequence[float], height_px: int
) -> tuple[float, float]:
    """The inverse of :func:`blender_principal_point`."""
    xb, yb = (float(v) for v in principal_point_blender)
    return xb - 0.5, float(height_px) - yb - 0.5


def _frame_radius(
    size: tuple[int, int], focal_px: float, principal_point: Sequence[float]
) -> float:
    """The farthest corner of the frame (its pixels' outer edges) from the
    principal point, normalised by f."""
    w, h = size
    cx, cy = (float(v) for v in principal_point)
    dx = max(abs(-0.5 - cx), abs(w - 0.5 - cx))
    dy = max(abs(-0.5 - cy), abs(h - 0.5 - cy))
    return math.hypot(dx, dy) / float(focal_px)


@dataclass(frozen=True)
class DivisionFit:
    """A division model fitted to the other division model over a frame.

    Attributes:
        coefficients (tuple[float, ...]): Blender's (division_k1, division_k2)
            or focalgrid's (lambda,).
        max_error_px (float): the largest distance, over the frame's radii,
            between where the fitted and the given model put a distorted point
            (pixels).
        rms_error_px (float): its root mean square over the radii sampled
            (uniformly from the principal point to the farthest corner).
        radius_px (float): the distorted radius fitted up to (the farthest
            corner), pixels.
    """

    coefficients: tuple[float, ...]
    max_error_px: float
    rms_error_px: float
    radius_px: float


def _check_division(lam: float, rd: np.ndarray) -> None:
    den = 1.0 + lam * rd * rd
    if not (np.all(den > 0) and np.all(lam * rd * rd < 1.0)):
        raise InputError(
            f"the division model lambda = {lam:g} folds over inside the frame: "
            "it cannot be given to Blender"
        )


def blender_division(
    lam: float,
    focal_px: float,
    principal_point: Sequence[float],
    size: tuple[int, int],
) -> DivisionFit:
    """Blender's DIVISION (k1, k2) closest to focalgrid's division model.

    focalgrid: r_u = r_d / (1 + lambda r_d^2); Blender: r_d = r_u / (1 + k1 r_u^2
    + k2 r_u^4) (radii normalised by f). The frame's distorted radii r_d, from 0
    to the farthest corner, are sampled uniformly; (k1, k2) minimise the squared
    error of Blender's r_d over them (Gauss-Newton from the linear solution).
    Taylor's k1 = -lambda, k2 = -lambda^2 is its first guess.

    Raises:
        InputError: lambda folds over inside the frame.
    """
    f = float(focal_px)
    r_max = _frame_radius(size, f, principal_point)
    rd = np.linspace(0.0, r_max, _FIT_SAMPLES + 1)[1:]
    _check_division(float(lam), rd)
    ru = rd / (1.0 + lam * rd * rd)
    basis = np.column_stack([ru**2, ru**4])

    def predict(k):
        return ru / (1.0 + basis @ k)

    # linear start: ru / rd - 1 = k1 ru^2 + k2 ru^4, weighted to be in r_d
    wgt = (rd * rd / ru)[:, None]
    k, *_ = np.linalg.lstsq(basis * wgt, (ru / rd - 1.0) * wgt[:, 0], rcond=None)
    for _ in range(20):
        den = 1.0 + basis @ k
        jac = -(ru / den**2)[:, None] * basis
        step, *_ = np.linalg.lstsq(jac, rd - predict(k), rcond=None)
        k = k + step
        if np.max(np.abs(step)) < 1e-14:
            break
    err = (predict(k) - rd) * f
    return DivisionFit(
        (float(k[0]), float(k[1])),
        float(np.max(np.abs(err))),
        float(np.sqrt(np.mean(err**2))),
        float(r_max * f),
    )


def _blender_division_undistort(k1: float, k2: float, rd: np.ndarray) -> np.ndarray:
    """r_u of Blender's DIVISION for distorted radii ``rd`` (Newton), NaN where it
    has no solution on the branch through 0."""
    ru = rd.copy()
    for _ in range(50):
        g = ru - rd * (1.0 + k1 * ru**2 + k2 * ru**4)
        dg = 1.0 - rd * (2.0 * k1 * ru + 4.0 * k2 * ru**3)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / dg
        ru = ru - step
        if np.all(np.abs(step) < 1e-15):
            break
    back = ru / (1.0 + k1 * ru**2 + k2 * ru**4)
    ok = np.isfinite(ru) & (ru > 0) & (np.abs(back - rd) < 1e-9)
    # monotonic: a larger distorted radius comes from a larger undistorted one
    ok &= np.concatenate([[True], np.diff(np.where(ok, ru, np.inf)) > 0])
    return np.where(ok, ru, np.nan)


def focalgrid_division(
    k1: float,
    k2: float,
    focal_px: float,
    principal_point: Sequence[float],
    size: tuple[int, int],
) -> DivisionFit:
    """focalgrid's division lambda closest to Blender's DIVISION (k1, k2): the
    reverse of :func:`blender_division` (the same radii, the error in r_d).

    Raises:
        InputError: Blender's model has no inverse over the frame.
    """
    f = float(focal_px)
    r_max = _frame_radius(size, f, principal_point)
    rd = np.linspace(0.0, r_max, _FIT_SAMPLES + 1)[1:]
    ru = _blender_division_undistort(float(k1), float(k2), rd)
    if not np.all(np.isfinite(ru)):
        raise InputError(
            f"Blender's DIVISION k1 = {k1:g}, k2 = {k2:g} folds over inside the "
            "frame: it has no focalgrid counterpart"
        )
    # r_d / r_u - 1 = lambda r_d^2 (linear), then Gauss-Newton on r_u's error
    lam = float(np.sum(rd**2 * (rd / ru - 1.0)) / np.sum(rd**4))
    for _ in range(20):
        den = 1.0 + lam * rd * rd
        res = rd / den - ru
        jac = -(rd**3) / den**2
        step = -float(np.sum(jac * res) / np.sum(jac * jac))
        lam += step
        if abs(step) < 1e-15:
            break
    _check_division(lam, rd)
    # the error in r_d: focalgrid's forward map of Blender's r_u
    disc = 1.0 - 4.0 * lam * ru * ru
    if np.any(disc < 0):
        raise InputError(
            f"Blender's DIVISION k1 = {k1:g}, k2 = {k2:g} reaches radii focalgrid's "
            "division model cannot"
        )
    rd_fit = 2.0 * ru / (1.0 + np.sqrt(disc))
    err = (rd_fit - rd) * f
    return DivisionFit(
        (lam,),
        float(np.max(np.abs(err))),
        float(np.sqrt(np.mean(err**2))),
        float(r_max * f),
    )


@dataclass(frozen=True)
class TrackingCamera:
    """A Movie Clip's tracking camera, as Blender's ``MovieTrackingCamera`` holds it.

    Attributes:
        image_size (tuple[int, int]): the clip's (W, H) pixels.
        focal_length_px (float): ``focal_length_pixels``.
        principal_point_px (tuple[float, float]): ``principal_point_pixels``,
            Blender's convention (from the bottom-left corner, y up).
        distortion_model (str): POLYNOMIAL, DIVISION, BROWN or NUKE.
        coefficients (Mapping[str, float]): the model's coefficients by RNA name
            (missing ones are 0).
        sensor_width_mm (float): ``sensor_width``.
        pixel_aspect (float): ``pixel_aspect``. Defaults to 1.
        model_error_px (float): how far the conversion that made it is from the
            camera it came from (the DIVISION fit's largest error; 0 when exact).
    """

    image_size: tuple[int, int]
    focal_length_px: float
    principal_point_px: tuple[float, float]
    distortion_model: str = "POLYNOMIAL"
    coefficients: Mapping[str, float] = field(default_factory=dict)
    sensor_width_mm: float = 36.0
    pixel_aspect: float = 1.0
    model_error_px: float = 0.0

    def __post_init__(self) -> None:
        w, h = (int(v) for v in self.image_size)
        if w < 1 or h < 1:
            raise InputError(f"a clip needs a positive size, got {w}x{h}")
        object.__setattr__(self, "image_size", (w, h))
        f = float(self.focal_length_px)
        if not (math.isfinite(f) and f > 0):
            raise InputError(f"the focal length must be positive, got {f}")
        object.__setattr__(self, "focal_length_px", f)
        pp = tuple(float(v) for v in self.principal_point_px)
        if len(pp) != 2 or not all(math.isfinite(v) for v in pp):
            raise InputError(f"the principal point must be two numbers, got {pp}")
        object.__setattr__(self, "principal_point_px", pp)
        model = str(self.distortion_model).upper()
        if model not in TRACKING_COEFFICIENTS:
            raise InputError(
                f"unknown distortion model {self.distortion_model!r}; one of "
                + ", ".join(TRACKING_COEFFICIENTS)
            )
        object.__setattr__(self, "distortion_model", model)
        coef = {k: float(v) for k, v in dict(self.coefficients).items()}
        bad = [k for k, v in coef.items() if not math.isfinite(v)]
        if bad:
            raise InputError(f"distortion coefficients must be finite: {bad}")
        object.__setattr__(self, "coefficients", coef)
        sw = float(self.sensor_width_mm)
        if not (math.isfinite(sw) and sw > 0):
            raise InputError(f"the sensor width must be positive, got {sw} mm")
        object.__setattr__(self, "sensor_width_mm", sw)
        a = float(self.pixel_aspect)
        if not (math.isfinite(a) and a > 0):
            raise InputError(f"the pixel aspect must be positive, got {a}")
        object.__setattr__(self, "pixel_aspect", a)

    # ------------------------------------------------------------ accessors
    def coefficient(self, name: str) -> float:
        """One coefficient by its RNA name (0 when not set)."""
        return float(self.coefficients.get(name, 0.0))

    @property
    def focal_length_mm(self) -> float:
        """``focal_length``: f (px) x sensor width / W, as Blender computes it."""
        return self.focal_length_px * self.sensor_width_mm / self.image_size[0]

    @property
    def principal_point_opencv(self) -> tuple[float, float]:
        """(cx, cy) in OpenCV's (and focalgrid's) pixels."""
        return opencv_principal_point(self.principal_point_px, self.image_size[1])

    def rna_values(self) -> dict:
        """The tracking camera's RNA values, in the order to set them: the sensor
        width before the focal length (Blender derives the mm from it), then the
        model and every coefficient focalgrid writes (0 where the model has
        none)."""
        out = {
            "sensor_width": self.sensor_width_mm,
            "pixel_aspect": self.pixel_aspect,
            "focal_length_pixels": self.focal_length_px,
            "principal_point_pixels": self.principal_point_px,
            "distortion_model": self.distortion_model,
        }
        for name in ALL_COEFFICIENTS:
            out[name] = self.coefficient(name)
        for name in TRACKING_COEFFICIENTS[self.distortion_model]:
            out[name] = self.coefficient(name)
        return out

    def to_dict(self) -> dict:
        """JSON-ready (the model's own coefficients only)."""
        names = TRACKING_COEFFICIENTS[self.distortion_model]
        return {
            "image_size": list(self.image_size),
            "focal_length_px": self.focal_length_px,
            "focal_length_mm": self.focal_length_mm,
            "sensor_width_mm": self.sensor_width_mm,
            "pixel_aspect": self.pixel_aspect,
            "principal_point_pixels": list(self.principal_point_px),
            "principal_point_opencv_px": list(self.principal_point_opencv),
            "distortion_model": self.distortion_model,
            "coefficients": {n: self.coefficient(n) for n in names},
            "model_error_px": self.model_error_px,
        }

    # ------------------------------------------------------------ conversions
    @classmethod
    def from_model(
        cls, model: CameraModel, *, sensor_width_mm: float = 36.0
    ) -> TrackingCamera:
        """The tracking camera of a focalgrid camera (f, principal point,
        distortion normalised by f, image size).

        Raises:
            InputError: no image size, non-square pixels (fx != fy), or a
                division model that folds over inside the frame.
        """
        if model.image_size is None:
            raise InputError("a tracking camera needs the image size")
        if abs(model.fy / model.fx - 1.0) > _SQUARE_TOL:
            raise InputError(
                f"the camera has non-square pixels (fx = {model.fx:.6g}, fy = "
                f"{model.fy:.6g}); focalgrid sets the tracking camera's pixel "
                "aspect to 1 only"
            )
        size = model.image_size
        f = model.fx
        pp = (model.cx, model.cy)
        k1, k2, p1, p2, k3 = (float(v) for v in model.coefficients)
        error = 0.0
        if model.dist is not None and model.division:
            fit = blender_division(k1, f, pp, size)
            kind = "DIVISION"
            coef = dict(zip(TRACKING_COEFFICIENTS[kind], fit.coefficients, strict=True))
            error = fit.max_error_px
        elif p1 == 0.0 and p2 == 0.0:
            kind, coef = "POLYNOMIAL", {"k1": k1, "k2": k2, "k3": k3}
        else:
            kind = "BROWN"
            coef = {
                "brown_k1": k1,
                "brown_k2": k2,
                "brown_k3": k3,
                "brown_k4": 0.0,
                "brown_p1": p2,
                "brown_p2": -p1,
            }
        return cls(
            size,
            f,
            blender_principal_point(pp, size[1]),
            kind,
            coef,
            sensor_width_mm=sensor_width_mm,
            model_error_px=error,
        )

    def to_model(self, *, source: str = "Blender tracking camera") -> CameraModel:
        """The focalgrid camera of this tracking camera (what ``--camera-file``
        reads once written): K with f and OpenCV's principal point, and OpenCV's
        k1, k2, p1, p2, k3 (POLYNOMIAL, BROWN) or focalgrid's division lambda
        fitted to Blender's DIVISION (:func:`focalgrid_division`; its error is
        :meth:`export_error_px`). All coefficients 0: a pinhole.

        Raises:
            InputError: a pixel aspect other than 1, the NUKE model, a BROWN
                ``brown_k4`` (OpenCV's five coefficients have no r^8 term), or a
                DIVISION without a focalgrid counterpart.
        """
        self._check_exportable()
        w, h = self.image_size
        f = self.focal_length_px
        cx, cy = self.principal_point_opencv
        K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        division = False
        c = self.coefficient
        if self.distortion_model == "POLYNOMIAL":
            dist = [c("k1"), c("k2"), 0.0, 0.0, c("k3")]
        elif self.distortion_model == "BROWN":
            dist = [
                c("brown_k1"),
                c("brown_k2"),
                -c("brown_p2"),
                c("brown_p1"),
                c("brown_k3"),
            ]
        else:
            k1, k2 = c("division_k1"), c("division_k2")
            dist = [0.0] * 5
            if k1 or k2:
                (lam,) = focalgrid_division(k1, k2, f, (cx, cy), (w, h)).coefficients
                dist, division = [lam, 0.0, 0.0, 0.0, 0.0], True
        return CameraModel(
            K,
            None if not any(dist) else np.array(dist),
            (w, h),
            division=division,
            sensor_width_mm=self.sensor_width_mm,
            source=source,
        )

    def export_error_px(self) -> float:
        """How far :meth:`to_model`'s camera is from this one (pixels): the
        DIVISION fit's largest error, else 0 (exact)."""
        self._check_exportable()
        k1, k2 = self.coefficient("division_k1"), self.coefficient("division_k2")
        if self.distortion_model != "DIVISION" or not (k1 or k2):
            return 0.0
        cx, cy = self.principal_point_opencv
        return focalgrid_division(
            k1, k2, self.focal_length_px, (cx, cy), self.image_size
        ).max_error_px

    def _check_exportable(self) -> None:
        if abs(self.pixel_aspect - 1.0) > _SQUARE_TOL:
            raise InputError(
                f"the tracking camera's pixel aspect is {self.pixel_aspect:g}; "
                "focalgrid exports square pixels (pixel aspect 1) only"
            )
        if self.distortion_model == "NUKE":
            raise InputError(
                "the NUKE distortion model has no OpenCV counterpart; set the clip "
                "to POLYNOMIAL, BROWN or DIVISION"
            )
        if self.distortion_model == "BROWN" and self.coefficient("brown_k4"):
            raise InputError(
                "BROWN's k4 (r^8) has no counterpart in OpenCV's five coefficients "
                f"(brown_k4 = {self.coefficient('brown_k4'):g}); set it to 0"
            )
