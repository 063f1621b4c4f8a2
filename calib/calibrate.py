"""Focal length with a confidence interval from one image of the pattern.

The pipeline (Kanatani & Maruyama's appendix, done with sub-pixel line fits):

1. load the image (:mod:`.imageio`);
2. find the strokes and fit lines to them (:mod:`.lines`; checkerboards:
   :mod:`.checkerboard`);
3. split the lines into the two concurrent families, rejecting the rest
   (:mod:`.families`);
4. kappa (:mod:`.kappa`), N-vectors and V[n] (eq. 2), vanishing points by
   renormalization and V[m] (eq. 8), f by eq. 12 and V[f] by eq. 14, iterated on the
   tentative f (:mod:`.focal`); lines inconsistent with their family's vanishing
   point are dropped and the estimate repeated;
5. the interval f +- z sigma.
"""

from __future__ import annotations

import math
import os
import sys
import types
from dataclasses import dataclass, field, replace
from enum import StrEnum
from statistics import NormalDist

import numpy as np

from .camera import image_centre
from .errors import InputError, NotObservableError, PatternNotFoundError
from .focal import (
    FocalEstimate,
    LineSet,
    estimate_focal,
    family_variance_shares,
    focal_variance,
    observability_denominator,
    renormalized_std,
)
from .imageio import load_image
from .kappa import KappaEstimate, KappaMethod, estimate_kappa
from .lines import RidgeLine
from .nvector import CovarianceModel, segment_nvectors
from .theory import ALPHA_STAR_DEG
from .vanishing import vanishing_point_px

#: The largest sigma_f / f for which an answer is still given.
MAX_RELATIVE_STD = 0.1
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
        tracks (list of two lists of ndarray (k, 2)): per used line, its image
            points thinned to <= 40 (pixels; curved where the lens distorts), for
            the overlay.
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

    @property
    def ci95_px(self) -> tuple[float, float]:
        """The 95 % interval f_hat -+ t_0.975(dof) sigma (1.96 sigma for
        dof = inf)."""
        z = _quantile(0.95, self.dof)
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
        from dataclasses import replace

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
        out["conditional_on_principal_point"] = True
        if self.sensor_width_mm is not None:
            out["sensor_width_mm"] = float(self.sensor_width_mm)
            out["focal_length_mm"] = float(self.focal_length_mm)
        return out


def _quantile(confidence: float, dof: float) -> float:
    """Two-sided quantile: Student's t with ``dof`` degrees of freedom (normal
    for dof = inf)."""
    p = 0.5 + confidence / 2
    if not math.isfinite(dof):
        return NormalDist().inv_cdf(p)
    from scipy.stats import t

    return float(t.ppf(p, max(dof, 1.0)))


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class _Detection:
    families: tuple[list[RidgeLine], list[RidgeLine]]
    rejected: np.ndarray
    # what a second split on undistorted coarse lines needs (edge methods only)
    coarse: np.ndarray | None = None
    split: object | None = None
    refine: dict | None = None


def _check_params(angle_deg, confidence, principal_point, size):
    try:
        angle_deg = float(angle_deg)
    except (TypeError, ValueError) as exc:
        raise InputError(f"the angle must be a number, got {angle_deg!r}") from exc
    if not (0.0 < angle_deg < 180.0) or not math.isfinite(angle_deg):
        raise InputError(
            f"the angle between the families must be in (0, 180) degrees, got "
            f"{angle_deg:g}"
        )
    try:
        confidence = float(confidence)
    except (TypeError, ValueError) as exc:
        raise InputError(f"confidence must be a number, got {confidence!r}") from exc
    if not (0.0 < confidence < 1.0):
        raise InputError(f"confidence must be in (0, 1), got {confidence:g}")
    if principal_point is None:
        pp = image_centre(*size)
    else:
        try:
            pp = tuple(float(v) for v in principal_point)
        except (TypeError, ValueError) as exc:
            raise InputError(
                f"principal point must be two numbers, got {principal_point!r}"
            ) from exc
        if len(pp) != 2 or not all(math.isfinite(v) for v in pp):
            raise InputError(f"principal point must be two numbers, got {pp}")
    return angle_deg, confidence, pp


def detect_grid_lines(
    grey: np.ndarray,
    *,
    max_stroke_width_px: float = 10.0,
    min_length_px: float | None = None,
    min_lines: int = 3,
    recentre: bool = False,
) -> _Detection:
    """Steps 2-3 for the stroke grid: fitted lines of both families and rejects.

    ``recentre``: see :func:`.lines.refine_lines` (for distorted, curved strokes).
    """
    from . import lines as ln

    def coarse_response(small, scale):
        return ln.stroke_response(
            small, max_stroke_width_px=max(3.0, max_stroke_width_px * scale)
        )

    return detect_lines(
        grey,
        coarse_response=coarse_response,
        # the strokes are the grey image's minima: sampled from it directly
        # (profiles negated) rather than from a whole inverted copy, 1 - grey
        fine_response=grey,
        fine_response_small=lambda small: small,
        fine_dark=True,
        max_half_window_px=max_stroke_width_px,
        min_length_px=min_length_px,
        min_lines=min_lines,
        recentre=recentre,
    )


