"""One photo's set-up: its lens distortion, principal point and camera file.

The command line (``focalgrid calibrate``), the Blender operator (Calibrate Image)
and :func:`calibrate_photo` all describe a photo with a :class:`PhotoSetup` and
turn it into :class:`~.options.CalibrationOptions` with :func:`photo_options`,
the one place that reads camera files for the calibrator and applies the default
min-tilt rule (:data:`MIN_TILT_WITH_DISTORTION_DEG`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path

from .camera import COEFFICIENT_NAMES, Distortion, DistortionModel
from .core import InputError
from .options import (
    CalibrationOptions,
    DetectionOptions,
    LensOptions,
    PatternOptions,
    Target,
)
from .pipeline import calibrate
from .result import Calibration

#: The min-tilt default when a lens distortion is removed (degrees): its model and
#: principal-point errors the interval does not carry grow as the view flattens.
MIN_TILT_WITH_DISTORTION_DEG = 20.0


class DistortionSetup(StrEnum):
    """Where the photo's lens distortion comes from."""

    #: a pinhole: no distortion removed
    NONE = "none"
    #: known coefficients (:attr:`PhotoSetup.coefficients`)
    GIVEN = "given"
    #: estimated from the photo's lines (plumb-line, :attr:`PhotoSetup.model`)
    ESTIMATED = "estimated"
    #: a previous calibration's file (:attr:`PhotoSetup.camera_file`)
    CAMERA_FILE = "camera-file"


@dataclass(frozen=True)
class PhotoSetup:
    """A photo's distortion, principal point and uncertainty set-up.

    Attributes:
        distortion (DistortionSetup): none, given coefficients, estimated with a
            model, or a camera file. Defaults to ``NONE``.
        coefficients (Distortion | None): the known distortion (``GIVEN``).
        model (DistortionModel): the plumb-line model (``ESTIMATED``). Defaults to
            ``K1``.
        camera_file (str | PathLike | None): a previous calibration (OpenCV
            YAML/XML/JSON, ROS camera_info, ``focalgrid lens``'s JSON;
            ``CAMERA_FILE``): its distortion, principal point and covariance.
        principal_point (tuple[float, float] | str | PathLike | None): (cx, cy)
            pixels, or text as ``--principal-point`` takes it ("cx,cy" or a
            calibration file, whose principal-point covariance then applies);
            overrides the camera file's. Defaults to None (the camera file's, else
            the image centre).
        min_tilt_deg (float | None): refuse views closer than this to
            fronto-parallel (degrees). Defaults to None:
            :data:`MIN_TILT_WITH_DISTORTION_DEG` when a distortion is removed (given,
            from the file, or estimated), else 0.
        distortion_required (bool): ``ESTIMATED``: an estimate the lines do not
            determine is an error (True) or the photo is taken as a pinhole
            (False). Defaults to True.
        camera_uncertainty (bool): propagate the camera file's (and a
            principal-point file's) covariance into the interval; False takes
            their values as exact. Defaults to True.
    """

    distortion: DistortionSetup = DistortionSetup.NONE
    coefficients: Distortion | None = None
    model: DistortionModel = DistortionModel.K1
    camera_file: str | os.PathLike | None = None
    principal_point: tuple[float, float] | str | os.PathLike | None = None
    min_tilt_deg: float | None = None
    distortion_required: bool = True
    camera_uncertainty: bool = True

    def check(self) -> PhotoSetup:
        """The set-up with its enums normalised.

        Raises:
            InputError: an unknown distortion source or model, ``GIVEN`` without
                coefficients, ``CAMERA_FILE`` without a file.
        """
        try:
            source = DistortionSetup(str(self.distortion).lower())
            model = DistortionModel(str(self.model).lower())
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        if source is DistortionSetup.GIVEN and self.coefficients is None:
            raise InputError("a given distortion needs its coefficients")
        if source is DistortionSetup.CAMERA_FILE and not self.camera_file:
            raise InputError("a camera-file distortion needs the camera file")
        return replace(self, distortion=source, model=model)


