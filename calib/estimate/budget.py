"""Step 6 of the pipeline: the uncertainty budget of f.

V[f] (eq. 14) has up to four parts, added as variances:

- the lines' noise: eq. 14 with each family's V[m] (eq. 8) rescaled by its noise
  level (``RENORMALIZATION``: c N / (N - 2), with Satterthwaite's degrees of
  freedom; the other kappa rules: that level only where it is significantly
  above 1);
- an estimated distortion's uncertainty (first-order, central differences);
- a previous calibration's (camera file's) uncertainty of the principal point,
  the distortion and its focal length (first-order, central differences at half a
  standard deviation), its degrees of freedom combined by Welch-Satterthwaite;
- the pattern as made: the printed angle's uncertainty sigma_alpha (the reference
  square's readings, or a process's default tolerance) times |df/dalpha| =
  f sin(alpha) / |D| with D = 2 m3 m3' - cos(alpha) (m3^2 + m3'^2) the view's own
  observability denominator (eq. 13-14), on infinite degrees of freedom.

The interval is f_hat -+ t sigma with Student's t quantile (:func:`.stats.quantile`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..core import InputError, NotObservableError, propagate_variance
from .focal import (
    FocalEstimate,
    focal_variance,
    observability_denominator,
    renormalized_std,
)

#: The largest sigma_f / f for which an answer is still given.
MAX_RELATIVE_STD = 0.1


@dataclass(frozen=True)
class UncertaintyBudget:
    """sigma_f and its parts.

    Attributes:
        std_px (float): sqrt(V[f]) (pixels); std_px^2 = the sum of the four
            parts' squares.
        std_lines_px (float): the part from the lines' noise (pixels).
        std_distortion_px (float): the part from an estimated distortion's
            uncertainty (pixels; 0 if given or none).
        std_camera_px (float): the part from a camera file's uncertainty (pixels;
            0 if none).
        dof (float): degrees of freedom of sigma (inf when kappa is taken as
            known).
        variance_inflation (tuple[float, float]): the factor applied to each
            family's V[m].
        std_pattern_px (float): the part from the pattern as made (pixels; 0 for
            an exact pattern).
        focal_per_radian (float): (1/f) df/dalpha of this view (per radian;
            nan for a board).
    """

    std_px: float
    std_lines_px: float
    std_distortion_px: float = 0.0
    std_camera_px: float = 0.0
    dof: float = math.inf
    variance_inflation: tuple[float, float] = (1.0, 1.0)
    std_pattern_px: float = 0.0
    focal_per_radian: float = math.nan


def focal_per_radian(m1: np.ndarray, m2: np.ndarray, angle_rad: float) -> float:
    """(1/f) df/dalpha of f solved from two vanishing points at the angle alpha
    (per radian): -sin(alpha) / D, D the observability denominator with both
    N-vectors pointing away from the camera (m3 >= 0). From G(f, alpha) =
    (p.p' + f^2)^2 - (|p|^2 + f^2)(|p'|^2 + f^2) cos^2 alpha = 0:
    df/dalpha = -G_alpha / G_f = -f sin(alpha) / D."""
    d = float(observability_denominator(m1, m2, angle_rad))
    return -math.sin(angle_rad) / d if d != 0 else math.inf


def add_independent_part(
    std: float, dof: float, part: float, part_dof: float = math.inf
) -> tuple[float, float]:
    """sigma with one more independent part, and its Welch-Satterthwaite degrees
    of freedom."""
    total = math.sqrt(std**2 + part**2)
    den = (std**4 / dof if math.isfinite(dof) else 0.0) + (
        part**4 / part_dof if math.isfinite(part_dof) else 0.0
    )
    return total, (total**4 / den if den > 0 else math.inf)


def variance_inflation(
    est: FocalEstimate, counts: list[int], *, always: bool = False
) -> list[float]:
    """Per family: c N / (N - 2) (the lines' scatter about their vanishing point
    relative to what kappa predicts, mean 1) when it exceeds the 99 % point of
    chi^2_(N-2) / (N - 2), else 1. Keeps the interval honest when lines carry
    errors their ridge residuals do not show (merged strokes, clutter).

    Args:
        est (FocalEstimate): the estimate (its renormalization constants c).
        counts (list[int]): lines per family, N.
        always (bool): whenever it exceeds 1 (a checkerboard's corner rows: 6-9
            corners a line say little about kappa, and what the lens model leaves
            over shows only in the scatter about the vanishing point). Defaults
            to False.

    Returns:
        list[float]: the factor per family.
    """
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


def lines_part(
    est: FocalEstimate,
    counts: list[int],
    angle_rad: float,
    variance_factor: float,
    *,
    renormalize: bool,
    always_inflate: bool = False,
) -> tuple[float, tuple[float, float], float]:
    """The lines' part of sigma_f: eq. 14 with each V[m] rescaled.

    Args:
        est (FocalEstimate): the final estimate.
        counts (list[int]): lines per family.
        angle_rad (float): angle between the families (radians).
        variance_factor (float): 1 / (1 - F')^2 of a distortion normalised by f
            (1 else).
        renormalize (bool): ``RENORMALIZATION``: the noise levels and
            Satterthwaite's dof (:func:`.focal.renormalized_std`); else
            :func:`variance_inflation` and dof = inf.
        always_inflate (bool): see :func:`variance_inflation`. Defaults to False.

    Returns:
        tuple: (std (pixels), inflation per family, dof).
    """
    std = float(est.std_px)
    dof = math.inf  # of sigma: kappa taken as known
    if renormalize:
        _, levels, dof = renormalized_std(est, counts, angle_rad)
        inflation, dof = [float(v) for v in levels], float(dof)
    else:
        inflation = variance_inflation(est, counts, always=always_inflate)
    if any(v != 1.0 for v in inflation):
        m1, m2 = est.vanishing[0].m, est.vanishing[1].m
        var = focal_variance(
            m1,
            est.vanishing[0].cov * inflation[0],
            m2,
            est.vanishing[1].cov * inflation[1],
            float(est.focal_length_px),
            angle_rad,
        )
        std = float(np.sqrt(var * variance_factor))
    return std, (float(inflation[0]), float(inflation[1])), dof


def distortion_std(
    focal_of: Callable[[object], float], distortion, focal_px: float
) -> float:
    """The part of sigma_f from an estimated distortion's uncertainty.

    Args:
        focal_of (callable): distortion -> f_hat with the lines fixed.
        distortion (Distortion): the estimate, with its covariance.
        focal_px (float): f_hat at the estimate.

    Returns:
        float: the standard deviation (pixels; inf if not finite).
    """
    from .plumbline import focal_variance_from_distortion

    var_d = focal_variance_from_distortion(
        focal_of, distortion, focal_at_estimate=focal_px
    )
    return math.sqrt(var_d) if math.isfinite(var_d) else math.inf


def camera_variance(
    focal_at: Callable[[tuple[float, float], object], float],
    unc,
    principal_point: tuple[float, float],
    distortion,
    *,
    given: bool,
) -> float:
    """Var[f] from a previous calibration's covariance over (f, cx, cy, k1, k2, p1,
    p2, k3) (``unc.cov``, :data:`.intrinsics_io.PARAMETERS`): central differences
    at half a standard deviation of ``focal_at(principal_point, distortion)`` with
    the lines fixed. Only the rows that apply are used: the principal point's
    always, the coefficients' when the distortion is ``given`` (not estimated from
    this image, which is then held fixed), f's when that distortion has a
    ``reference_focal_px``.

    Args:
        focal_at (callable): ((cx, cy), distortion) -> f_hat (pixels).
        unc (CameraUncertainty): the covariance (8 x 8).
        principal_point (tuple[float, float]): (cx, cy) used (pixels).
        distortion (Distortion | None): the distortion used.
        given (bool): the distortion is not estimated from this image.

    Returns:
        float: the variance (px^2).

    Raises:
        InputError: if the covariance is not 8 x 8.
    """
    from ..camera import COEFFICIENT_NAMES

    cov = np.array(unc.cov, dtype=float)
    if cov.shape != (8, 8):
        raise InputError(f"camera covariance must be 8x8, got shape {cov.shape}")
    use = np.zeros(8, dtype=bool)
    use[1:3] = True
    x0 = np.zeros(8)
    x0[1:3] = principal_point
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


def uncertainty_budget(
    est: FocalEstimate,
    counts: list[int],
    angle_rad: float,
    variance_factor: float,
    *,
    renormalize: bool,
    always_inflate: bool,
    f_ref: float,
    focal_of: Callable[[object], float] | None = None,
    distortion=None,
    camera_uncertainty=None,
    focal_at: Callable[[tuple[float, float], object], float] | None = None,
    principal_point: tuple[float, float] | None = None,
    angle_std_rad: float = 0.0,
) -> UncertaintyBudget:
    """sigma_f from the lines, an estimated distortion, a camera file and the
    pattern as made.

    Args:
        est (FocalEstimate): the final estimate.
        counts (list[int]): lines per family.
        angle_rad (float): angle between the families (radians).
        variance_factor (float): see :func:`lines_part`.
        renormalize (bool): see :func:`lines_part`.
        always_inflate (bool): see :func:`variance_inflation`.
        f_ref (float): the f sigma is compared with (pixels).
        focal_of (callable | None): distortion -> f_hat, when the distortion is
            estimated from this image (its part is then added). Defaults to None.
        distortion (Distortion | None): the distortion used. Defaults to None.
        camera_uncertainty (CameraUncertainty | None): a camera file's covariance
            (its part is added, with ``focal_at``). Defaults to None.
        focal_at (callable | None): ((cx, cy), distortion) -> f_hat. Defaults to
            None.
        principal_point (tuple[float, float] | None): (cx, cy) used (pixels).
        angle_std_rad (float): the printed angle's standard deviation (radians;
            0: exact). Defaults to 0.

    Returns:
        UncertaintyBudget: sigma, its parts and the degrees of freedom.

    Raises:
        NotObservableError: if sigma / f_ref reaches :data:`MAX_RELATIVE_STD`
            once a distortion's, a camera file's or the pattern's part is added.
    """
    std, inflation, dof = lines_part(
        est,
        counts,
        angle_rad,
        variance_factor,
        renormalize=renormalize,
        always_inflate=always_inflate,
    )
    std_lines = std
    std_dist = 0.0
    if focal_of is not None:
        std_dist = distortion_std(focal_of, distortion, float(est.focal_length_px))
        std = math.sqrt(std_lines**2 + std_dist**2)
        if not std < MAX_RELATIVE_STD * f_ref:
            raise NotObservableError(
                f"f is not observable from this view with the distortion estimated "
                f"from it (relative uncertainty {std / f_ref:.0%})"
            )
    std_cam = 0.0
    if camera_uncertainty is not None:
        var_c = camera_variance(
            focal_at,
            camera_uncertainty,
            principal_point,
            distortion,
            given=focal_of is None,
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
    m1, m2 = est.vanishing[0].m, est.vanishing[1].m
    per_rad = focal_per_radian(m1, m2, angle_rad)
    std_pat = 0.0
    if angle_std_rad > 0:
        std_pat = abs(per_rad) * float(est.focal_length_px) * float(angle_std_rad)
        std, dof = add_independent_part(std, dof, std_pat)
        if not std < MAX_RELATIVE_STD * f_ref:
            raise NotObservableError(
                f"f is not observable from this view with the pattern's tolerance "
                f"(relative uncertainty {std / f_ref:.0%}): measure the print's "
                "reference square (--as-built)"
            )
    return UncertaintyBudget(
        std_px=std,
        std_lines_px=std_lines,
        std_distortion_px=std_dist,
        std_camera_px=std_cam,
        dof=float(dof),
        variance_inflation=inflation,
        std_pattern_px=std_pat,
        focal_per_radian=per_rad,
    )