def detect_lines(
    grey: np.ndarray,
    *,
    coarse_response,
    fine_response: np.ndarray,
    fine_response_small=None,
    fine_dark: bool = False,
    max_half_window_px: float = 10.0,
    min_length_px: float | None = None,
    min_lines: int = 3,
    what: str = "straight strokes",
    crossing_margin_px: float = 0.0,
    recentre: bool = False,
) -> _Detection:
    """Detect, split and refine lines given a ridge-like response.

    Args:
        grey (ndarray (H, W) float32): the image.
        coarse_response (callable): (reduced image, scale) -> ridge response.
        fine_response (ndarray (H, W) float32): full-resolution response whose
            profile centroids are the ridge points (dark "ink" for strokes).
        fine_response_small (callable | None): reduced image -> the same response,
            for a first, cheap centring pass on large frames.
        fine_dark (bool): the ridges are the fine response's minima, not its
            maxima (e.g. the grey image itself for dark strokes). Defaults to
            False.
        max_half_window_px (float): cap of the profile half-length.
        min_length_px (float | None): shortest line. Defaults to 4 % of the frame.
        min_lines (int): fewest lines per family.
        what (str): what the lines are, for the error message.
        crossing_margin_px (float): widen the masks around crossings by this.
        recentre (bool): re-sample each profile centred on its first centroid in
            the last pass (:func:`.lines.refine_lines`; for curved strokes).
    """
    import cv2

    from . import families as fam_mod
    from . import lines as ln

    H, W = grey.shape
    if min_length_px is None:
        min_length_px = max(30.0, 0.04 * min(W, H))
    # detection on a reduced copy; sub-pixel fitting on the full image
    scale = 0.5 if max(W, H) > 1000 else 1.0
    small = grey
    if scale != 1.0:
        small = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    resp = coarse_response(small, scale)
    thr = ln.stroke_threshold(resp)
    coarse = ln.coarse_lines(
        resp, thr, min_length_px=min_length_px, work_scale=1.0, response_scale=scale
    )
    if len(coarse) == 0:
        raise PatternNotFoundError(f"no {what} found in the image")
    split = fam_mod.split_families(coarse, image_size=(W, H), min_lines=min_lines)
    width0 = _stroke_width_guess(
        fine_response, coarse[split.families[0]], dark=fine_dark
    )
    half = int(min(max(3, math.ceil(width0 / 2 + 3)), max_half_window_px))
    used = np.concatenate(split.families)
    start = coarse[used]
    passes = 2
    if scale != 1.0 and fine_response_small is not None:
        # centre the lines on the reduced image first (cheap), then one full pass
        pre = ln.refine_lines(
            fine_response_small(small),
            (start + 0.5) * scale - 0.5,
            half_window_px=max(3, math.ceil(width0 * scale / 2 + 2)),
            crossing_lines=(coarse + 0.5) * scale - 0.5,
            stroke_width_px=(width0 + crossing_margin_px) * scale,
            passes=1,
            step_px=4.0,
            dark=fine_dark,
        )
        start = np.array(
            [
                start[k] if p is None else (p.extent + 0.5) / scale - 0.5
                for k, p in enumerate(pre)
            ]
        )
        passes = 1
    fitted = ln.refine_lines(
        fine_response,
        start,
        half_window_px=half,
        crossing_lines=coarse,
        stroke_width_px=width0 + crossing_margin_px,
        passes=passes,
        recentre=recentre,
        dark=fine_dark,
    )
    by_index = dict(zip(used.tolist(), fitted, strict=True))
    fams = []
    rejected = [coarse[i] for i in split.rejected]
    for idx in split.families:
        lines = [by_index[i] for i in idx if by_index[i] is not None]
        rejected += [coarse[i] for i in idx if by_index[i] is None]
        if lines:
            width = float(np.median([x.width_px for x in lines]))
            keep = ln.drop_duplicates(lines, distance_px=max(2.0, 0.75 * width))
            lines = [lines[k] for k in keep]
        fams.append(lines)
    refine_kw = {
        "response": fine_response,
        "dark": fine_dark,
        "half_window_px": half,
        "stroke_width_px": width0 + crossing_margin_px,
        "min_lines": min_lines,
        "image_size": (W, H),
    }
    return _Detection(
        (fams[0], fams[1]),
        np.array(rejected).reshape(-1, 2, 2),
        coarse=coarse,
        split=split,
        refine=refine_kw,
    )


