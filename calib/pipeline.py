"""Focal length with a confidence interval from one image of the pattern.

The pipeline (Kanatani & Maruyama's appendix, done with sub-pixel line fits), one
stage a module, each taking a small frozen options object and handing the next a
dataclass:

1. load the image (:mod:`.imageio`);
2. find the strokes and fit lines to them (:mod:`.detection`; checkerboards:
   :mod:`.checkerboard`) ->  :class:`~.detection.Detection`;
3. split the lines into the two concurrent families, rejecting the rest
   (:mod:`.families`, called by detection);
4. remove a given lens distortion, or estimate it from the lines' straightness
   (:mod:`.distortion`);
5. kappa (:mod:`.kappa`), N-vectors and V[n] (eq. 2), vanishing points by
   renormalization and V[m] (eq. 8), f by eq. 12 and V[f] by eq. 14, iterated on the
   tentative f; lines inconsistent with their family's vanishing point are dropped
   and the estimate repeated (:mod:`.solver`) -> :class:`~.solver.FocalSolution`;
6. sigma's parts and degrees of freedom (:mod:`.budget`) ->
   :class:`~.budget.UncertaintyBudget`;
7. the interval f +- t sigma -> :class:`Calibration`.

:class:`CalibrationOptions` holds every setting; :mod:`.photo` resolves a photo's
set-up (distortion, principal point, camera file) into it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from .camera import image_centre
from .core import (
    InputError,
    NotObservableError,
    PatternNotFoundError,
    load_image,
    quantile,
)
from .estimate import (
    ALPHA_STAR_DEG,
    MAX_RELATIVE_STD,
    CovarianceModel,
    FocalEstimate,
    FocalSolution,
    FocalSolver,
    KappaEstimate,
    KappaMethod,
    SolverOptions,
    UncertaintyBudget,
    estimate_kappa,
    family_variance_shares,
    observability_denominator,
    uncertainty_budget,
    vanishing_point_px,
)
from .grid import (
    Detection,
    RidgeLine,
    centroid_corrected,
    detect_grid_lines,
    perpendicular_vanishing_points,
    resplit_undistorted,
)

__all__ = [
    "MAX_RELATIVE_STD",
    "MIN_DENOMINATOR",
    "Calibration",
    "CalibrationOptions",
    "KappaMethod",
    "Target",
    "calibrate",
]

#: Below this value of |2 m3 m3' - (m3^2 + m3'^2) cos a| f is not observable.
MIN_DENOMINATOR = 1e-3


class Target(StrEnum):
    """What the image shows."""

    GRID = "grid"
    CHECKERBOARD = "checkerboard"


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
            distortion's focal length; 0 if none); std_px^2 = the sum of the
            three squares.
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
    distortion: object | None = field(default=None, repr=False)
    distortion_source: str = "none"
    std_lines_px: float = float("nan")
    std_distortion_px: float = 0.0
    std_camera_px: float = 0.0
    tilt_deg: float = float("nan")
    board: tuple[int, int] | None = None
    tracks: list = field(default_factory=list, repr=False)
    budget: UncertaintyBudget | None = field(default=None, repr=False, compare=False)
    vanishing: tuple | None = field(default=None, repr=False, compare=False)
    variance_factor: float = field(default=1.0, repr=False, compare=False)
    method: str = "vanishing points"
    board_fit: object | None = field(default=None, repr=False, compare=False)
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
            "renormalization_c": [float(c) for c in self.renormalization_c],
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


@dataclass(frozen=True)
class CalibrationOptions:
    """Every setting of :func:`calibrate`.

    f is always conditional on the principal point (given, or the image centre).

    Attributes:
        angle_deg (float): angle between the two families on the plate, both
            directions pointing away from the camera (degrees). Defaults to
            alpha* = 66.42182152.
        principal_point (tuple[float, float] | None): (cx, cy) pixels. Defaults to
            the image centre ((W - 1) / 2, (H - 1) / 2).
        target (Target): ``grid`` (the stroke pattern) or ``checkerboard``.
            Defaults to grid.
        confidence (float): level of ``ci_px``. Defaults to 0.95.
        kappa_method (KappaMethod): how kappa is estimated. Defaults to
            ``RENORMALIZATION`` (the residual kappa rescaled per family by the
            lines' scatter about their vanishing point, with a Student t
            interval; coverage-tested; the paper's half-width rule gives far too
            wide intervals on clean images).
        distortion (Distortion | None): known lens distortion with
            ``undistort_points(points_px (N, 2), focal_length_px, principal_point)
            -> (N, 2)`` (e.g. :class:`~.distortion.Distortion`), applied to the
            ridge points before line fitting. If it has no ``reference_focal_px``
            it is normalised by the tentative f and f solves f = F(f) (the
            variance scaled by 1 / (1 - F')^2). Defaults to none.
        estimate_distortion (DistortionModel | None): ``k1``, ``k1k2`` or
            ``division``: estimate radial distortion from the straightness of the
            detected lines (plumb-line, re-estimated after outlier lines are
            dropped); its uncertainty is propagated into the interval. Excludes
            ``distortion``. Defaults to None.
        board (tuple[int, int] | None): a checkerboard's inner corners (cols,
            rows), e.g. (9, 6): the corners are found with OpenCV and their rows
            and columns are the two families. Implies ``target=checkerboard``.
            Defaults to None (the board-size-free edge method).
        min_tilt_deg (float): refuse (NotObservableError) views whose plate is
            closer than this to fronto-parallel (degrees). Defaults to 0 (only
            the observability and sigma checks).
        distortion_required (bool): with ``estimate_distortion``, whether a
            plumb-line estimate the lines do not determine is an error (True) or
            the calibration goes on as a pinhole and says so in
            ``distortion_source`` (False). Defaults to True.
        covariance_model (CovarianceModel): V[n] model. Defaults to eq. 2.
        initial_focal_px (float | None): starting f (pixels). Defaults to
            max(W, H).
        sensor_width_mm (float | None): report ``focal_length_mm`` too.
        max_stroke_width_px (float): widest stroke looked for (pixels). Defaults
            to 10.
        centroid_correction (bool): move the strokes' ridge points from the
            midpoints of their images onto the images of their centre lines
            (:func:`.detection.centroid_corrected`; pattern without distortion
            only). Defaults to True.
        defocus_correction (bool): remove the ridge shift that defocus varying
            across the plate causes (:func:`.defocus.correct_detection`; pattern
            without distortion only; sharp images are left as they are).
            Defaults to True.
        camera_uncertainty (CameraUncertainty | None): the covariance of a
            previous calibration's f (the normaliser of a given ``distortion``),
            principal point and distortion coefficients
            (:class:`~.intrinsics_io.CameraUncertainty`, e.g. from ``focalgrid
            lens``): propagated into sigma (first order, central differences at
            half a standard deviation, the lines held fixed) and into the degrees
            of freedom (Welch-Satterthwaite with the file's ``dof``). Rows that do
            not apply are ignored: the distortion's when it is estimated from
            this image (held at its estimate) or absent, f's when the distortion
            has no ``reference_focal_px``. Defaults to None (taken as exact).
        cell (tuple[float, float] | str | None): with ``board``, the cells'
            width and height (e.g. mm; only the aspect matters), "W,H" or a pair.
            Defaults to None (square cells).
    """

    angle_deg: float = ALPHA_STAR_DEG
    principal_point: tuple[float, float] | None = None
    target: Target | str = Target.GRID
    confidence: float = 0.95
    kappa_method: KappaMethod | str = KappaMethod.RENORMALIZATION
    distortion: object | None = None
    estimate_distortion: object | None = None
    board: tuple[int, int] | str | None = None
    min_tilt_deg: float = 0.0
    distortion_required: bool = True
    covariance_model: CovarianceModel | str = CovarianceModel.PAPER
    initial_focal_px: float | None = None
    sensor_width_mm: float | None = None
    max_stroke_width_px: float = 10.0
    centroid_correction: bool = True
    defocus_correction: bool = True
    camera_uncertainty: object | None = None
    cell: tuple[float, float] | str | None = None

    def check(self, image_size: tuple[int, int]) -> CalibrationOptions:
        """The options validated and normalised for an image of ``image_size``:
        numbers as floats, the principal point resolved (the image centre if
        None), strings as enums, the board parsed (and the target then
        ``CHECKERBOARD``).

        Args:
            image_size (tuple[int, int]): (W, H) pixels.

        Returns:
            CalibrationOptions: a checked copy.

        Raises:
            InputError: a bad angle, confidence, principal point, enum value or
                board, or both a distortion and its estimate.
        """
        from .camera import DistortionModel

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
        try:
            target = Target(str(self.target).lower())
            kappa_method = KappaMethod(str(self.kappa_method).lower())
            covariance_model = CovarianceModel(str(self.covariance_model).lower())
            dmodel = (
                None
                if self.estimate_distortion is None
                else DistortionModel(str(self.estimate_distortion).lower())
            )
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        if dmodel is not None and self.distortion is not None:
            raise InputError("give a distortion or estimate it, not both")
        board = self.board
        if board is not None:
            from .checkerboard import parse_board

            board = parse_board(board)
            target = Target.CHECKERBOARD
        cell = self.cell
        if cell is not None:
            from .core import parse_pair

            cell = parse_pair(
                cell, float, f"cell size must be W,H (e.g. 25,20), got {cell!r}"
            )
            if not all(math.isfinite(v) and v > 0 for v in cell):
                raise InputError(f"cell size must be two positive numbers, got {cell}")
        return replace(
            self,
            cell=cell,
            angle_deg=angle_deg,
            confidence=confidence,
            principal_point=pp,
            target=target,
            kappa_method=kappa_method,
            covariance_model=covariance_model,
            estimate_distortion=dmodel,
            board=board,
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


def calibrate(
    image: str | os.PathLike | np.ndarray, options: CalibrationOptions | None = None
) -> Calibration:
    """Focal length and its confidence interval from one image of the pattern.

    f is always conditional on the principal point (given, or the image centre).

    Args:
        image (str | PathLike | ndarray): image file or array (grey, BGR or BGRA;
            8/16-bit or float).
        options (CalibrationOptions | None): the settings. Defaults to
            ``CalibrationOptions()``.

    Returns:
        Calibration: f, sigma, the interval and everything behind them.

    Raises:
        InputError: unreadable image or bad options.
        PatternNotFoundError: no pattern, one family, fewer than 3 lines in one.
        NotObservableError: vanishing points at infinity (f not observable), or
            the distortion estimate is not determined by the lines.
    """
    grey = load_image(image)
    H, W = grey.shape
    o = (options if options is not None else CalibrationOptions()).check((W, H))
    if o.board is not None:
        return _calibrate_board(grey, o)
    if o.target is Target.CHECKERBOARD and o.angle_deg == 90.0:
        # a real board: find its size, so that every corner is used
        from .checkerboard import find_board_size

        found = find_board_size(grey)
        if found is not None:
            return _calibrate_board(grey, replace(o, board=found), found=True)
        return replace(
            _calibrate_lines(grey, o),
            method="vanishing points of two families of edges (no corner grid "
            "found: the two-family estimate)",
        )
    return _calibrate_lines(grey, o)


def _calibrate_lines(grey: np.ndarray, o: CalibrationOptions) -> Calibration:
    """Steps 2-7 with two families of lines (the pattern, a checkerboard's edges
    or a board's corner rows and columns)."""
    H, W = grey.shape
    pp = o.principal_point
    # steps 2-3: the lines of both families
    det = _detect(grey, o)
    if o.defocus_correction and _pinhole_grid(o):
        from .grid import correct_detection

        det = correct_detection(grey, det)
    for k, lines in enumerate(det.families):
        if len(lines) < 3:
            raise PatternNotFoundError(
                f"family {k + 1} has only {len(lines)} usable line(s); at least 3 "
                "are needed"
            )
    alpha = math.radians(o.angle_deg)
    f0 = float(o.initial_focal_px) if o.initial_focal_px else float(max(W, H))
    if not (math.isfinite(f0) and f0 > 0):
        raise InputError(f"initial focal length must be positive, got {f0}")
    # step 4: the lens
    lens = _remove_distortion(det, o, f0)
    det, dmodel = lens.detection, lens.model
    # step 5: f and V[f], dropping outlying lines
    # (the weights of the line fits; RENORMALIZATION rescales afterwards)
    weights_method = (
        KappaMethod.RESIDUAL
        if o.kappa_method is KappaMethod.RENORMALIZATION
        else o.kappa_method
    )
    solver = FocalSolver(SolverOptions(alpha, weights_method, o.covariance_model))
    refit = None
    if dmodel is not None:

        def refit(fams, start):
            return _plumb_line(fams, pp, f0, dmodel, start)

    robust = solver.solve_robust(
        det.families, pp, f0, lens.distortion, refit_distortion=refit
    )
    sol, fams, distortion = robust.solution, robust.families, robust.distortion
    rejected = [det.rejected, *robust.rejected]
    if (
        o.centroid_correction
        and o.target is Target.GRID
        and o.board is None
        and distortion is None
    ):
        sol, fams = _centre_strokes(solver, sol, fams, pp)
    est = sol.estimate
    f_hat = float(est.focal_length_px)
    f_ref = _check_observable(est, alpha, o.angle_deg, f0, (W, H))
    tilt = _tilt_deg(est.vanishing[0].m, est.vanishing[1].m)
    # step 6: sigma's parts
    budget = uncertainty_budget(
        est,
        [len(f) for f in fams],
        alpha,
        sol.variance_factor,
        renormalize=o.kappa_method is KappaMethod.RENORMALIZATION,
        always_inflate=o.board is not None,
        f_ref=f_ref,
        focal_of=None
        if dmodel is None
        else (lambda d: solver.focal_px(fams, pp, f_hat, d)),
        distortion=distortion,
        camera_uncertainty=o.camera_uncertainty,
        focal_at=lambda pp_c, d: solver.focal_px(fams, pp_c, f_hat, d),
        principal_point=pp,
    )
    std = budget.std_px
    if tilt < float(o.min_tilt_deg):
        raise NotObservableError(
            f"weakly observable: the pattern is {tilt:.1f} degrees from "
            f"fronto-parallel (< {float(o.min_tilt_deg):g}); f = {f_hat:.1f} +- "
            f"{std:.1f} px would understate its error; incline it (ideally by "
            "beta* = 49.1 degrees)"
        )
    # step 7: the interval
    detected = np.array([ln.extent for f in det.families for ln in f]).reshape(-1, 2, 2)
    return replace(
        _result(o, sol, fams, rejected, distortion, lens.source, budget, tilt, (W, H)),
        detected_segments=detected,
        detected_family_sizes=(len(det.families[0]), len(det.families[1])),
    )


def _result(
    o: CalibrationOptions,
    sol: FocalSolution,
    fams: list[list[RidgeLine]],
    rejected: list[np.ndarray],
    distortion,
    source: str,
    budget: UncertaintyBudget,
    tilt: float,
    size: tuple[int, int],
) -> Calibration:
    """Step 7: the interval f_hat -+ t sigma and everything behind it."""
    pp = o.principal_point
    est = sol.estimate
    f_hat = float(est.focal_length_px)
    std = budget.std_px
    alpha = math.radians(o.angle_deg)
    z = quantile(o.confidence, budget.dof)
    kappa, kappa_all = _kappa_report(sol, o.kappa_method, budget, alpha)
    m1, m2 = est.vanishing[0].m, est.vanishing[1].m
    rej = [r for r in rejected if len(r)]
    return Calibration(
        focal_length_px=f_hat,
        std_px=std,
        ci_px=(f_hat - z * std, f_hat + z * std),
        confidence=o.confidence,
        kappa=kappa.kappa,
        kappa_method=kappa.method,
        epsilon_px=kappa.epsilon_px,
        kappa_estimates=kappa_all,
        n_lines=(len(fams[0]), len(fams[1])),
        vanishing_points_px=np.array(
            [vanishing_point_px(m, f_hat, pp) for m in (m1, m2)]
        ),
        principal_point_px=tuple(pp),
        angle_deg=o.angle_deg,
        iterations=int(est.iterations),
        image_size=size,
        target=o.target,
        segments=[np.array([ln.extent for ln in f]) for f in fams],
        rejected_segments=np.concatenate(rej) if rej else np.zeros((0, 2, 2)),
        renormalization_c=(float(est.vanishing[0].c), float(est.vanishing[1].c)),
        variance_inflation=budget.variance_inflation,
        dof=budget.dof,
        sensor_width_mm=None,
        distortion=distortion,
        distortion_source=source,
        std_lines_px=budget.std_lines_px,
        std_distortion_px=budget.std_distortion_px,
        std_camera_px=budget.std_camera_px,
        tilt_deg=tilt,
        board=o.board,
        # (only a distorted image's lines are curved: the overlay draws the
        # others as their segments)
        tracks=[] if distortion is None else [[_track(ln) for ln in f] for f in fams],
        budget=budget,
        vanishing=tuple(est.vanishing),
        variance_factor=float(sol.variance_factor),
    ).with_sensor_width(o.sensor_width_mm)


def _pinhole_grid(o: CalibrationOptions) -> bool:
    """The stroke grid seen through a lens without distortion."""
    return (
        o.target is Target.GRID
        and o.board is None
        and o.distortion is None
        and o.estimate_distortion is None
    )


def _detect(grey: np.ndarray, o: CalibrationOptions) -> Detection:
    """Steps 2-3 by the target: a board's corners, the strokes or the edges."""
    # distorted strokes are curved: centre every profile on the stroke itself
    curved = o.distortion is not None or o.estimate_distortion is not None
    if o.board is not None:
        from .checkerboard import detect_board_lines

        return detect_board_lines(grey, o.board)
    if o.target is Target.GRID:
        return detect_grid_lines(
            grey, max_stroke_width_px=o.max_stroke_width_px, recentre=curved
        )
    from .checkerboard import detect_checkerboard_lines

    return detect_checkerboard_lines(grey, recentre=curved)


@dataclass(frozen=True)
class _Lens:
    """Step 4's result: the detection (re-split if undistortion gained lines),
    the distortion (None: a pinhole), the model it is estimated with (None: given
    or none) and where it came from."""

    detection: Detection
    distortion: object | None
    model: object | None
    source: str


def _plumb_line(fams, pp, f0: float, model, start=None, *, quick: bool = False):
    """The plumb-line estimate from the lines' points (``start``: warm start, the
    previous estimate with the same normaliser f0; ``quick``: a coarse estimate
    from 2000 points, enough to re-split the lines)."""
    from .estimate import estimate_radial_distortion

    return estimate_radial_distortion(
        [ln.points for fam in fams for ln in fam],
        principal_point=pp,
        scale_px=f0,
        model=model,
        fixed=start,
        max_points=2000 if quick else 5000,
    )


def _remove_distortion(det: Detection, o: CalibrationOptions, f0: float) -> _Lens:
    """Step 4: the given distortion, or a plumb-line estimate (re-done once the
    lines the lens bent are re-split), or none."""
    pp = o.principal_point
    dmodel = o.estimate_distortion
    distortion = o.distortion
    source = "none"
    if dmodel is not None:
        try:
            distortion = _plumb_line(det.families, pp, f0, dmodel, quick=True)
        except NotObservableError as exc:
            if o.distortion_required:
                raise
            source = f"none: not estimated ({exc})"
            dmodel = None
    if distortion is not None:
        source = f"estimated ({dmodel})" if dmodel is not None else "given"
        # lines the straight-line split rejected because the lens bends them
        det2 = resplit_undistorted(
            det, lambda p: distortion.undistort_points(p, f0, pp)
        )
        if det2 is not None and all(len(f) >= 3 for f in det2.families):
            det = det2
        if dmodel is not None:
            try:
                distortion = _plumb_line(det.families, pp, f0, dmodel, distortion)
            except NotObservableError as exc:
                if o.distortion_required:
                    raise
                source = f"none: not estimated ({exc})"
                dmodel, distortion = None, None
    return _Lens(det, distortion, dmodel, source)


def _centre_strokes(
    solver: FocalSolver, sol: FocalSolution, fams: list[list[RidgeLine]], pp
) -> tuple[FocalSolution, list[list[RidgeLine]]]:
    """The ridge centroids are the midpoints of the strokes' images, not the
    images of their centre lines: move them (needs the plate's orientation, so
    after a first estimate), refit and estimate once more."""
    est = sol.estimate
    f_first = float(est.focal_length_px)
    if not (math.isfinite(f_first) and f_first > 0):
        return sol, fams
    vps = perpendicular_vanishing_points(
        est.vanishing[0].m, est.vanishing[1].m, f_first, pp
    )
    fams = [centroid_corrected(fam, v) for fam, v in zip(fams, vps, strict=True)]
    return solver.solve(fams, pp, f_first, None), fams


def _check_observable(
    est: FocalEstimate, alpha: float, angle_deg: float, f0: float, size
) -> float:
    """Refuse views where f is not observable (eq. 12's denominator near 0, no
    f_hat, or sigma > :data:`MAX_RELATIVE_STD` f); returns the f sigma is compared
    with (f_hat, or f0 if it is not finite)."""
    W, H = size
    f_hat = float(est.focal_length_px)
    m1, m2 = est.vanishing[0].m, est.vanishing[1].m
    denominator = float(observability_denominator(m1, m2, alpha))
    f_used = float(est.iterations and est.focal_length_px)
    f_ref = f_hat if math.isfinite(f_hat) else f0
    # angles of the vanishing points from the optical axis, at a sane f
    f_msg = f_ref if f_ref < 20 * max(W, H) else f0
    theta = []
    for m in (m1, m2):
        # pixel offset of the vanishing point (independent of f to first order)
        r = math.hypot(float(m[0]), float(m[1])) * (
            f_used if math.isfinite(f_used) else f0
        )
        r = r / max(abs(float(m[2])), 1e-300)
        theta.append(math.degrees(math.atan2(r, f_msg)))
    why = (
        "the vanishing points are at or near infinity "
        f"({theta[0]:.1f} and {theta[1]:.1f} degrees from the optical axis): the "
        "pattern is (nearly) parallel to the image plane; incline it "
        "(ideally by beta* = 49.1 degrees)"
    )
    if abs(denominator) < MIN_DENOMINATOR or not math.isfinite(f_hat):
        raise NotObservableError(
            f"f is not observable from this view: {why}, or the lines are "
            f"inconsistent with the angle {angle_deg:g} degrees"
        )
    std = float(est.std_px)
    if not math.isfinite(std) or std > MAX_RELATIVE_STD * f_ref:
        raise NotObservableError(
            f"f is not observable from this view (relative uncertainty "
            f"{std / f_ref:.0%}): {why}"
        )
    return f_ref


def _kappa_report(
    sol: FocalSolution,
    kappa_method: KappaMethod,
    budget: UncertaintyBudget,
    alpha: float,
) -> tuple[KappaEstimate, dict[str, float]]:
    """kappa as reported, and by every rule from the lines fitted (the
    undistorted fits, if any)."""
    kappa = sol.kappa
    all_lines = sol.lines[0] + sol.lines[1]
    # (the rule used was already applied to these lines by the last estimate)
    kappa_all = {
        m.value: kappa.kappa
        if m is kappa.method
        else estimate_kappa(all_lines, m).kappa
        for m in (KappaMethod.HALF_WIDTH, KappaMethod.RESIDUAL)
    }
    if kappa_method is KappaMethod.RENORMALIZATION:
        # the residual kappa times the families' noise levels, pooled by their
        # share of V[f]
        share = family_variance_shares(sol.estimate, alpha)
        inflation = list(budget.variance_inflation)
        level = float(np.dot(share, inflation)) if np.all(np.isfinite(share)) else 1.0
        kappa = KappaEstimate(
            kappa.kappa * level,
            kappa.epsilon_px * math.sqrt(level),
            kappa.density,
            KappaMethod.RENORMALIZATION,
        )
        kappa_all[KappaMethod.RENORMALIZATION.value] = kappa.kappa
    return kappa, kappa_all


def _track(line: RidgeLine, n: int = 40) -> np.ndarray:
    """A line's image points ordered along it, thinned to at most ``n``."""
    p = np.asarray(line.points, dtype=float)
    if len(p) == 0:
        return np.asarray(line.extent, dtype=float)
    p = p[np.argsort((p - line.midpoint) @ line.direction)]
    if len(p) > n:
        p = p[np.round(np.linspace(0, len(p) - 1, n)).astype(int)]
    return p


def _tilt_deg(m1: np.ndarray, m2: np.ndarray) -> float:
    """Angle (degrees) between the plate's normal (m1 x m2, the N-vectors of the
    two vanishing points defined with the final f) and the optical axis."""
    n = np.cross(np.asarray(m1, dtype=float), np.asarray(m2, dtype=float))
    nn = float(np.linalg.norm(n))
    if not nn > 0:
        return 0.0
    return math.degrees(math.acos(min(1.0, abs(float(n[2])) / nn)))


def _calibrate_board(
    grey: np.ndarray, o: CalibrationOptions, *, found: bool = False
) -> Calibration:
    """A board of known size (``found``: its size found in the image): every
    corner at once (:mod:`.checkerboard`), not two families of lines."""
    from .checkerboard import find_board_corners, fit_board

    H, W = grey.shape
    pp = o.principal_point
    corners = find_board_corners(grey, o.board)
    f0 = float(o.initial_focal_px) if o.initial_focal_px else float(max(W, H))
    cell = o.cell or (1.0, 1.0)
    fit = fit_board(
        corners,
        o.board,
        pp,
        distortion=o.distortion,
        estimate=o.estimate_distortion,
        cell=cell,
        f0=f0,
    )
    budget = _board_budget(corners, fit, o, cell)
    f_hat, std = fit.focal_length_px, budget.std_px
    if not (math.isfinite(std) and std < MAX_RELATIVE_STD * f_hat):
        raise NotObservableError(
            f"f is not observable from this view (relative uncertainty "
            f"{std / f_hat:.0%}): the board is (nearly) parallel to the image "
            "plane; incline it (ideally by beta* = 49.1 degrees)"
        )
    if fit.tilt_deg < float(o.min_tilt_deg):
        raise NotObservableError(
            f"weakly observable: the pattern is {fit.tilt_deg:.1f} degrees from "
            f"fronto-parallel (< {float(o.min_tilt_deg):g}); f = {f_hat:.1f} +- "
            f"{std:.1f} px would understate its error; incline it (ideally by "
            "beta* = 49.1 degrees)"
        )
    return _board_result(corners, fit, budget, o, (W, H), found).with_sensor_width(
        o.sensor_width_mm
    )


def _board_budget(corners, fit, o: CalibrationOptions, cell) -> UncertaintyBudget:
    """sigma of a board's f: the corners' part (the fit's), and a camera file's
    part with its degrees of freedom combined by Welch-Satterthwaite."""
    from .checkerboard import focal_only
    from .estimate import camera_variance

    f_hat, std, dof = fit.focal_length_px, fit.std_px, fit.dof
    std_lines = std
    std_cam = 0.0
    if o.camera_uncertainty is not None:

        def focal_at(pp_c, d):
            return focal_only(corners, o.board, pp_c, d, cell=cell, f0=f_hat)

        var_c = camera_variance(
            focal_at,
            o.camera_uncertainty,
            o.principal_point,
            fit.distortion,
            given=o.estimate_distortion is None,
        )
        std_cam = math.sqrt(var_c) if math.isfinite(var_c) else math.inf
        part = std**2
        std = math.sqrt(part + var_c)
        c_dof = float(getattr(o.camera_uncertainty, "dof", math.inf))
        if var_c > 0:
            den = part**2 / dof + var_c**2 / c_dof
            dof = std**4 / den if den > 0 else math.inf
    return UncertaintyBudget(
        std_px=std,
        std_lines_px=std_lines,
        std_distortion_px=0.0,
        std_camera_px=std_cam,
        dof=float(dof),
        variance_inflation=(1.0, 1.0),
    )


def _board_result(corners, fit, budget, o, size, found: bool) -> Calibration:
    """The :class:`Calibration` of a board's fit: its rows and columns as the two
    families of lines, for the report and the overlay."""
    from .checkerboard import vanishing_points_px

    cols, rows = o.board
    f_hat, std, dof = fit.focal_length_px, budget.std_px, budget.dof
    z = quantile(o.confidence, dof)
    g = corners.reshape(rows, cols, 2)
    lines = [[g[i] for i in range(rows)], [g[:, j] for j in range(cols)]]
    if o.distortion is not None:
        source = "given"
    elif o.estimate_distortion is not None:
        source = f"estimated ({o.estimate_distortion}, with f)"
    else:
        source = "none"
    var = fit.sigma_px**2
    kappa = KappaEstimate(var, fit.sigma_px * math.sqrt(2.0), 1.0, KappaMethod.RESIDUAL)
    return Calibration(
        focal_length_px=f_hat,
        std_px=std,
        ci_px=(f_hat - z * std, f_hat + z * std),
        confidence=o.confidence,
        kappa=kappa.kappa,
        kappa_method=kappa.method,
        epsilon_px=kappa.epsilon_px,
        kappa_estimates={KappaMethod.RESIDUAL.value: kappa.kappa},
        n_lines=(rows, cols),
        vanishing_points_px=vanishing_points_px(fit, o.principal_point),
        principal_point_px=tuple(o.principal_point),
        angle_deg=90.0,
        iterations=1,
        image_size=size,
        target=Target.CHECKERBOARD,
        segments=[np.array([[ln[0], ln[-1]] for ln in fam]) for fam in lines],
        rejected_segments=np.zeros((0, 2, 2)),
        dof=float(dof),
        distortion=fit.distortion,
        distortion_source=source,
        std_lines_px=budget.std_lines_px,
        std_camera_px=budget.std_camera_px,
        tilt_deg=fit.tilt_deg,
        board=o.board,
        tracks=[[np.asarray(ln) for ln in fam] for fam in lines],
        budget=budget,
        board_fit=fit,
        method=(
            f"every corner of the {cols}x{rows} board"
            + (" (size found in the image)" if found else "")
            + " (f, pose"
            + (", distortion" if o.estimate_distortion is not None else "")
            + f"; sigma {fit.which})"
        ),
    )
