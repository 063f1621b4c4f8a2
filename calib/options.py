"""The calibrator's settings, one small frozen options object per stage.

:class:`CalibrationOptions` holds what the whole view shares (the pattern's angle,
the principal point, the interval's level) and one object per stage of
:func:`.pipeline.calibrate`:

- :class:`DetectionOptions` (steps 2-3): what the image shows and how its lines
  are found;
- :class:`LensOptions` (step 4): the lens distortion, given or estimated, and a
  previous calibration's uncertainty;
- :class:`FocalOptions` (steps 5-6): how f and its uncertainty are estimated, and
  when a view is refused as too flat;
- :class:`PatternOptions` (steps 5-6): the pattern as made: exact, the reference
  square's readings, or a process's default tolerance (the angle the solver
  uses and the pattern's own part of sigma).
- :class:`ImageOptions` (step 1): which plane of a colour photo is calibrated
  (green by default) and what the other planes measure (docs/colour.md).

Each has a ``check()`` that validates and normalises it (strings to enums,
numbers to floats); :meth:`CalibrationOptions.check` checks them all for an image
size. Nothing here imports the stages, so the options are light to build.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum

from .camera import CameraUncertainty, Distortion, DistortionModel, image_centre
from .core import InputError, parse_pair
from .estimate import ALPHA_STAR_DEG, CovarianceModel, KappaMethod
from .pattern import (
    DEFAULT_READING_SIGMA_MM,
    PatternSource,
    PrintShape,
    parse_as_built,
    symmetric_directions_deg,
)

__all__ = [
    "CalibrationOptions",
    "Channel",
    "DetectionOptions",
    "FocalOptions",
    "ImageOptions",
    "LensOptions",
    "PatternOptions",
    "RidgeWeights",
    "Target",
]


class Target(StrEnum):
    """What the image shows."""

    GRID = "grid"
    CHECKERBOARD = "checkerboard"


@dataclass(frozen=True)
class DetectionOptions:
    """Steps 2-3: what the image shows and how its lines are found.

    Attributes:
        target (Target): ``grid`` (the stroke pattern) or ``checkerboard``.
            Defaults to grid.
        board (tuple[int, int] | str | None): a checkerboard's inner corners (cols,
            rows), e.g. (9, 6) or "9x6": the corners are found with OpenCV and
            their rows and columns are the two families. Implies
            ``target=checkerboard``. Defaults to None (the board-size-free edge
            method).
        cell (tuple[float, float] | str | None): with ``board``, the cells' width
            and height (e.g. mm; only the aspect matters), "W,H" or a pair.
            Defaults to None (square cells).
        max_stroke_width_px (float): widest stroke looked for (pixels). Defaults
            to 10.
        centroid_correction (bool): move the strokes' ridge points from the
            midpoints of their images onto the images of their centre lines
            (:func:`.grid.centroid_corrected`; pattern without distortion only).
            Defaults to True.
        defocus_correction (bool): remove the ridge shift that defocus varying
            across the plate causes (:func:`.grid.correct_detection`; pattern
            without distortion only; sharp images are left as they are).
            Defaults to True.
    """

    target: Target | str = Target.GRID
    board: tuple[int, int] | str | None = None
    cell: tuple[float, float] | str | None = None
    max_stroke_width_px: float = 10.0
    centroid_correction: bool = True
    defocus_correction: bool = True

    def check(self) -> DetectionOptions:
        """The options validated: the target an enum, the board parsed (and the
        target then ``CHECKERBOARD``), the cell two positive numbers.

        Raises:
            InputError: an unknown target, a bad board or cell.
        """
        try:
            target = Target(str(self.target).lower())
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        board = self.board
        if board is not None:
            from .checkerboard import parse_board

            board = parse_board(board)
            target = Target.CHECKERBOARD
        cell = self.cell
        if cell is not None:
            cell = parse_pair(
                cell, float, f"cell size must be W,H (e.g. 25,20), got {cell!r}"
            )
            if not all(math.isfinite(v) and v > 0 for v in cell):
                raise InputError(f"cell size must be two positive numbers, got {cell}")
        return replace(self, target=target, board=board, cell=cell)


@dataclass(frozen=True)
class LensOptions:
    """Step 4: the lens distortion removed from the points, and a previous
    calibration's uncertainty.

    Attributes:
        distortion (Distortion | None): known lens distortion, applied to the
            ridge points before line fitting. If it has no ``reference_focal_px``
            it is normalised by the tentative f and f solves f = F(f) (the
            variance scaled by 1 / (1 - F')^2). Defaults to none.
        estimate (DistortionModel | str | None): ``k1``, ``k1k2`` or ``division``:
            estimate radial distortion from the straightness of the detected lines
            (plumb-line, re-estimated after outlier lines are dropped); its
            uncertainty is propagated into the interval. Excludes ``distortion``.
            Defaults to None.
        required (bool): with ``estimate``, whether a plumb-line estimate the
            lines do not determine is an error (True) or the calibration goes on
            as a pinhole and says so in ``distortion_source`` (False). Defaults to
            True.
        camera_uncertainty (CameraUncertainty | None): the covariance of a
            previous calibration's f (the normaliser of a given ``distortion``),
            principal point and distortion coefficients (e.g. from ``focalgrid
            lens``): propagated into sigma (first order, central differences at
            half a standard deviation, the lines held fixed) and into the degrees
            of freedom (Welch-Satterthwaite with its ``dof``). Rows that do not
            apply are ignored: the distortion's when it is estimated from this
            image (held at its estimate) or absent, f's when the distortion has no
            ``reference_focal_px``. Defaults to None (taken as exact).
    """

    distortion: Distortion | None = None
    estimate: DistortionModel | str | None = None
    required: bool = True
    camera_uncertainty: CameraUncertainty | None = None

    @property
    def removes_distortion(self) -> bool:
        """Whether a distortion is given or estimated (the lines are curved)."""
        return self.distortion is not None or self.estimate is not None

    def check(
        self,
        image_size: tuple[int, int] | None = None,
        principal_point: tuple[float, float] | None = None,
    ) -> LensOptions:
        """The options validated: the model an enum; a given distortion with its
        own focal length (``@F``, a camera file's) plausible for an image of
        ``image_size`` about ``principal_point`` (it does not fold over inside
        the image, :meth:`~.camera.Distortion.check_plausible`).

        Raises:
            InputError: an unknown model, both a distortion and its estimate, or
                a distortion no lens has.
        """
        d = self.distortion
        if (
            image_size is not None
            and getattr(d, "reference_focal_px", None)
            and hasattr(d, "check_plausible")
        ):
            d.check_plausible(*image_size, principal_point)
        try:
            model = (
                None
                if self.estimate is None
                else DistortionModel(str(self.estimate).lower())
            )
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        if model is not None and self.distortion is not None:
            raise InputError("give a distortion or estimate it, not both")
        return replace(self, estimate=model)


@dataclass(frozen=True)
class FocalOptions:
    """Steps 5-6: how f and its uncertainty are estimated.

    Attributes:
        kappa_method (KappaMethod | str): how kappa is estimated. Defaults to
            ``RENORMALIZATION`` (the residual kappa rescaled per family by the
            lines' scatter about their vanishing point, with a Student t
            interval; coverage-tested; the paper's half-width rule gives far too
            wide intervals on clean images).
        covariance_model (CovarianceModel | str): V[n] model. Defaults to eq. 2.
        initial_focal_px (float | None): starting f (pixels). Defaults to
            max(W, H).
        min_tilt_deg (float): refuse (NotObservableError) views whose plate is
            closer than this to fronto-parallel (degrees). Defaults to 0 (only
            the observability and sigma checks).
    """

    kappa_method: KappaMethod | str = KappaMethod.RENORMALIZATION
    covariance_model: CovarianceModel | str = CovarianceModel.PAPER
    initial_focal_px: float | None = None
    min_tilt_deg: float = 0.0

    def check(self) -> FocalOptions:
        """The options validated: the enums as enums.

        Raises:
            InputError: an unknown kappa rule or covariance model.
        """
        try:
            kappa_method = KappaMethod(str(self.kappa_method).lower())
            covariance_model = CovarianceModel(str(self.covariance_model).lower())
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        return replace(
            self, kappa_method=kappa_method, covariance_model=covariance_model
        )


class Channel(StrEnum):
    """Which plane of a colour image is calibrated."""

    #: green for a colour image; a grey image, or one whose channels agree to
    #: within :data:`.core.imageio.GREY_TOLERANCE_LEVELS`, as grey (luma)
    AUTO = "auto"
    GREEN = "g"
    RED = "r"
    BLUE = "b"
    #: today's grey: 0.299 R + 0.587 G + 0.114 B
    LUMA = "luma"


class RidgeWeights(StrEnum):
    """The ridge points' weights in the grid's detection (docs/colour.md, "Ridge
    weights by the photo's history")."""

    #: signed for a colour photo of the grid that was never a JPEG (its file's
    #: header, :func:`.grid.was_jpeg`), clipped for every other image
    AUTO = "auto"
    #: the ink above the brighter window end, clipped at 0
    CLIPPED = "clipped"
    #: the ink about the straight line through the window's ends, not clipped
    SIGNED = "signed"


@dataclass(frozen=True)
class ImageOptions:
    """Step 1: which plane of a colour photo is calibrated, and what the others
    measure (docs/colour.md).

    Attributes:
        channel (Channel | str): ``auto`` (default: green for colour input, a grey
            image as it is), ``g``, ``r``, ``b`` or ``luma``.
        green_sites (bool): re-interpolate green from the sensor's green sites
            when the demosaic's pattern is found in the image
            (:func:`.grid.colour.green_phase`), so that no red or blue reaches
            it. Defaults to True.
        lateral_ca (bool): measure the other planes on the lines found, for
            ``focal_length_px_by_channel`` and the lateral chromatic aberration.
            Defaults to True.
        ridge_weights (RidgeWeights | str): the grid detection's ridge weights.
            Defaults to ``auto``: signed weights (no noise pedestal, no ramp) on
            a colour photo of the grid that was never a JPEG, whose chroma they
            would turn into a bias; clipped weights (as always) on a JPEG, a
            grey image and ``channel="luma"``.
        undo_sharpening (bool): on an image the defocus correction corrects, look
            for a camera's unsharp mask on the strokes and undo it first
            (:mod:`.grid.unsharp`; grey images too: an image without one is
            corrected as before). Defaults to True.
        flat_field (bool): on a colour photo of the stroke grid, divide the
            plane calibrated by the backlight's smooth illumination before its
            lines are found (:func:`.grid.flatfield.flat_field`), so that
            vignetting leaves no ramp in the ink for the clipped weights to
            turn into a magnification; the other planes are measured on the
            unflattened planes. Grey images and ``channel="luma"`` never (the
            grey path as always). Defaults to True.
    """

    channel: Channel | str = Channel.AUTO
    green_sites: bool = True
    lateral_ca: bool = True
    ridge_weights: RidgeWeights | str = RidgeWeights.AUTO
    undo_sharpening: bool = True
    flat_field: bool = True

    def check(self) -> ImageOptions:
        """The options validated: the enums as enums.

        Raises:
            InputError: an unknown channel or weights.
        """
        try:
            channel = Channel(str(self.channel).lower())
            weights = RidgeWeights(str(self.ridge_weights).lower())
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        return replace(self, channel=channel, ridge_weights=weights)


@dataclass(frozen=True)
class PatternOptions:
    """Steps 5-6: the pattern as made, and what it does to the angle and to sigma.

    The library's default is **exact**: :func:`.pipeline.calibrate` takes the
    pattern to be the design (what a render is, and a glass or metrology target),
    so a library user who renders a design gets the design's angle and no
    pattern part, as before. A photo of a print is not exact: ``focalgrid
    calibrate`` (and Blender's Calibrate Photo) default to
    :meth:`process_default` ("print"), and the reference square's readings
    (:meth:`from_readings`) replace that assumption by a measurement. Build these
    for photos of a print in a library too.

    Attributes:
        shape (PrintShape): the print's in-plane shape and its uncertainty
            (:mod:`.pattern.asbuilt`). Defaults to exact.
        directions_deg (tuple[float, float] | None): the two families' directions
            on the plate as designed (degrees from plate x, the design's
            ``families[i].direction_deg``): the printed angle between them is the
            one the solver uses. Defaults to None: symmetric about plate y at
            :attr:`CalibrationOptions.angle_deg` (the default design), or along
            plate x and y for a checkerboard's edges.
    """

    shape: PrintShape = field(default_factory=PrintShape)
    directions_deg: tuple[float, float] | None = None

    @classmethod
    def exact(cls, directions_deg=None) -> PatternOptions:
        """A pattern whose geometry is trusted: renders, glass, metrology."""
        return cls(PrintShape.exact(), directions_deg)

    @classmethod
    def process_default(
        cls, process: str = "print", directions_deg=None
    ) -> PatternOptions:
        """Nothing measured: ``process``'s documented default tolerance
        (:data:`.pattern.PROCESS_TOLERANCES`; an assumption derived from what
        the interval must cover, see ``docs/as-built.md``)."""
        return cls(PrintShape.process_default(process), directions_deg)

    @classmethod
    def from_readings(
        cls,
        text: str,
        sigma_mm: float = DEFAULT_READING_SIGMA_MM,
        directions_deg=None,
    ) -> PatternOptions:
        """The reference square's readings, ``"X,Y,D1,D2@N"`` (or ``@NX,NY``; mm)
        or ``"exact"`` (:func:`.pattern.parse_as_built`)."""
        return cls(parse_as_built(text, sigma_mm), directions_deg)

    @property
    def source(self) -> PatternSource:
        """exact, readings or default."""
        return self.shape.source

    def directions(self, angle_deg: float, checkerboard: bool = False):
        """The designed directions (degrees): given, or the default for the
        angle (checkerboard edges: plate x and y)."""
        if self.directions_deg is not None:
            return tuple(float(v) for v in self.directions_deg)
        if checkerboard:
            return (0.0, 90.0)
        return symmetric_directions_deg(angle_deg)

    def check(self, angle_deg: float) -> PatternOptions:
        """The options validated: a shape, and directions ``angle_deg`` apart.

        Raises:
            InputError: not a :class:`PrintShape`, or directions that do not
                make the angle.
        """
        if not isinstance(self.shape, PrintShape):
            raise InputError(
                f"the pattern's shape must be a PrintShape, got {self.shape!r}"
            )
        if self.directions_deg is None:
            return self
        try:
            d = tuple(float(v) for v in self.directions_deg)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"the families' directions must be two numbers, got "
                f"{self.directions_deg!r}"
            ) from exc
        between = abs((d[1] - d[0] + 180.0) % 360.0 - 180.0) if len(d) == 2 else 0
        if len(d) != 2 or not all(math.isfinite(v) for v in d):
            raise InputError(f"the families' directions must be two numbers, got {d}")
        if abs(between - angle_deg) > 1e-6:
            raise InputError(
                f"the families' directions {d[0]:g} and {d[1]:g} degrees make "
                f"{between:g} degrees, not the angle {angle_deg:g}"
            )
        return replace(self, directions_deg=d)


@dataclass(frozen=True)
class CalibrationOptions:
    """Every setting of :func:`.pipeline.calibrate`.

    f is always conditional on the principal point (given, or the image centre).

    Attributes:
        angle_deg (float): angle between the two families on the plate, both
            directions pointing away from the camera (degrees). Defaults to
            alpha* = 66.42182152.
        principal_point (tuple[float, float] | None): (cx, cy) pixels. Defaults to
            the image centre ((W - 1) / 2, (H - 1) / 2).
        confidence (float): level of ``ci_px``. Defaults to 0.95.
        sensor_width_mm (float | None): report ``focal_length_mm`` too.
        detection (DetectionOptions): steps 2-3.
        lens (LensOptions): step 4.
        focal (FocalOptions): steps 5-6.
        pattern (PatternOptions): the pattern as made. Defaults to exact (see
            :class:`PatternOptions`: the command line's default for a photo is
            the process's tolerance).
        image (ImageOptions): step 1, a colour image's plane.
    """

    angle_deg: float = ALPHA_STAR_DEG
    principal_point: tuple[float, float] | None = None
    confidence: float = 0.95
    sensor_width_mm: float | None = None
    detection: DetectionOptions = field(default_factory=DetectionOptions)
    lens: LensOptions = field(default_factory=LensOptions)
    focal: FocalOptions = field(default_factory=FocalOptions)
    pattern: PatternOptions = field(default_factory=PatternOptions)
    image: ImageOptions = field(default_factory=ImageOptions)

    def check(self, image_size: tuple[int, int]) -> CalibrationOptions:
        """The options validated and normalised for an image of ``image_size``:
        numbers as floats, the principal point resolved (the image centre if
        None), every stage's options checked.

        Args:
            image_size (tuple[int, int]): (W, H) pixels.

        Returns:
            CalibrationOptions: a checked copy.

        Raises:
            InputError: a bad angle, confidence, principal point or stage option.
        """
        angle_deg = _number(self.angle_deg, "the angle")
        if not (0.0 < angle_deg < 180.0) or not math.isfinite(angle_deg):
            raise InputError(
                f"the angle between the families must be in (0, 180) degrees, got "
                f"{angle_deg:g}"
            )
        confidence = _number(self.confidence, "confidence")
        if not (0.0 < confidence < 1.0):
            raise InputError(f"confidence must be in (0, 1), got {confidence:g}")
        pp = _principal_point(self.principal_point, image_size)
        return replace(
            self,
            angle_deg=angle_deg,
            confidence=confidence,
            principal_point=pp,
            detection=self.detection.check(),
            lens=self.lens.check(image_size, pp),
            focal=self.focal.check(),
            pattern=self.pattern.check(angle_deg),
            image=self.image.check(),
        )


def _number(value, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be a number, got {value!r}") from exc


def _principal_point(principal_point, size: tuple[int, int]) -> tuple[float, float]:
    if principal_point is None:
        return image_centre(*size)
    try:
        pp = tuple(float(v) for v in principal_point)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"principal point must be two numbers, got {principal_point!r}"
        ) from exc
    if len(pp) != 2 or not all(math.isfinite(v) for v in pp):
        raise InputError(f"principal point must be two numbers, got {pp}")
    return pp
