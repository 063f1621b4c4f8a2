"""The result of :func:`.pipeline.calibrate`: f, its interval and everything
behind them, and the ``--json`` object."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .camera import Distortion
from .checkerboard import BoardFit
from .core import InputError, quantile
from .estimate import KappaMethod, UncertaintyBudget, VanishingPoint
from .options import Target
from .pattern import PatternSource, PrintShape

__all__ = ["Calibration", "PatternReport"]


@dataclass(frozen=True)
class PatternReport:
    """The pattern as made, as one view used it.

    Attributes:
        shape (PrintShape): the print's shape and its uncertainty (exact, the
            readings' or a process's default).
        designed_angle_deg (float): the angle between the families as designed.
        angle_deg (float): the printed angle the view was solved with (a board:
            the angle between its cells' edges).
        angle_std_deg (float): its standard deviation.
        directions_deg (tuple[float, float]): the families' designed directions on
            the plate (degrees from plate x).
        focal_per_degree (float): (1/f) df/dalpha of this view (per degree; nan
            for a board, whose f is fitted on every corner).
        gradient_px (tuple[float, float] | None): a board's df/d(mismatch, skew)
            (pixels per unit; the skew in radians), None for lines.
        mirrored (bool): a board's corners were found in an order that mirrors
            plate x, y as the camera sees them (the skew's sign taken so).
    """

    shape: PrintShape
    designed_angle_deg: float
    angle_deg: float
    angle_std_deg: float
    directions_deg: tuple[float, float]
    focal_per_degree: float = math.nan
    gradient_px: tuple[float, float] | None = None
    mirrored: bool = False

    @property
    def source(self) -> PatternSource:
        return self.shape.source

    def describe(self) -> str:
        """One line for the report."""
        return self.shape.describe()

    def to_dict(self) -> dict:
        out = {
            "source": str(self.shape.source),
            "process": self.shape.process,
            "description": self.shape.describe(),
            "designed_angle_deg": float(self.designed_angle_deg),
            "angle_deg": float(self.angle_deg),
            "angle_std_deg": float(self.angle_std_deg),
            "directions_deg": [float(v) for v in self.directions_deg],
            "focal_per_degree": _num(self.focal_per_degree),
            "shape": self.shape.to_dict(),
        }
        if self.gradient_px is not None:
            out["gradient_px"] = [float(v) for v in self.gradient_px]
        return out


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`.

    Attributes:
        focal_length_px (float): f_hat (pixels).
        std_px (float): sqrt(V[f]) (pixels).
        ci_px (tuple[float, float]): f_hat -+ z sigma at ``confidence``.
        confidence (float): the interval's confidence level.
        kappa (float): image resolution used in eq. 2.
        kappa_method (KappaMethod): which rule gave ``kappa``.
        epsilon_px (float): image accuracy eps of that rule (pixels).
        kappa_estimates (dict[str, float]): kappa by every rule, for comparison.
        n_lines (tuple[int, int]): lines used per family.
        vanishing_points_px (ndarray (2, 2)): the vanishing points (pixels; inf if at
            infinity).
        principal_point_px (tuple[float, float]): the principal point used.
        angle_deg (float): angle between the families in the scene.
        iterations (int): f <- f_hat iterations.
        image_size (tuple[int, int]): (W, H).
        target (Target): grid or checkerboard.
        segments (list of two ndarray (n, 2, 2)): the used part of each fitted line.
        rejected_segments (ndarray (k, 2, 2)): lines found but not used.
        detected_segments (ndarray (n, 2, 2) | None): every line of both
            families as detected, before the robust solver drops any (a video's
            next frame starts from them; None for a board).
        detected_family_sizes (tuple[int, int] | None): how many of
            ``detected_segments`` belong to the first family (they come first)
            and to the second.
        renormalization_c (tuple[float, float]): final renormalization constants
            (about (N - 2) / N when kappa matches the lines' scatter).
        variance_inflation (tuple[float, float]): factor applied to each V[m]:
            with ``RENORMALIZATION``, the family's noise level c N / (N - 2) (the
            lines' scatter about their vanishing point relative to the residual
            kappa); with the other rules, that level only where it is
            significantly (99 %) above 1, else 1.
        dof (float): degrees of freedom of sigma (Satterthwaite's, from the two
            families' N - 2 with ``RENORMALIZATION``; inf when kappa is taken as
            known): the intervals use Student's t quantile.
        sensor_width_mm (float | None): for ``focal_length_mm``.
        distortion (Distortion | None): the lens distortion removed from the points
            (given, or estimated with standard errors), None for a pinhole.
        distortion_source (str): where it came from ("none", "given",
            "estimated (k1)", or why an estimate was not possible).
        std_lines_px (float): the part of ``std_px`` from the lines' noise.
        std_distortion_px (float): the part from the distortion estimate's
            uncertainty (0 if given or none).
        std_camera_px (float): the part from a previous calibration's uncertainty
            (``camera_uncertainty``: its principal point, distortion and the
            distortion's focal length; 0 if none).
        std_pattern_px (float): the part from the pattern as made (the printed
            angle's uncertainty, or a board's cell shape: the reference square's
            readings or the process's default tolerance; 0 if exact);
            std_px^2 = the sum of the four squares.
        pattern (PatternReport | None): the pattern as made, as this view used
            it (which source, the printed angle, df/dalpha).
        tilt_deg (float): angle between the plate's normal and the optical axis,
            from the vanishing points and f.
        board (tuple[int, int] | None): inner corners (cols, rows) when the
            checkerboard's corners were used.
        tracks (list of two lists of ndarray (k, 2)): with a lens distortion,
            per used line its image points thinned to <= 40 (pixels; curved), for
            the overlay; empty for a pinhole, whose lines are ``segments``.
        budget (UncertaintyBudget | None): sigma's parts as :mod:`.budget` gave
            them (``std_px``, ``std_lines_px``, ... repeat them).
        vanishing (tuple[VanishingPoint, VanishingPoint] | None): the solver's
            vanishing points (N-vectors defined with ``focal_length_px`` and
            ``principal_point_px``) with their V[m] (eq. 8) before the budget's
            ``variance_inflation``, for :mod:`.multiview`.
        variance_factor (float): the factor 1 / (1 - F')^2 the lines' V[f] carries
            when the distortion is normalised by the tentative f (1 else).
        method (str): how f was estimated ("vanishing points" of two families,
            or every corner of a board of known size).
        board_fit (BoardFit | None): with a board, :func:`.board.fit_board`'s
            result (first-order and jackknife sigma, corner noise, pose).
    """

    focal_length_px: float
    std_px: float
    ci_px: tuple[float, float]
    confidence: float
    kappa: float
    kappa_method: KappaMethod
    epsilon_px: float
    kappa_estimates: dict[str, float]
    n_lines: tuple[int, int]
    vanishing_points_px: np.ndarray
    principal_point_px: tuple[float, float]
    angle_deg: float
    iterations: int
    image_size: tuple[int, int]
    target: Target
    segments: list[np.ndarray] = field(repr=False)
    rejected_segments: np.ndarray = field(repr=False)
    renormalization_c: tuple[float, float] = (float("nan"), float("nan"))
    variance_inflation: tuple[float, float] = (1.0, 1.0)
    dof: float = math.inf
    sensor_width_mm: float | None = None
    distortion: Distortion | None = field(default=None, repr=False)
    distortion_source: str = "none"
    std_lines_px: float = float("nan")
    std_distortion_px: float = 0.0
    std_camera_px: float = 0.0
    std_pattern_px: float = 0.0
    pattern: PatternReport | None = field(default=None, repr=False, compare=False)
    tilt_deg: float = float("nan")
    board: tuple[int, int] | None = None
    tracks: list = field(default_factory=list, repr=False)
    budget: UncertaintyBudget | None = field(default=None, repr=False, compare=False)
    vanishing: tuple[VanishingPoint, VanishingPoint] | None = field(
        default=None, repr=False, compare=False
    )
    variance_factor: float = field(default=1.0, repr=False, compare=False)
    method: str = "vanishing points"
    board_fit: BoardFit | None = field(default=None, repr=False, compare=False)
    detected_segments: np.ndarray | None = field(
        default=None, repr=False, compare=False
    )
    detected_family_sizes: tuple[int, int] | None = field(
        default=None, repr=False, compare=False
    )

    @property
    def ci95_px(self) -> tuple[float, float]:
        """The 95 % interval f_hat -+ t_0.975(dof) sigma (1.96 sigma for
        dof = inf)."""
        z = quantile(0.95, self.dof)
        return (
            self.focal_length_px - z * self.std_px,
            self.focal_length_px + z * self.std_px,
        )

    @property
    def focal_length_mm(self) -> float | None:
        """f in mm when the sensor width is known (sensor spans the frame width)."""
        if self.sensor_width_mm is None:
            return None
        return self.focal_length_px * self.sensor_width_mm / self.image_size[0]

    def with_sensor_width(self, sensor_width_mm: float | None) -> Calibration:
        """A copy that also reports the focal length in mm."""
        if sensor_width_mm is not None and not (
            math.isfinite(sensor_width_mm) and sensor_width_mm > 0
        ):
            raise InputError(f"sensor width must be positive, got {sensor_width_mm}")
        return replace(self, sensor_width_mm=sensor_width_mm)

    def to_dict(self) -> dict:
        """The ``--json`` object (plain floats and lists)."""
        vp = [[_num(v) for v in p] for p in np.asarray(self.vanishing_points_px)]
        out = {
            "focal_length_px": float(self.focal_length_px),
            "std_px": float(self.std_px),
            "ci95_px": [float(v) for v in self.ci95_px],
            "ci_px": [float(v) for v in self.ci_px],
            "confidence": float(self.confidence),
            "kappa": float(self.kappa),
            "kappa_method": str(self.kappa_method),
            "kappa_estimates": {k: float(v) for k, v in self.kappa_estimates.items()},
            "epsilon_px": float(self.epsilon_px),
            "n_lines": [int(n) for n in self.n_lines],
            "n_rejected": len(self.rejected_segments),
            "vanishing_points_px": vp,
            "principal_point_px": [float(v) for v in self.principal_point_px],
            "angle_deg": float(self.angle_deg),
            "iterations": int(self.iterations),
            "image_size_px": [int(v) for v in self.image_size],
            "target": str(self.target),
            "renormalization_c": [_num(c) for c in self.renormalization_c],
            "variance_inflation": [float(v) for v in self.variance_inflation],
            "dof": _num(self.dof),
        }
        out["distortion_source"] = self.distortion_source
        d = self.distortion
        out["distortion"] = (
            d.to_dict(float(self.focal_length_px)) if hasattr(d, "to_dict") else None
        )
        out["std_lines_px"] = _num(self.std_lines_px)
        out["std_distortion_px"] = float(self.std_distortion_px)
        out["std_camera_px"] = float(self.std_camera_px)
        out["std_pattern_px"] = float(self.std_pattern_px)
        out["pattern"] = None if self.pattern is None else self.pattern.to_dict()
        out["tilt_deg"] = _num(self.tilt_deg)
        out["board"] = None if self.board is None else [int(v) for v in self.board]
        if self.board is not None:
            out["method"] = self.method
        out["conditional_on_principal_point"] = True
        if self.sensor_width_mm is not None:
            out["sensor_width_mm"] = float(self.sensor_width_mm)
            out["focal_length_mm"] = float(self.focal_length_mm)
        return out


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None
