"""What a camera file holds: the calibrated camera's matrix, distortion, image size
and the covariance of its parameters, as the readers (:mod:`.readers`) return it and
the writers (:mod:`.writers`) take it; and the formats' shared constants.

:class:`CameraFile` is what a file says (the readers' result); :class:`CameraModel`
adds what a calibration knows about it (f's interval, which parameters were
estimated, the sensor), for the writers. Neither knows about YAML or JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import InputError
from .distortion import COEFFICIENT_NAMES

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


#: COLMAP camera models and their parameters, in cameras.txt order.
COLMAP_PARAMS = {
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
        """The camera of a :class:`~..checkerboard.LensCalibration` (jackknife
        covariance, n - 1 degrees of freedom; f's interval a Student t one)."""
        from ..core import quantile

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
