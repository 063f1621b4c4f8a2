"""Focal length with a confidence interval from one image of the pattern.

The pipeline (Kanatani & Maruyama's appendix, done with sub-pixel line fits), one
stage a module, each taking a small frozen options object and handing the next a
dataclass:

1. load the image (:mod:`.core.imageio`); of a colour photo one plane, green by
   default (:mod:`.colour`);
2. find the strokes and fit lines to them (:mod:`.grid.detection`; checkerboards:
   :mod:`.checkerboard`) ->  :class:`~.grid.Detection`;
3. split the lines into the two concurrent families, rejecting the rest
   (:mod:`.grid.families`, called by detection);
4. remove a given lens distortion, or estimate it from the lines' straightness
   (:mod:`.estimate.plumbline`);
5. kappa (:mod:`.estimate.kappa`), N-vectors and V[n] (eq. 2), vanishing points by
   renormalization and V[m] (eq. 8), f by eq. 12 and V[f] by eq. 14, iterated on the
   tentative f; lines inconsistent with their family's vanishing point are dropped
   and the estimate repeated (:mod:`.estimate.solver`) ->
   :class:`~.estimate.FocalSolution`;
6. sigma's parts and degrees of freedom (:mod:`.estimate.budget`) ->
   :class:`~.estimate.UncertaintyBudget`;
7. the interval f +- t sigma -> :class:`~.result.Calibration`; of a colour photo
   the other planes measured on the lines found: f per channel and the lateral
   chromatic aberration (:func:`.colour.colour_report`).

:class:`~.options.CalibrationOptions` holds every setting, one options object per
stage; :mod:`.photo` resolves a photo's set-up (distortion, principal point, camera
file) into it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from .colour import ColourInput, ColourReport, colour_report, load_view, never_jpeg
from .core import (
    InputError,
    NotObservableError,
    PatternNotFoundError,
    quantile,
)
from .estimate import (
    MAX_RELATIVE_STD,
    FocalEstimate,
    FocalSolution,
    FocalSolver,
    KappaEstimate,
    KappaMethod,
    SolverOptions,
    UncertaintyBudget,
    add_independent_part,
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
    signed_weights,
)
from .options import CalibrationOptions, RidgeWeights, Target
from .result import Calibration, PatternReport

__all__ = ["MIN_DENOMINATOR", "calibrate"]

#: Below this value of |2 m3 m3' - (m3^2 + m3'^2) cos a| f is not observable.
MIN_DENOMINATOR = 1e-3


def calibrate(
    image: str | os.PathLike | np.ndarray, options: CalibrationOptions | None = None
) -> Calibration:
    """Focal length and its confidence interval from one image of the pattern.

    f is always conditional on the principal point (given, or the image centre).

    A colour image is calibrated on one plane, green unless
    ``options.image.channel`` says otherwise, and the other planes are measured
    on its lines (``Calibration.colour``); a grey image, and a colour one whose
    channels agree, exactly as always (:func:`.colour.load_view`).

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
    opts = options if options is not None else CalibrationOptions()
    grey, colour = load_view(image, opts.image)
    H, W = grey.shape
    o = opts.check((W, H))
    cal = _calibrate_view(grey, o, colour)
    if colour is not None and o.image.lateral_ca and cal.colour is None:
        cal = _planes_calibrated(colour, cal, o)
    return cal


def _calibrate_view(
    grey: np.ndarray, o: CalibrationOptions, colour: ColourInput | None
) -> Calibration:
    """Steps 2-7 on the grey image (or the colour photo's plane) by the target."""
    if o.detection.board is not None:
        return _calibrate_board(grey, o)
    if o.detection.target is Target.CHECKERBOARD and o.angle_deg == 90.0:
        # a real board: find its size, so that every corner is used
        from .checkerboard import find_board_size

        found = find_board_size(grey)
        if found is not None:
            return _calibrate_board(
                grey,
                replace(o, detection=replace(o.detection, board=found)),
                found=True,
            )
        return replace(
            _calibrate_lines(grey, o),
            method="vanishing points of two families of edges (no corner grid "
            "found: the two-family estimate)",
        )
    return _calibrate_lines(grey, o, colour)


def _pattern_angle(o: CalibrationOptions) -> PatternReport:
    """The printed angle between the families, and its standard deviation, from
    the pattern as made (:class:`.options.PatternOptions`): the design's angle
    itself when the print is taken to be the design."""
    checkerboard = o.detection.target is Target.CHECKERBOARD
    directions = o.pattern.directions(o.angle_deg, checkerboard)
    shape = o.pattern.shape
    angle = o.angle_deg
    if shape.mismatch != 0 or shape.skew_rad != 0:
        angle = math.degrees(shape.angle_rad(directions))
    std = math.degrees(shape.angle_std_rad(directions))
    return PatternReport(shape, o.angle_deg, angle, std, directions)