def photo_options(
    setup: PhotoSetup,
    base: CalibrationOptions | None = None,
    *,
    image_size: tuple[int, int] | None = None,
) -> CalibrationOptions:
    """``base`` with the photo's distortion, principal point, min tilt and camera
    uncertainty from ``setup`` (camera files read here).

    Args:
        setup (PhotoSetup): the photo's set-up.
        base (CalibrationOptions | None): the other settings (angle, target,
            confidence, ...). Defaults to ``CalibrationOptions()``.
        image_size (tuple[int, int] | None): (W, H) of the photo, to check a
            camera file's image size against. Defaults to None (not checked).

    Returns:
        CalibrationOptions: ``base`` with ``principal_point``, the lens options
        (``lens``: ``distortion``, ``estimate``, ``required``,
        ``camera_uncertainty``) and ``focal.min_tilt_deg`` replaced.

    Raises:
        InputError: an unreadable camera or principal-point file or value, or a
            camera file for another image size.
    """
    from .camera import (
        parse_principal_point,
        principal_point_uncertainty,
        read_camera_file,
    )

    setup = setup.check()
    distortion, estimate, pp, unc = None, None, None, None
    if setup.distortion is DistortionSetup.CAMERA_FILE:
        cf = read_camera_file(setup.camera_file)
        if (
            image_size is not None
            and cf.image_size is not None
            and tuple(cf.image_size) != tuple(image_size)
        ):
            raise InputError(
                f"the camera file is for {cf.image_size[0]}x{cf.image_size[1]} px "
                f"images, the photo is {image_size[0]}x{image_size[1]}"
            )
        unc = cf.uncertainty if setup.camera_uncertainty else None
        pp = cf.principal_point
        if cf.dist is None:
            if unc is not None:
                unc = unc.restricted(("cx", "cy"))
        else:
            distortion = Distortion.from_coefficients(
                cf.dist, reference_focal_px=float(cf.K[0, 0])
            )
            if cf.division:
                distortion = replace(distortion, division=True)
    elif setup.distortion is DistortionSetup.GIVEN:
        distortion = setup.coefficients
    elif setup.distortion is DistortionSetup.ESTIMATED:
        estimate = setup.model
    if setup.principal_point is not None:
        pp_unc = None
        if isinstance(setup.principal_point, (str, os.PathLike)):
            text = os.fspath(setup.principal_point)
            pp = parse_principal_point(text)
            if setup.camera_uncertainty:
                pp_unc = principal_point_uncertainty(text)
        else:
            pp = setup.principal_point
        # the principal point's uncertainty is now that of the given one
        if unc is not None:
            unc = unc.restricted(("f", *COEFFICIENT_NAMES))
        unc = pp_unc.combined(unc) if pp_unc is not None else unc
    if unc is not None and unc.is_zero:
        unc = None
    min_tilt = setup.min_tilt_deg
    if min_tilt is None:
        removed = distortion is not None or estimate is not None
        min_tilt = MIN_TILT_WITH_DISTORTION_DEG if removed else 0.0
    base = base if base is not None else CalibrationOptions()
    return replace(
        base,
        principal_point=pp,
        lens=LensOptions(
            distortion=distortion,
            estimate=estimate,
            required=setup.distortion_required,
            camera_uncertainty=unc,
        ),
        focal=replace(base.focal, min_tilt_deg=min_tilt),
    )