def _resplit_undistorted(det: _Detection, undistort) -> _Detection | None:
    """Coarse lines the first split rejected because the lens bends them: split the
    *undistorted* coarse segments again and refine the newly accepted ones (in the
    image, profiles re-centred on the curved strokes). None if nothing is gained.

    Args:
        det (_Detection): the first detection (with its coarse lines).
        undistort (callable): (N, 2) image points -> (N, 2) undistorted points.
    """
    from . import families as fam_mod
    from . import lines as ln

    if det.coarse is None or det.split is None or len(det.split.rejected) == 0:
        return None
    coarse = det.coarse
    und = undistort(coarse.reshape(-1, 2)).reshape(-1, 2, 2)
    ok = np.all(np.isfinite(und), axis=(1, 2))
    idx = np.flatnonzero(ok)
    try:
        split2 = fam_mod.split_families(
            und[idx],
            image_size=det.refine["image_size"],
            min_lines=det.refine["min_lines"],
        )
    except PatternNotFoundError:
        return None
    old = [set(np.asarray(f).tolist()) for f in det.split.families]
    new_fams = [set(idx[np.asarray(f)].tolist()) for f in split2.families]
    # match the new families to the old ones by overlap
    same = len(old[0] & new_fams[0]) + len(old[1] & new_fams[1])
    swap = len(old[0] & new_fams[1]) + len(old[1] & new_fams[0])
    if swap > same:
        new_fams = new_fams[::-1]
    used = old[0] | old[1]
    added = [sorted(nf - used) for nf in new_fams]
    if not any(added):
        return None
    todo = np.array(added[0] + added[1], dtype=int)
    fitted = ln.refine_lines(
        det.refine["response"],
        coarse[todo],
        dark=det.refine["dark"],
        half_window_px=det.refine["half_window_px"],
        crossing_lines=coarse,
        stroke_width_px=det.refine["stroke_width_px"],
        passes=2,
        recentre=True,
    )
    fams = [list(det.families[0]), list(det.families[1])]
    gained = False
    for k, line in enumerate(fitted):
        fam = 0 if k < len(added[0]) else 1
        if line is not None:
            fams[fam].append(line)
            gained = True
    if not gained:
        return None
    for k in range(2):
        width = float(np.median([x.width_px for x in fams[k]]))
        keep = ln.drop_duplicates(fams[k], distance_px=max(2.0, 0.75 * width))
        fams[k] = [fams[k][j] for j in keep]
    accepted = set(todo.tolist()) | used
    rejected = np.array(
        [coarse[i] for i in range(len(coarse)) if i not in accepted]
    ).reshape(-1, 2, 2)
    return replace(det, families=(fams[0], fams[1]), rejected=rejected)