def _calibrate_lines(
    grey: np.ndarray, o: CalibrationOptions, colour: ColourInput | None = None
) -> Calibration:
    """Steps 2-7 with two families of lines (the pattern, a checkerboard's edges
    or a board's corner rows and columns); of a colour photo's plane, the other
    planes measured on the lines (the stroke grid)."""
    pattern = _pattern_angle(o)
    o = replace(o, angle_deg=pattern.angle_deg)
    H, W = grey.shape
    pp = o.principal_point
    # steps 2-3: the lines of both families
    fitted = _flat_fielded(grey, o, colour)
    signed = _signed_detection(o, colour)
    with signed_weights(signed):
        det = _detect(fitted, o)
    if o.detection.defocus_correction and _pinhole_grid(o):
        from .grid import correct_detection

        det = correct_detection(fitted, det, undo_sharpening=o.image.undo_sharpening)
    for k, lines in enumerate(det.families):
        if len(lines) < 3:
            raise PatternNotFoundError(
                f"family {k + 1} has only {len(lines)} usable line(s); at least 3 "
                "are needed"
            )
    alpha = math.radians(o.angle_deg)
    f0 = (
        float(o.focal.initial_focal_px)
        if o.focal.initial_focal_px
        else float(max(W, H))
    )
    if not (math.isfinite(f0) and f0 > 0):
        raise InputError(f"initial focal length must be positive, got {f0}")
    # step 4: the lens
    lens = _remove_distortion(det, o, f0)
    det, dmodel = lens.detection, lens.model
    # step 5: f and V[f], dropping outlying lines
    # (the weights of the line fits; RENORMALIZATION rescales afterwards)
    weights_method = (
        KappaMethod.RESIDUAL
        if o.focal.kappa_method is KappaMethod.RENORMALIZATION
        else o.focal.kappa_method
    )
    solver = FocalSolver(SolverOptions(alpha, weights_method, o.focal.covariance_model))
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
        o.detection.centroid_correction
        and o.detection.target is Target.GRID
        and o.detection.board is None
        and distortion is None
    ):
        sol, fams = _centre_strokes(solver, sol, fams, pp)
    est = sol.estimate
    f_hat = float(est.focal_length_px)
    f_ref = _check_observable(est, alpha, o.angle_deg, f0, (W, H))
    _check_given_distortion(o, f_hat, (W, H))
    tilt = _tilt_deg(est.vanishing[0].m, est.vanishing[1].m)
    # step 6: sigma's parts
    budget = uncertainty_budget(
        est,
        [len(f) for f in fams],
        alpha,
        sol.variance_factor,
        renormalize=o.focal.kappa_method is KappaMethod.RENORMALIZATION,
        always_inflate=o.detection.board is not None,
        f_ref=f_ref,
        focal_of=None
        if dmodel is None
        else (lambda d: solver.focal_px(fams, pp, f_hat, d)),
        distortion=distortion,
        camera_uncertainty=o.lens.camera_uncertainty,
        focal_at=lambda pp_c, d: solver.focal_px(fams, pp_c, f_hat, d),
        principal_point=pp,
        angle_std_rad=math.radians(pattern.angle_std_deg),
    )
    pattern = replace(pattern, focal_per_degree=math.radians(budget.focal_per_radian))
    std = budget.std_px
    _check_tilt(tilt, o.focal.min_tilt_deg, f_hat, std)
    # step 7: the interval
    detected = np.array([ln.extent for f in det.families for ln in f]).reshape(-1, 2, 2)
    cal = replace(
        _result(o, sol, fams, rejected, distortion, lens.source, budget, tilt, (W, H)),
        detected_segments=detected,
        detected_family_sizes=(len(det.families[0]), len(det.families[1])),
        std_pattern_px=budget.std_pattern_px,
        pattern=pattern,
        unsharp_mask=(det.refine or {}).get("unsharp_mask"),
    )
    return _measured_colour(cal, colour, grey, fams, det, o, signed)