@dataclass(frozen=True)
class PhotoCalibration:
    """The result of :func:`calibrate_photo`: the photo, the options it was
    calibrated with and the :class:`~.result.Calibration`.

    Attributes:
        image (str): the photo's path.
        width_px (int): its width.
        height_px (int): its height.
        alpha_deg (float): the angle between the families used (90 for a board).
        calibration (Calibration): the result (``principal_point_px`` is the one
            the result is conditional on).
        options (CalibrationOptions): the options it was calibrated with.
    """

    image: str
    width_px: int
    height_px: int
    alpha_deg: float
    calibration: Calibration
    options: CalibrationOptions

    @property
    def focal_length_px(self) -> float:
        return float(self.calibration.focal_length_px)

    @property
    def std_px(self) -> float:
        return float(self.calibration.std_px)

    @property
    def confidence(self) -> float:
        return float(self.calibration.confidence)

    @property
    def ci_px(self) -> tuple[float, float]:
        """f's interval at ``confidence``."""
        return tuple(float(v) for v in self.calibration.ci_px)

    @property
    def principal_point_px(self) -> tuple[float, float]:
        return tuple(float(v) for v in self.calibration.principal_point_px)

    @property
    def message(self) -> str:
        """One line for the report (Blender's status bar)."""
        cal = self.calibration
        f, (lo, hi), pp = self.focal_length_px, self.ci_px, self.principal_point_px
        lens_note = ""
        d = cal.distortion
        if d is not None:
            k1 = d.with_reference_focal(f)
            lens_note = f"; k1 {k1.k1:+.4f} ({cal.distortion_source})"
        elif self.options.lens.estimate is not None:
            lens_note = f"; distortion {cal.distortion_source}"
        return (
            f"f = {f:.2f} px ± {self.std_px:.2f}, {100 * self.confidence:g} % "
            f"[{lo:.2f}, {hi:.2f}]{lens_note}; conditional on the principal point "
            f"({pp[0]:.1f}, {pp[1]:.1f})"
            + (f"; {cal.method}" if cal.board is not None else "")
            + self._pattern_note()
        )

    def _pattern_note(self) -> str:
        """The pattern's source and its part of sigma."""
        pat = self.calibration.pattern
        if pat is None:
            return ""
        source = str(pat.source)
        if pat.shape.process:
            source += f" ({pat.shape.process})"
        share = 100 * self.calibration.std_pattern_px / self.focal_length_px
        return f"; pattern {source}: {share:.2f} % of f in sigma"

    def to_dict(self) -> dict:
        """A JSON-ready summary with the calibration's ``to_dict()``."""
        return {
            "image": self.image,
            "width_px": self.width_px,
            "height_px": self.height_px,
            "principal_point_px": list(self.principal_point_px),
            "alpha_deg": self.alpha_deg,
            "focal_length_px": self.focal_length_px,
            "std_px": self.std_px,
            "confidence": self.confidence,
            "ci_px": list(self.ci_px),
            "ci95_px": [float(v) for v in self.calibration.ci95_px],
            "calibration": self.calibration.to_dict(),
            "message": self.message,
        }


def calibrate_photo(
    path: str | Path,
    setup: PhotoSetup | None = None,
    *,
    alpha_deg: float,
    confidence: float = 0.95,
    target: Target | str = Target.GRID,
    board: tuple[int, int] | str | None = None,
    cell: tuple[float, float] | str | None = None,
    pattern: PatternOptions | None = None,
) -> PhotoCalibration:
    """Calibrate a photo of the stroke grid or of a checkerboard (principal point
    at the image centre, or as ``setup`` says); the photo is read once.

    Args:
        path (str | Path): the photo.
        setup (PhotoSetup | None): its distortion and principal point. Defaults
            to ``PhotoSetup()`` (a pinhole, the image centre).
        alpha_deg (float): angle between the families (degrees).
        confidence (float): interval level. Defaults to 0.95.
        target (Target | str): the stroke grid (default) or a checkerboard (then
            ``alpha_deg`` is not used: a board's rows and columns are at 90
            degrees; without ``board`` its size is found in the photo).
        board (tuple[int, int] | str | None): a checkerboard's inner corners
            (cols, rows): every corner is used (implies a checkerboard).
        cell (tuple[float, float] | str | None): the board's cell width and
            height (their ratio matters). Defaults to square.
        pattern (PatternOptions | None): the pattern as made: the reference
            square's readings (:meth:`PatternOptions.from_readings`), exact
            (:meth:`PatternOptions.exact`: a trusted target), or a process's
            default tolerance. Defaults to the print's default tolerance: a photo
            shows a print, whose shape is not the design's (unlike
            :func:`.pipeline.calibrate`, whose default is exact for renders).

    Returns:
        PhotoCalibration: the photo's size, the angle, the options and the
        :class:`~.result.Calibration`.

    Raises:
        InputError: an unreadable photo or camera file, or a camera file for
            another image size.
        FocalgridError: the calibration failed.
    """
    from .core import read_image

    setup = setup if setup is not None else PhotoSetup()
    img = read_image(path)
    h, w = img.shape[:2]
    target = Target(str(target).lower()) if board is None else Target.CHECKERBOARD
    angle = 90.0 if target is Target.CHECKERBOARD else float(alpha_deg)
    base = CalibrationOptions(
        angle_deg=angle,
        confidence=confidence,
        detection=DetectionOptions(target=target, board=board, cell=cell),
        pattern=pattern if pattern is not None else PatternOptions.process_default(),
    )
    options = photo_options(setup, base, image_size=(w, h))
    cal = calibrate(img, options)
    return PhotoCalibration(str(path), int(w), int(h), angle, cal, options)