def _stroke_width_guess(ink, segs, *, dark: bool = False) -> float:
    """Median equivalent width (area / peak) of profiles across a few lines
    (of the ridges of ``ink``, or of its troughs if ``dark``)."""
    import cv2

    h = 10
    offs = np.arange(-h, h + 1, dtype=np.float32)
    xs, ys = [], []
    for a, b in segs[:8]:
        t = (b - a) / (np.linalg.norm(b - a) + 1e-12)
        nu = np.array([-t[1], t[0]])
        s = np.linspace(0.2, 0.8, 25)
        base = a + s[:, None] * (b - a)
        xy = base[:, None, :] + offs[None, :, None] * nu
        xs.append(xy[..., 0])
        ys.append(xy[..., 1])
    prof = cv2.remap(
        ink,
        np.concatenate(xs).astype(np.float32),
        np.concatenate(ys).astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    if dark:
        prof = -prof
    lvl = np.minimum(prof[:, :3].mean(axis=1), prof[:, -3:].mean(axis=1))
    prof = np.clip(prof - lvl[:, None], 0, None)
    pk = prof.max(axis=1)
    good = pk > 0.5 * np.median(pk) + 1e-6
    if not good.any():
        return 4.0
    w = np.sum(prof[good], axis=1) / pk[good]
    return float(np.clip(np.median(w), 1.5, 20.0))


def calibrate(
    image: str | os.PathLike | np.ndarray,
    *,
    angle_deg: float = ALPHA_STAR_DEG,
    principal_point: tuple[float, float] | None = None,
    target: Target | str = Target.GRID,
    confidence: float = 0.95,
    kappa_method: KappaMethod | str = KappaMethod.RENORMALIZATION,
    distortion=None,
    estimate_distortion: str | None = None,
    board: tuple[int, int] | None = None,
    min_tilt_deg: float = 0.0,
    distortion_required: bool = True,
    covariance_model: CovarianceModel | str = CovarianceModel.PAPER,
    initial_focal_px: float | None = None,
    sensor_width_mm: float | None = None,
    max_stroke_width_px: float = 10.0,
    centroid_correction: bool = True,
    camera_uncertainty=None,
) -> Calibration:
    """Focal length and its confidence interval from one image of the pattern.

    f is always conditional on the principal point (given, or the image centre).

    Args:
        image (str | PathLike | ndarray): image file or array (grey, BGR or BGRA;
            8/16-bit or float).
        angle_deg (float): angle between the two families on the plate, both
            directions pointing away from the camera. Defaults to alpha* =
            66.42182152.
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
        distortion (object | None): known lens distortion with
            ``undistort_points(points_px (N, 2), focal_length_px, principal_point)
            -> (N, 2)`` (e.g. :class:`~.distortion.Distortion`), applied to the
            ridge points before line fitting. If it has no ``reference_focal_px``
            it is normalised by the tentative f and f solves f = F(f) (the
            variance scaled by 1 / (1 - F')^2). Defaults to none.
        estimate_distortion (DistortionModel | str | None): ``"k1"`` or
            ``"k1k2"``: estimate radial distortion from the straightness of the
            detected lines (plumb-line, re-estimated after outlier lines are
            dropped); its uncertainty is propagated into the interval. Excludes
            ``distortion``. Defaults to None.
        board (tuple[int, int] | None): a checkerboard's inner corners (cols,
            rows), e.g. (9, 6): the corners are found with OpenCV and their rows and
            columns are the two families. Implies ``target="checkerboard"``.
            Defaults to None (the board-size-free edge method).
        min_tilt_deg (float): refuse (NotObservableError) views whose plate is
            closer than this to fronto-parallel. Defaults to 0 (only the
            observability and sigma checks).
        distortion_required (bool): with ``estimate_distortion``, whether a
            plumb-line estimate the lines do not determine is an error (True) or
            the calibration goes on as a pinhole and says so in
            ``distortion_source`` (False). Defaults to True.
        covariance_model (CovarianceModel): V[n] model. Defaults to eq. 2.
        initial_focal_px (float | None): starting f. Defaults to max(W, H).
        sensor_width_mm (float | None): report ``focal_length_mm`` too.
        max_stroke_width_px (float): widest stroke looked for. Defaults to 10.
        centroid_correction (bool): move the strokes' ridge points from the
            midpoints of their images onto the images of their centre lines
            (:func:`centroid_corrected`; pattern without distortion only).
            Defaults to True.
        camera_uncertainty (CameraUncertainty | None): the covariance of a previous
            calibration's f (the normaliser of a given ``distortion``), principal
            point and distortion coefficients
            (:class:`~.intrinsics_io.CameraUncertainty`, e.g. from
            ``focalgrid lens``): propagated into sigma (first order, central
            differences at half a standard deviation, the lines held fixed) and
            into the degrees of freedom (Welch-Satterthwaite with the file's
            ``dof``). Rows that do not apply are ignored: the distortion's when it
            is estimated from this image (held at its estimate) or absent, f's
            when the distortion has no ``reference_focal_px``. Defaults to None
            (taken as exact).

    Returns:
        Calibration: f, sigma, the interval and everything behind them.

    Raises:
        InputError: unreadable image or bad parameters.
        PatternNotFoundError: no pattern, one family, fewer than 3 lines in one.
        NotObservableError: vanishing points at infinity (f not observable), or
            the distortion estimate is not determined by the lines.
    """
    from .distortion import (
        DistortionModel,
        estimate_radial_distortion,
        focal_variance_from_distortion,
    )

    grey = load_image(image)
    H, W = grey.shape
    angle_deg, confidence, pp = _check_params(
        angle_deg, confidence, principal_point, (W, H)
    )
    try:
        target = Target(str(target).lower())
        kappa_method = KappaMethod(str(kappa_method).lower())
        covariance_model = CovarianceModel(str(covariance_model).lower())
        dmodel = (
            None
            if estimate_distortion is None
            else DistortionModel(str(estimate_distortion).lower())
        )
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    if dmodel is not None and distortion is not None:
        raise InputError("give a distortion or estimate it, not both")
    # distorted strokes are curved: centre every profile on the stroke itself
    curved = distortion is not None or dmodel is not None
    if board is not None:
        from .checkerboard import detect_board_lines, parse_board

        board = parse_board(board)
        target = Target.CHECKERBOARD
        det = detect_board_lines(grey, board)
    elif target is Target.GRID:
        det = detect_grid_lines(
            grey, max_stroke_width_px=max_stroke_width_px, recentre=curved
        )
    else:
        from .checkerboard import detect_checkerboard_lines

        det = detect_checkerboard_lines(grey, recentre=curved)
    for k, lines in enumerate(det.families):
        if len(lines) < 3:
            raise PatternNotFoundError(
                f"family {k + 1} has only {len(lines)} usable line(s); at least 3 "
                "are needed"
            )
    alpha = math.radians(angle_deg)
    f0 = float(initial_focal_px) if initial_focal_px else float(max(W, H))
    if not (math.isfinite(f0) and f0 > 0):
        raise InputError(f"initial focal length must be positive, got {f0}")
    fams = [list(f) for f in det.families]
    rejected = [det.rejected]

    def plumb_line(fams, start=None, *, quick=False):
        # ``start``: warm start (the previous estimate, same normaliser f0);
        # ``quick``: a coarse estimate (2000 points), enough to re-split the lines
        return estimate_radial_distortion(
            [ln.points for fam in fams for ln in fam],
            principal_point=pp,
            scale_px=f0,
            model=dmodel,
            fixed=start,
            max_points=2000 if quick else 5000,
        )

    source = "none"
    if dmodel is not None:
        try:
            distortion = plumb_line(fams, quick=True)
        except NotObservableError as exc:
            if distortion_required:
                raise
            source = f"none: not estimated ({exc})"
            dmodel = None
    if distortion is not None:
        source = f"estimated ({dmodel})" if dmodel is not None else "given"
        # lines the straight-line split rejected because the lens bends them
        det2 = _resplit_undistorted(
            det, lambda p: distortion.undistort_points(p, f0, pp)
        )
        if det2 is not None and all(len(f) >= 3 for f in det2.families):
            det = det2
            fams = [list(f) for f in det.families]
            rejected = [det.rejected]
        if dmodel is not None:
            try:
                distortion = plumb_line(fams, distortion)
            except NotObservableError as exc:
                if distortion_required:
                    raise
                source = f"none: not estimated ({exc})"
                dmodel, distortion = None, None
    # the weights of the line fits; RENORMALIZATION rescales afterwards
    weights_method = (
        KappaMethod.RESIDUAL
        if kappa_method is KappaMethod.RENORMALIZATION
        else kappa_method
    )
    kappa = None
    est = None
    amp = 1.0
    max_rounds = 12
    for _round in range(max_rounds):
        f_start = f0
        if est is not None and math.isfinite(float(est.focal_length_px)):
            f_start = float(est.focal_length_px)  # warm start after peeling a line
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            est, fitted, kappa, amp, used_lines = _estimate(
                fams, weights_method, alpha, pp, f_start, distortion, covariance_model
            )
        if _round == max_rounds - 1:
            break
        # drop lines inconsistent with their vanishing point, then repeat
        changed = False
        for k in range(2):
            bad = _outliers(fitted[k], est, k, pp)
            if bad.any() and len(fams[k]) - bad.sum() >= 3:
                rejected.append(
                    np.array([fams[k][i].extent for i in np.flatnonzero(bad)])
                )
                fams[k] = [ln for ln, b in zip(fams[k], bad, strict=True) if not b]
                changed = True
        if not changed:
            break
        if dmodel is not None:
            distortion = plumb_line(fams, distortion)
    assert est is not None and kappa is not None
    if (
        centroid_correction
        and target is Target.GRID
        and board is None
        and distortion is None
    ):
        # the ridge centroids are the midpoints of the strokes' images, not the
        # images of their centre lines: move them (needs the plate's
        # orientation, so after a first estimate), refit and estimate once more
        f_first = float(est.focal_length_px)
        if math.isfinite(f_first) and f_first > 0:
            vps = _perpendicular_vanishing_points(
                est.vanishing[0].m, est.vanishing[1].m, f_first, pp
            )
            fams = [
                centroid_corrected(fam, v) for fam, v in zip(fams, vps, strict=True)
            ]
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                est, fitted, kappa, amp, used_lines = _estimate(
                    fams, weights_method, alpha, pp, f_first, None, covariance_model
                )
    f_hat = float(est.focal_length_px)
    m1, m2 = est.vanishing[0].m, est.vanishing[1].m
    den = float(observability_denominator(m1, m2, alpha))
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
    if abs(den) < MIN_DENOMINATOR or not math.isfinite(f_hat):
        raise NotObservableError(
            f"f is not observable from this view: {why}, or the lines are "
            f"inconsistent with the angle {angle_deg:g} degrees"
        )
    tilt = _tilt_deg(m1, m2)
    std = float(est.std_px)
    if not math.isfinite(std) or std > MAX_RELATIVE_STD * f_ref:
        raise NotObservableError(
            f"f is not observable from this view (relative uncertainty "
            f"{std / f_ref:.0%}): {why}"
        )
    counts = [len(f) for f in fams]
    dof = math.inf  # of sigma: kappa taken as known
    if kappa_method is KappaMethod.RENORMALIZATION:
        _, levels, dof = renormalized_std(est, counts, alpha)
        inflation, dof = [float(v) for v in levels], float(dof)
    else:
        inflation = _variance_inflation(est, counts, always=board is not None)
    if any(v != 1.0 for v in inflation):
        var = focal_variance(
            m1,
            est.vanishing[0].cov * inflation[0],
            m2,
            est.vanishing[1].cov * inflation[1],
            f_hat,
            alpha,
        )
        std = float(np.sqrt(var * amp))
    std_lines = std
    std_dist = 0.0
    if dmodel is not None:

        def focal_of(d) -> float:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                e = _estimate(
                    fams, weights_method, alpha, pp, f_hat, d, covariance_model
                )
            return float(e[0].focal_length_px)

        var_d = focal_variance_from_distortion(
            focal_of, distortion, focal_at_estimate=f_hat
        )
        std_dist = math.sqrt(var_d) if math.isfinite(var_d) else math.inf
        std = math.sqrt(std_lines**2 + std_dist**2)
        if not std < MAX_RELATIVE_STD * f_ref:
            raise NotObservableError(
                f"f is not observable from this view with the distortion estimated "
                f"from it (relative uncertainty {std / f_ref:.0%})"
            )
    std_cam = 0.0
    if camera_uncertainty is not None:

        def focal_at(pp_c, d) -> float:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                e = _estimate(
                    fams, weights_method, alpha, pp_c, f_hat, d, covariance_model
                )
            return float(e[0].focal_length_px)

        var_c = _camera_variance(
            focal_at, camera_uncertainty, pp, distortion, given=dmodel is None
        )
        std_cam = math.sqrt(var_c) if math.isfinite(var_c) else math.inf
        part = std**2
        std = math.sqrt(part + var_c)
        # Welch-Satterthwaite: the lines' part on dof, the file's on its own
        c_dof = float(getattr(camera_uncertainty, "dof", math.inf))
        if var_c > 0:
            den = part**2 / dof + var_c**2 / c_dof
            dof = std**4 / den if den > 0 else math.inf
        if not std < MAX_RELATIVE_STD * f_ref:
            raise NotObservableError(
                f"f is not observable from this view with the camera file's "
                f"uncertainty (relative uncertainty {std / f_ref:.0%})"
            )
    if tilt < float(min_tilt_deg):
        raise NotObservableError(
            f"weakly observable: the pattern is {tilt:.1f} degrees from "
            f"fronto-parallel (< {float(min_tilt_deg):g}); f = {f_hat:.1f} +- "
            f"{std:.1f} px would understate its error; incline it (ideally by "
            "beta* = 49.1 degrees)"
        )
    z = _quantile(confidence, dof)
    all_lines = used_lines[0] + used_lines[1]  # the undistorted fits, if any
    # (the rule used was already applied to these lines by the last _estimate)
    kappa_all = {
        m.value: kappa.kappa
        if m is kappa.method
        else estimate_kappa(all_lines, m).kappa
        for m in (KappaMethod.HALF_WIDTH, KappaMethod.RESIDUAL)
    }
    if kappa_method is KappaMethod.RENORMALIZATION:
        # the residual kappa times the families' noise levels, pooled by their
        # share of V[f]
        share = family_variance_shares(est, alpha)
        level = float(np.dot(share, inflation)) if np.all(np.isfinite(share)) else 1.0
        kappa = KappaEstimate(
            kappa.kappa * level,
            kappa.epsilon_px * math.sqrt(level),
            kappa.density,
            KappaMethod.RENORMALIZATION,
        )
        kappa_all[KappaMethod.RENORMALIZATION.value] = kappa.kappa
    vps = np.array([vanishing_point_px(m, f_hat, pp) for m in (m1, m2)])
    rej = [r for r in rejected if len(r)]
    return Calibration(
        focal_length_px=f_hat,
        std_px=std,
        ci_px=(f_hat - z * std, f_hat + z * std),
        confidence=confidence,
        kappa=kappa.kappa,
        kappa_method=kappa.method,
        epsilon_px=kappa.epsilon_px,
        kappa_estimates=kappa_all,
        n_lines=(len(fams[0]), len(fams[1])),
        vanishing_points_px=vps,
        principal_point_px=tuple(pp),
        angle_deg=angle_deg,
        iterations=int(est.iterations),
        image_size=(W, H),
        target=target,
        segments=[np.array([ln.extent for ln in f]) for f in fams],
        rejected_segments=np.concatenate(rej) if rej else np.zeros((0, 2, 2)),
        renormalization_c=(float(est.vanishing[0].c), float(est.vanishing[1].c)),
        variance_inflation=(float(inflation[0]), float(inflation[1])),
        dof=float(dof),
        sensor_width_mm=None,
        distortion=distortion,
        distortion_source=source,
        std_lines_px=std_lines,
        std_distortion_px=std_dist,
        std_camera_px=std_cam,
        tilt_deg=tilt,
        board=board,
        tracks=[[_track(ln) for ln in f] for f in fams],
    ).with_sensor_width(sensor_width_mm)


def _camera_variance(focal_at, unc, pp, distortion, *, given: bool) -> float:
    """Var[f] from a previous calibration's covariance over (f, cx, cy, k1, k2, p1,
    p2, k3) (``unc.cov``): central differences at half a standard deviation of
    ``focal_at(principal_point, distortion)`` with the lines fixed. Only the rows
    that apply are used: the principal point's always, the coefficients' when the
    distortion is ``given`` (not estimated from this image, which is then held
    fixed), f's when that distortion has a ``reference_focal_px``."""
    from .distortion import COEFFICIENT_NAMES, propagate_variance

    cov = np.array(unc.cov, dtype=float)
    if cov.shape != (8, 8):
        raise InputError(f"camera covariance must be 8x8, got shape {cov.shape}")
    use = np.zeros(8, dtype=bool)
    use[1:3] = True
    x0 = np.zeros(8)
    x0[1:3] = pp
    has_f = False
    if given and distortion is not None and hasattr(distortion, "coefficients"):
        use[3:] = True
        x0[3:] = distortion.coefficients
        ref = getattr(distortion, "reference_focal_px", None)
        if ref is not None:
            has_f = True
            use[0] = True
            x0[0] = float(ref)
    cov = np.where(np.outer(use, use), cov, 0.0)

    def fn(x: np.ndarray) -> float:
        d = distortion
        if use[3]:
            kw = dict(zip(COEFFICIENT_NAMES, (float(v) for v in x[3:]), strict=True))
            if has_f:
                kw["reference_focal_px"] = float(x[0])
            d = replace(distortion, std=None, cov=None, **kw)
        return focal_at((float(x[1]), float(x[2])), d)

    var, _ = propagate_variance(fn, x0, cov, step=0.5)
    return var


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


def _linesets(fams: list[list[RidgeLine]]) -> tuple[LineSet, LineSet]:
    out = []
    for f in fams:
        out.append(
            LineSet(
                np.array([ln.midpoint for ln in f]),
                np.array([ln.direction for ln in f]),
                np.array([ln.length for ln in f]),
                offset_lengths=np.array([len(ln.points) / ln.density for ln in f]),
            )
        )
    return out[0], out[1]


def _estimate(
    fams, kappa_method, alpha, pp, f0, distortion, model
) -> tuple[FocalEstimate, tuple[LineSet, LineSet], KappaEstimate, float, list]:
    """Lines -> [undistort and refit] -> kappa -> f and V[f].

    Returns the estimate, the fitted line sets, kappa (from the lines actually
    fitted, i.e. the undistorted ones), the factor V[f] must be multiplied by
    (1 / (1 - F')^2 when the distortion is normalised by the tentative f; 1 else;
    ``est.variance_px2`` already includes it) and the fitted lines per family.
    """
    from dataclasses import replace

    from .distortion import solve_focal_fixed_point
    from .lines import refit_lines

    def fit(lines, f_init):
        lines = [list(lines[0]), list(lines[1])]
        kest = estimate_kappa(lines[0] + lines[1], kappa_method)
        sets = _linesets(lines)
        est = estimate_focal(
            sets,
            angle_rad=alpha,
            principal_point=pp,
            kappa=kest.kappa,
            initial_focal_px=f_init,
            covariance_model=model,
        )
        return est, sets, kest, lines

    if distortion is None:
        est, sets, kest, lines = fit(fams, f0)
        return est, sets, kest, 1.0, lines

    flat = [ln for fam in fams for ln in fam]
    stacked = np.concatenate([ln.points for ln in flat])
    splits = np.cumsum([len(ln.points) for ln in flat])[:-1]

    def undistorted(f):
        # one vectorised call for all the points, then a refit per line
        und = np.split(distortion.undistort_points(stacked, f, pp), splits)
        lines = refit_lines(flat, und)
        # (a line left with < 5 points keeps its fit; the families stay aligned
        # with ``fams`` for the outlier test)
        lines = [
            ln if ln is not None else old.refit(u)
            for ln, old, u in zip(lines, flat, und, strict=True)
        ]
        n0 = len(fams[0])
        return [lines[:n0], lines[n0:]]

    if getattr(distortion, "reference_focal_px", None) is not None:
        # a fixed map in pixels: undistort once
        est, sets, kest, lines = fit(undistorted(f0), f0)
        return est, sets, kest, 1.0, lines
    # normalised by the tentative f: solve f = F(f)
    calls = [0]

    def F(f):
        if not (math.isfinite(f) and f > 0):
            return math.nan
        e = fit(undistorted(f), f)[0]
        calls[0] += e.iterations
        return float(e.focal_length_px)

    try:
        f, slope = solve_focal_fixed_point(F, f0)
    except NotObservableError:
        f, slope = f0, math.nan
    est, sets, kest, lines = fit(undistorted(f), f)
    amp = 1.0 / (1.0 - slope) ** 2 if math.isfinite(slope) else math.inf
    est = replace(
        est,
        iterations=est.iterations + calls[0],
        variance_px2=np.asarray(est.variance_px2) * amp,
    )
    if not math.isfinite(slope):
        est = replace(est, focal_length_px=np.asarray(math.nan))
    return est, sets, kest, amp, lines


def _outliers(sets: LineSet, est: FocalEstimate, k: int, pp) -> np.ndarray:
    """The worst line if its deleted residual (from the vanishing point fitted to
    the other lines) is beyond 4 robust sigmas (chi-square, 1 dof); one line per
    call, so that several outliers are peeled off one by one."""
    vp = est.vanishing[k]
    f = float(est.focal_length_px)
    out = np.zeros(len(sets.lengths), dtype=bool)
    if not math.isfinite(f) or len(out) < 5:
        return out
    n = segment_nvectors(sets.midpoints, sets.directions, f, pp)
    w = vp.weights
    M = np.einsum("a,ai,aj->ij", w, n, n)
    loo = M[None] - w[:, None, None] * n[:, :, None] * n[:, None, :]
    _, vec = np.linalg.eigh(loo)
    m_del = vec[:, :, 0]
    r = w * np.einsum("ai,ai->a", m_del, n) ** 2
    med = float(np.median(r))
    if med <= 0:
        return out
    worst = int(np.argmax(r))
    if r[worst] > 16.0 * med / 0.455:
        out[worst] = True
    return out


def _variance_inflation(
    est: FocalEstimate, counts: list[int], *, always: bool = False
) -> list[float]:
    """Per family: c N / (N - 2) (the lines' scatter about their vanishing point
    relative to what kappa predicts, mean 1) when it exceeds the 99 % point of
    chi^2_(N-2) / (N - 2), else 1. Keeps the interval honest when lines carry
    errors their ridge residuals do not show (merged strokes, clutter).

    ``always``: whenever it exceeds 1 (a checkerboard's corner rows: 6-9 corners a
    line say little about kappa, and what the lens model leaves over shows only
    in the scatter about the vanishing point)."""
    from scipy.stats import chi2

    out = []
    for vp, n in zip(est.vanishing, counts, strict=True):
        if n <= 2:
            out.append(1.0)
            continue
        chat = float(vp.c) * n / (n - 2)
        q = 1.0 if always else float(chi2.ppf(0.99, n - 2)) / (n - 2)
        out.append(chat if chat > q else 1.0)
    return out


def _perpendicular_vanishing_points(m1, m2, f: float, pp) -> list[np.ndarray]:
    """Per family, the vanishing point (homogeneous pixels) of the plate
    direction perpendicular to it, from the N-vectors m1, m2 (defined with f)."""
    cx, cy = pp
    m1 = np.asarray(m1, dtype=float)
    m2 = np.asarray(m2, dtype=float)
    normal = np.cross(m1, m2)
    out = []
    for m in (m1, m2):
        d = np.cross(normal, m)
        out.append(np.array([f * d[0] + cx * d[2], f * d[1] + cy * d[2], d[2]]))
    return out


def centre_line_points(line: RidgeLine, perpendicular_vp: np.ndarray) -> np.ndarray:
    """A stroke's ridge points moved from the midpoints of its image onto the image
    of its centre line.

    A centroid of a stroke's profile (blurred or not) finds the midpoint between
    the images of its two edges, which is not the image of its centre line: the
    perspective shifts it by ~w^2 / (4 D), 0.001-0.01 px for 4 px strokes, every
    line of a family about the same way, which biases f by a few sigma on clean
    renders. In the plate the centre line c and the line c_perp through the
    edges' meeting point A (the apex of a tapered stroke, or at infinity along
    it) perpendicular to it are harmonic conjugates with respect to the two
    edges; projection keeps that. So on the normal through a ridge point, with
    the edges at -+ w / 2 and c_perp at distance t, the centre line is at
    w^2 / (4 t). In the image A is where the measured width w(s) would reach 0
    and c_perp joins it to the vanishing point of the plate direction
    perpendicular to the family (exact for straight-edged strokes: to 1e-7 px on
    the design's own geometry).

    Args:
        line (RidgeLine): a stroke's fit (``width_px``, ``width_slope``).
        perpendicular_vp (ndarray (3,)): homogeneous pixel vanishing point of the
            perpendicular plate direction
            (:func:`_perpendicular_vanishing_points`).

    Returns:
        ndarray (n, 2): the moved points (the line's own where the construction
        degenerates).
    """
    p = np.asarray(line.points, dtype=float)
    if len(p) == 0:
        return p
    mid = np.asarray(line.midpoint, dtype=float)
    dirn = np.asarray(line.direction, dtype=float)
    nrm = line.normal
    w0, slope = float(line.width_px), float(line.width_slope)
    apex = np.append(slope * mid - w0 * dirn, slope)  # mid - (w0 / slope) dirn
    c_perp = np.cross(apex, np.asarray(perpendicular_vp, dtype=float))
    if not np.all(np.isfinite(c_perp)):
        return p
    w = w0 + slope * ((p - mid) @ dirn)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(p @ c_perp[:2] + c_perp[2]) / float(nrm @ c_perp[:2])
        shift = w * w / (4.0 * t)
    shift = np.where(np.isfinite(shift), shift, 0.0)
    return p + shift[:, None] * nrm


def centroid_corrected(
    lines: list[RidgeLine], perpendicular_vp: np.ndarray
) -> list[RidgeLine]:
    """One family's lines refitted (vectorised) to :func:`centre_line_points`;
    the stored points stay the image's, a line that cannot be refitted stays."""
    from .lines import refit_lines

    moved = [centre_line_points(ln, perpendicular_vp) for ln in lines]
    refits = refit_lines(lines, moved)
    return [r if r is not None else ln for r, ln in zip(refits, lines, strict=True)]


class _CallableModule(types.ModuleType):
    """This module is also ``focalgrid.calib.calibrate`` once imported, which hides
    the package's lazy export of the function of the same name; calling the module
    calls the function, so ``focalgrid.calib.calibrate(image)`` works either way."""

    def __call__(self, *args, **kwargs) -> Calibration:
        return calibrate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