def _measured_colour(
    cal, colour, grey, fams, det, o: CalibrationOptions, signed: bool = False
):
    """A colour photo of the stroke grid: the other planes measured on the lines
    f came from (:func:`.colour.colour_report`); else ``cal`` as it is."""
    if (
        colour is None
        or not o.image.lateral_ca
        or o.detection.target is not Target.GRID
    ):
        return cal
    report = colour_report(
        colour,
        grey,
        fams,
        float(cal.focal_length_px),
        float(cal.std_px),
        o.principal_point,
        half_window_px=int((det.refine or {}).get("half_window_px", 6)),
    )
    report = replace(report, ridge_weights="signed" if signed else "clipped")
    return _with_colour(cal, report, o)


def _flat_fielded(
    grey: np.ndarray, o: CalibrationOptions, colour: ColourInput | None
) -> np.ndarray:
    """The plane the lines are found on: a colour photo's of the stroke grid
    divided by its illumination with ``ImageOptions.flat_field``
    (:func:`.grid.flat_field`); a grey image, ``channel="luma"`` (the
    grey as always) or any other target as it is (the same array)."""
    if (
        colour is None
        or colour.channel == "luma"
        or not o.image.flat_field
        or o.detection.target is not Target.GRID
        or o.detection.board is not None
    ):
        return grey
    from .grid import flat_field

    return flat_field(grey, o.detection.max_stroke_width_px)


def _signed_detection(o: CalibrationOptions, colour: ColourInput | None) -> bool:
    """Whether the detection takes signed ridge weights
    (:func:`.grid.signed_weights`), on the stroke grid: when asked for, or by
    default (``auto``) on a colour photo's plane that was never a JPEG
    (:func:`.colour.never_jpeg`)."""
    if o.detection.target is not Target.GRID:
        return False
    if o.image.ridge_weights is RidgeWeights.AUTO:
        return colour is not None and colour.channel != "luma" and never_jpeg(colour)
    return o.image.ridge_weights is RidgeWeights.SIGNED


def _with_colour(cal: Calibration, report: ColourReport, o: CalibrationOptions):
    """The calibration with its colour report; green corrected by the report's
    larger-CA rule (:func:`.colour.colour_report`) when it made one, its σ with
    a JPEG's chroma allowance (:func:`.colour.chroma_allowance`) and a
    sharpened demosaic's sites allowance (:func:`.colour.sites_allowance`)
    when there are any."""
    if not (report.correction or report.chroma_std or report.sites_std):
        return replace(cal, colour=report)
    f = report.focal_length_px_by_channel[report.channel]
    std = report.std_px_by_channel[report.channel]
    z = quantile(o.confidence, cal.dof)
    return replace(
        cal,
        focal_length_px=f,
        std_px=std,
        ci_px=(f - z * std, f + z * std),
        colour=report,
    )


def _planes_calibrated(colour: ColourInput, cal: Calibration, o: CalibrationOptions):
    """A checkerboard's colour photo: every other plane calibrated on its own with
    the same options (a board's corners or edges are not strokes to measure on
    the lines found), f per channel from each, the CA as their ratio to
    green's."""
    from .colour import plane_report

    fits = {}
    for c, plane in colour.other_planes():
        try:
            fits[c] = _calibrate_view(plane, o, None)
        except (PatternNotFoundError, NotObservableError):
            fits[c] = None
    return replace(cal, colour=plane_report(colour, cal, fits, o.principal_point))


def _check_given_distortion(
    o: CalibrationOptions, focal_px: float, size: tuple[int, int]
) -> None:
    """A given distortion normalised by the focal length being estimated (no
    ``@F``) is checked once f is solved: it must not fold over inside the image
    (:meth:`~.camera.Distortion.check_plausible`; with ``@F`` or a camera file
    :meth:`.options.LensOptions.check` did it already)."""
    d = o.lens.distortion
    if (
        hasattr(d, "check_plausible")
        and getattr(d, "reference_focal_px", None) is None
        and math.isfinite(focal_px)
    ):
        d.check_plausible(
            *size,
            o.principal_point,
            focal_px,
            what=f"the lens distortion at the solved f = {focal_px:.1f} px",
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
    kappa, kappa_all = _kappa_report(sol, o.focal.kappa_method, budget, alpha)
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
        target=o.detection.target,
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
        board=o.detection.board,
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
        o.detection.target is Target.GRID
        and o.detection.board is None
        and o.lens.distortion is None
        and o.lens.estimate is None
    )


def _detect(grey: np.ndarray, o: CalibrationOptions) -> Detection:
    """Steps 2-3 by the target: a board's corners, the strokes or the edges."""
    # distorted strokes are curved: centre every profile on the stroke itself
    curved = o.lens.distortion is not None or o.lens.estimate is not None
    if o.detection.board is not None:
        from .checkerboard import detect_board_lines

        return detect_board_lines(grey, o.detection.board)
    if o.detection.target is Target.GRID:
        return detect_grid_lines(
            grey, max_stroke_width_px=o.detection.max_stroke_width_px, recentre=curved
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
    dmodel = o.lens.estimate
    distortion = o.lens.distortion
    source = "none"
    if dmodel is not None:
        try:
            distortion = _plumb_line(det.families, pp, f0, dmodel, quick=True)
        except NotObservableError as exc:
            if o.lens.required:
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
                if o.lens.required:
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


def _check_tilt(tilt_deg: float, min_tilt_deg: float, f_hat: float, std: float):
    """Refuse a view closer than ``min_tilt_deg`` to fronto-parallel: its f and
    sigma would understate the error the principal point and the distortion
    model leave.

    Raises:
        NotObservableError: the plate is tilted by less than ``min_tilt_deg``.
    """
    if tilt_deg < float(min_tilt_deg):
        raise NotObservableError(
            f"weakly observable: the pattern is {tilt_deg:.1f} degrees from "
            f"fronto-parallel (< {float(min_tilt_deg):g}); f = {f_hat:.1f} +- "
            f"{std:.1f} px would understate its error; incline it (ideally by "
            "beta* = 49.1 degrees)"
        )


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
    corners = find_board_corners(grey, o.detection.board)
    f0 = (
        float(o.focal.initial_focal_px)
        if o.focal.initial_focal_px
        else float(max(W, H))
    )
    cell, pattern, sign = _board_cell(corners, o)
    fit = fit_board(
        corners,
        o.detection.board,
        pp,
        distortion=o.lens.distortion,
        estimate=o.lens.estimate,
        cell=cell,
        f0=f0,
    )
    _check_given_distortion(o, float(fit.focal_length_px), (W, H))
    pattern = _board_pattern_gradient(corners, fit, o, pattern, sign)
    budget = _board_budget(corners, fit, o, cell, pattern)
    f_hat, std = fit.focal_length_px, budget.std_px
    if not (math.isfinite(std) and std < MAX_RELATIVE_STD * f_hat):
        raise NotObservableError(
            f"f is not observable from this view (relative uncertainty "
            f"{std / f_hat:.0%}): the board is (nearly) parallel to the image "
            "plane; incline it (ideally by beta* = 49.1 degrees)"
        )
    _check_tilt(fit.tilt_deg, o.focal.min_tilt_deg, f_hat, std)
    return replace(
        _board_result(corners, fit, budget, o, (W, H), found),
        std_pattern_px=budget.std_pattern_px,
        pattern=pattern,
    ).with_sensor_width(o.sensor_width_mm)


#: The steps of the central differences of a board's f in the printed cell's
#: mismatch and skew (radians): well inside the linear range (f moves by about
#: 0.2 % per 0.1 %), well above the fit's convergence.
_CELL_STEPS = (1e-3, 1e-3)


def _board_nominal_cell(o: CalibrationOptions) -> tuple[float, float]:
    """The nominal cell (width, height): the readings' nominal rectangle over the
    board's cells, else ``--cell``, else square.

    Raises:
        InputError: readings with ``cell`` too, or of a square board (its two
            axes cannot be told apart in the image).
    """
    shape = o.pattern.shape
    cols, rows = o.detection.board
    if shape.readings is None:
        return tuple(o.detection.cell or (1.0, 1.0))
    if o.detection.cell is not None:
        raise InputError(
            "give the cells' shape by --cell or by --as-built readings, not both"
        )
    if cols == rows:
        raise InputError(
            f"a {cols}x{rows} board's rows and columns cannot be told apart in the "
            "image, so readings along them cannot be assigned: use a board with "
            "different counts (e.g. 9x6)"
        )
    nx, ny = shape.readings.nominal_mm
    return (nx / (cols - 1), ny / (rows - 1))


def _board_cell(corners, o: CalibrationOptions):
    """The printed cell for the board's fit (a (w, h) pair, or a 2x2 matrix when
    the print is not the design), the pattern report, and the sign of the skew
    in the corners' index frame (-1: the frame mirrors the board's x, y)."""
    from .checkerboard import index_frame_mirrored
    from .pattern import angle_from_metric, cell_matrix

    shape = o.pattern.shape
    nominal = _board_nominal_cell(o)
    mirrored = index_frame_mirrored(corners, o.detection.board)
    sign = -1.0 if mirrored else 1.0
    cell = nominal
    if shape.mismatch != 0 or shape.skew_rad != 0:
        cell = cell_matrix(shape.mismatch, sign * shape.skew_rad, nominal)
    edges = (0.0, 90.0)
    pattern = PatternReport(
        shape,
        90.0,
        math.degrees(angle_from_metric(shape.metric, edges)),
        math.degrees(shape.angle_std_rad(edges)),
        edges,
        mirrored=mirrored,
    )
    return cell, pattern, sign


def _board_pattern_gradient(corners, fit, o, pattern: PatternReport, sign: float):
    """The report with df/d(mismatch, skew) by central differences of the
    board's fit in the printed cell (the lines' part held fixed); unchanged for
    an exact pattern."""
    from .checkerboard import focal_only
    from .pattern import cell_matrix

    shape = pattern.shape
    if not np.any(np.asarray(shape.cov)):
        return pattern
    nominal = _board_nominal_cell(o)
    x0 = np.array([shape.mismatch, sign * shape.skew_rad])
    grad = []
    for k, h in enumerate(_CELL_STEPS):
        e = np.zeros(2)
        e[k] = h
        fs = [
            focal_only(
                corners,
                o.detection.board,
                o.principal_point,
                fit.distortion,
                cell=cell_matrix(*(x0 + t * e), nominal),
                f0=fit.focal_length_px,
            )
            for t in (1.0, -1.0)
        ]
        grad.append((fs[0] - fs[1]) / (2 * h))
    return replace(pattern, gradient_px=(float(grad[0]), float(sign * grad[1])))


def _board_budget(
    corners, fit, o: CalibrationOptions, cell, pattern: PatternReport
) -> UncertaintyBudget:
    """sigma of a board's f: the corners' part (the fit's), a camera file's part
    with its degrees of freedom combined by Welch-Satterthwaite, and the printed
    cell's part (infinite degrees of freedom)."""
    from .checkerboard import focal_only
    from .estimate import camera_variance

    f_hat, std, dof = fit.focal_length_px, fit.std_px, fit.dof
    std_lines = std
    std_cam = 0.0
    if o.lens.camera_uncertainty is not None:

        def focal_at(pp_c, d):
            return focal_only(corners, o.detection.board, pp_c, d, cell=cell, f0=f_hat)

        var_c = camera_variance(
            focal_at,
            o.lens.camera_uncertainty,
            o.principal_point,
            fit.distortion,
            given=o.lens.estimate is None,
        )
        std_cam = math.sqrt(var_c) if math.isfinite(var_c) else math.inf
        part = std**2
        std = math.sqrt(part + var_c)
        c_dof = float(getattr(o.lens.camera_uncertainty, "dof", math.inf))
        if var_c > 0:
            den = part**2 / dof + var_c**2 / c_dof
            dof = std**4 / den if den > 0 else math.inf
    std_pat = 0.0
    if pattern.gradient_px is not None:
        g = np.asarray(pattern.gradient_px)
        std_pat = math.sqrt(max(float(g @ np.asarray(pattern.shape.cov) @ g), 0.0))
        std, dof = add_independent_part(std, dof, std_pat)
    return UncertaintyBudget(
        std_px=std,
        std_lines_px=std_lines,
        std_distortion_px=0.0,
        std_camera_px=std_cam,
        dof=float(dof),
        variance_inflation=(1.0, 1.0),
        std_pattern_px=std_pat,
    )


def _board_result(corners, fit, budget, o, size, found: bool) -> Calibration:
    """The :class:`Calibration` of a board's fit: its rows and columns as the two
    families of lines, for the report and the overlay."""
    from .checkerboard import vanishing_points_px

    cols, rows = o.detection.board
    f_hat, std, dof = fit.focal_length_px, budget.std_px, budget.dof
    z = quantile(o.confidence, dof)
    g = corners.reshape(rows, cols, 2)
    lines = [[g[i] for i in range(rows)], [g[:, j] for j in range(cols)]]
    if o.lens.distortion is not None:
        source = "given"
    elif o.lens.estimate is not None:
        source = f"estimated ({o.lens.estimate}, with f)"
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
        board=o.detection.board,
        tracks=[[np.asarray(ln) for ln in fam] for fam in lines],
        budget=budget,
        board_fit=fit,
        method=(
            f"every corner of the {cols}x{rows} board"
            + (" (size found in the image)" if found else "")
            + " (f, pose"
            + (", distortion" if o.lens.estimate is not None else "")
            + f"; sigma {fit.which})"
        ),
    )
