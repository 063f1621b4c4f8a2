"""The fabrication error budget of a design: how far f moves per unit of each print
error, what the print must hold for f to stay within 0.1 %, 0.3 % and 1 %, and the
orientation advice that follows (issue 23; derivation in docs/tolerances.md).

f is solved from the two vanishing points with the *designed* angle α between the
families. A print whose families meet at α′ = α + δα moves it by

    Δf/f = sin α · δα / D,     D = 2 m₃m₃′ − cos α (m₃² + m₃′²)

(m, m′ the unit scene directions of the vanishing points, m₃ ≥ 0; D is the
denominator of eq. 13-14, :func:`estimate.observability_denominator`), so that
(1/f) ∂f/∂α = −sin α / D. An affine print error acts only through δα, which is
computed exactly from the printed directions. For the symmetric design tilted by β
about camera x, D = sin²α sin²β, and with the machine's axes at φ to the plate's

    Δf/f = [(εx − εy) cos 2φ + σ sin 2φ] / sin²β          (first order)

α drops out. A bow is not affine: its strokes image as conic arcs, and it is
measured by the *line-level* method: each stroke's centre line sampled evenly in
the image on the bowed plate, projected, a straight line fitted to it, and f solved
by the calibrator's own estimator (:func:`estimate.estimate_focal`) from those
noise-free lines, at a bow of ±0.25 mm (central difference).

Everything here is exact and noise free: the vanishing points, and the lines.
:func:`fabrication_tolerances` takes about 20 ms.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..core import InputError
from .asmade import PrintError, reference_square

#: The targets the print must hold f within (% of f).
TARGETS_PCT = (0.1, 0.3, 1.0)
#: The tilts of the table against tilt (degrees); the design's own is added.
TILTS_DEG = (25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0)
#: The bow of the one-sided difference (mm); the samples' spacing (px) and most.
BOW_STEP_MM = 0.01
SAMPLE_STEP_PX = 10.0
MAX_SAMPLES = 256
#: A line shorter than this in the image (px, or 4 % of the short side) is not
#: detected (the detector's ``min_length_px``).
MIN_LINE_PX = 30.0
#: Exact searches for the limits go up to these errors.
_SEARCH_MAX = {
    "mismatch": 0.2,  # 20 %
    "skew": math.radians(20.0),
    "skew45": math.radians(20.0),
    "angle": math.radians(20.0),
}


# ---------------------------------------------------------------- exact geometry
def tilted_pose(design, tilt_deg: float) -> np.ndarray:
    """T_cam_plate of ``design``'s plate turned about its tilt axis to
    ``tilt_deg`` (the camera on a circle about the plate's origin, same distance)."""
    from .pose import pose_matrix

    return pose_matrix(math.radians(tilt_deg), design.distance_mm)


def _design_directions(design) -> np.ndarray:
    return np.array([fam.direction for fam in design.families])


def _unit_scene(T: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Unit scene directions (..., k, 3) of plate directions (..., k, 2) at poses T
    (..., 4, 4) (broadcast), m₃ ≥ 0."""
    d = np.einsum("...ij,...kj->...ki", np.asarray(T)[..., :3, :2], dirs)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.where(d[..., 2:3] < 0, -d, d)


def _affine_batch(kind: str, e: np.ndarray) -> np.ndarray:
    """A (..., 2, 2) for errors ``e`` of one kind: ``mismatch`` (εx − εy = e, split
    evenly), ``skew`` (σ = e rad, axes aligned), ``skew45`` and ``mismatch45`` (the
    plate at 45° on the bed)."""
    e = np.asarray(e, dtype=float)
    one, zero = np.ones_like(e), np.zeros_like(e)
    if kind.startswith("mismatch"):
        Am = np.stack(
            [np.stack([1 + e / 2, zero], -1), np.stack([zero, 1 - e / 2], -1)], -2
        )
    else:
        Am = np.stack(
            [np.stack([one, np.sin(e)], -1), np.stack([zero, np.cos(e)], -1)], -2
        )
    if kind.endswith("45"):
        c = s = math.sqrt(0.5)
        R = np.array([[c, -s], [s, c]])
        Am = R.T @ Am @ R
    return Am


def printed_directions(design, kind: str, e) -> np.ndarray:
    """The families' plate directions (..., 2, 2) of prints with errors ``e`` of
    ``kind``: an affine kind (:func:`_affine_batch`) or ``angle`` (the second
    family turned away from the first by e radians)."""
    e = np.asarray(e, dtype=float)
    dirs = _design_directions(design)
    if kind != "angle":
        return np.einsum("...ij,kj->...ki", _affine_batch(kind, e), dirs)
    a1 = np.broadcast_to(dirs[0], (*e.shape, 2))
    turn = np.sign(dirs[0, 0] * dirs[1, 1] - dirs[0, 1] * dirs[1, 0])
    t = math.atan2(dirs[1, 1], dirs[1, 0]) + turn * e
    return np.stack([a1, np.stack([np.cos(t), np.sin(t)], -1)], -2)


def _shift(design, T, printed) -> np.ndarray:
    """Δf/f of f solved with the designed angle from the exact vanishing points of
    the printed directions (..., 2, 2) at poses T (..., 4, 4) (broadcast).

    Each family is two exact image lines through its vanishing point (from two
    points 200 px either side of the principal point), and f is solved by the
    calibrator's own estimator (:func:`estimate.estimate_focal`): two lines meet
    exactly at the vanishing point, whatever their weights."""
    from ..estimate import LineSet, estimate_focal

    cam = design.camera
    f = cam.focal_length_px
    T = np.asarray(T, dtype=float)
    d = np.einsum("...ij,...kj->...ki", T[..., :3, :2], printed)  # (..., 2, 3)
    anchors = np.array([[-200.0, 60.0], [200.0, 60.0]])  # offsets from pp (px)
    fams = []
    for k in range(2):
        dk = d[..., k, None, :]  # (..., 1, 3)
        # the image line through pp + a and the vanishing point f (dx, dy) / dz
        dirs = f * dk[..., :2] - dk[..., 2:3] * anchors
        dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
        mids = np.broadcast_to(anchors + np.asarray(cam.principal_point_px), dirs.shape)
        fams.append(LineSet(mids, dirs, np.full(dirs.shape[:-1], 400.0)))
    with np.errstate(all="ignore"):
        est = estimate_focal(
            (fams[0], fams[1]),
            angle_rad=math.radians(design.alpha_deg),
            principal_point=cam.principal_point_px,
            kappa=0.05,
            initial_focal_px=np.full(d.shape[:-2], f),
        )
    return np.asarray(est.focal_length_px, dtype=float) / f - 1.0


def exact_shift(design, T: np.ndarray, kind: str, e) -> np.ndarray:
    """Δf/f (fraction) of f solved with the designed angle from the exact vanishing
    points of a print with error ``e`` of ``kind`` at pose ``T``.

    Args:
        design (Design): the design.
        T (ndarray (4, 4)): T_cam_plate.
        kind (str): ``mismatch``, ``skew``, ``skew45``, ``mismatch45`` or
            ``angle`` (see :func:`printed_directions`).
        e (float | ndarray): the error(s) (fraction or radians).

    Returns:
        ndarray: Δf/f for each error.
    """
    e = np.atleast_1d(np.asarray(e, dtype=float))
    return _shift(design, np.asarray(T, float), printed_directions(design, kind, e))


def dfdalpha_rel(design, T: np.ndarray) -> np.ndarray:
    """(1/f) ∂f/∂α (per radian) at pose(s) ``T`` (..., 4, 4): −sin α / D from the
    design's exact vanishing points."""
    from ..estimate import observability_denominator

    alpha = math.radians(design.alpha_deg)
    m = _unit_scene(np.asarray(T, float), _design_directions(design))
    return -math.sin(alpha) / observability_denominator(
        m[..., 0, :], m[..., 1, :], alpha
    )


#: The kinds of :func:`exact_slopes`, in order.
SLOPE_KINDS = ("mismatch", "mismatch45", "skew", "skew45")


def exact_slopes(design, poses) -> np.ndarray:
    """(P, 4): d(Δf/f)/de at e = 0 of each of :data:`SLOPE_KINDS` (per unit
    fraction or radian) at each pose, by exact central differences."""
    h = 1e-5  # (the estimator settles to 1e-9 of f: 1e-4 of the slope at most)
    e = np.array([h, -h])
    printed = np.concatenate([printed_directions(design, k, e) for k in SLOPE_KINDS])
    s = _shift(design, np.asarray(poses, float)[:, None], printed[None])
    s = s.reshape(len(poses), len(SLOPE_KINDS), 2)
    return (s[..., 0] - s[..., 1]) / (2 * h)


# ------------------------------------------------------------------ line level
#: The detector's profile half-window and end trim for a stroke w px wide
#: (calib/grid: ``half = ceil(w/2 + 3)``, ``trim = 1.5 w + 2``), and the mask
#: half-width of a crossing at angle γ (calib/grid/sampling.py ``crossings``).
def _detector_masks(w_px: float):
    half = max(3, math.ceil(w_px / 2 + 3))
    trim = 1.5 * w_px + 2.0

    def margin(sin_g):
        cos_g = np.sqrt(np.clip(1.0 - sin_g**2, 0.0, 1.0))
        return (half * cos_g + w_px / 2.0 + 1.5) / np.maximum(sin_g, 0.087)

    return trim, margin


def _flat_segments(design, poses) -> list[np.ndarray]:
    """Each family's stroke centre lines (P, n, 2, 2) in the image at each pose
    (flat print); NaN behind the camera."""
    cam = design.camera
    out = []
    for fam in design.families:
        ends = np.array([[s.p0_mm, s.p1_mm] for s in fam.strokes], dtype=float)
        X = (
            np.einsum("pij,nej->pnei", poses[:, :3, :2], ends)
            + poses[:, None, None, :3, 3]
        )
        X = np.where(X[..., 2:3] > 1e-6, X, np.nan)
        f = cam.focal_length_px
        out.append(
            np.stack(
                [
                    f * X[..., 0] / X[..., 2] + cam.cx,
                    f * X[..., 1] / X[..., 2] + cam.cy,
                ],
                -1,
            )
        )
    return out


def _sample_mask(design, segs: list[np.ndarray], fi: int, k: np.ndarray) -> np.ndarray:
    """(P, n, K) which of the K samples (fractions ``k`` along the flat image
    segment) of family ``fi``'s strokes the detector uses: not within a trim of
    the ends, not in a crossing's mask."""
    A, B = segs[fi], segs[1 - fi]
    trim, margin = _detector_masks(design.stroke_width_px)
    la = np.linalg.norm(A[..., 1, :] - A[..., 0, :], axis=-1)
    ta = (A[..., 1, :] - A[..., 0, :]) / la[..., None]
    lb = np.linalg.norm(B[..., 1, :] - B[..., 0, :], axis=-1)
    tb = (B[..., 1, :] - B[..., 0, :]) / lb[..., None]
    s = k * la[..., None]
    keep = (s > trim) & (s < la[..., None] - trim)
    cross = (
        ta[:, :, None, 0] * tb[:, None, :, 1] - ta[:, :, None, 1] * tb[:, None, :, 0]
    )
    w = B[:, None, :, 0, :] - A[:, :, None, 0, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_c = (w[..., 0] * tb[:, None, :, 1] - w[..., 1] * tb[:, None, :, 0]) / cross
        v_c = (w[..., 0] * ta[:, :, None, 1] - w[..., 1] * ta[:, :, None, 0]) / cross
        m = margin(np.abs(cross))
        real = (np.abs(cross) > 0.087) & (v_c > -m) & (v_c < lb[:, None, :] + m)
    lo = np.where(real, s_c - m, np.inf)[:, :, None, :]
    hi = np.where(real, s_c + m, -np.inf)[:, :, None, :]
    hit = ((s[..., None] > lo) & (s[..., None] < hi)).any(axis=-1)
    return keep & ~hit & np.isfinite(s)


def _fit_lines_masked(px: np.ndarray, ok: np.ndarray, min_len: float):
    """Total least squares lines of points px (..., K, 2) where ok (..., K):
    (midpoints, directions, lengths, mask), a line kept with ≥ 8 points and
    ``min_len`` px."""
    w = ok.astype(float)
    cnt = w.sum(axis=-1)
    safe = np.maximum(cnt, 1.0)
    x = np.where(ok, px[..., 0], 0.0)
    y = np.where(ok, px[..., 1], 0.0)
    mx, my = x.sum(-1) / safe, y.sum(-1) / safe
    dx = np.where(ok, x - mx[..., None], 0.0)
    dy = np.where(ok, y - my[..., None], 0.0)
    sxx, syy, sxy = (dx * dx).sum(-1), (dy * dy).sum(-1), (dx * dy).sum(-1)
    ang = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    c, n = np.cos(ang), np.sin(ang)
    proj = dx * c[..., None] + dy * n[..., None]
    length = np.where(ok, proj, -np.inf).max(-1) - np.where(ok, proj, np.inf).min(-1)
    mask = (cnt >= 8) & np.isfinite(length) & (length >= min_len)
    mid = np.stack([mx, my], -1)
    return mid, np.stack([c, n], -1), np.where(mask, length, 1.0), mask


def line_level_focal(design, poses, errors) -> np.ndarray:
    """f (px) solved by the calibrator's estimator from the noise-free fitted lines
    of each print of ``errors`` at each pose of ``poses``, with the designed angle.

    Each stroke's centre line is sampled as the detector samples it: evenly in the
    image (every :data:`SAMPLE_STEP_PX` of the flat stroke's image), less its
    trimmed ends and the masks at its crossings with the other family; the samples
    are moved by the print (:func:`asmade.print_points_many`), projected, those
    outside the frame dropped, and a straight line fitted to the rest.

    Args:
        design (Design): the design.
        poses (array-like (P, 4, 4)): the poses (T_cam_plate).
        errors (list of PrintError): E prints, each seen at every pose.

    Returns:
        ndarray (P, E): f per case; NaN where a family has fewer than three lines.
    """
    from ..estimate import LineSet, estimate_focal
    from .asmade import print_points_many

    cam = design.camera
    f0 = cam.focal_length_px
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    P, E = len(poses), len(errors)
    min_len = max(MIN_LINE_PX, 0.04 * min(cam.width_px, cam.height_px))
    segs = _flat_segments(design, poses)
    longest = max(
        np.nanmax(np.linalg.norm(sg[..., 1, :] - sg[..., 0, :], axis=-1), initial=0.0)
        for sg in segs
    )
    K = int(min(max(64, longest / SAMPLE_STEP_PX), MAX_SAMPLES))
    k = (np.arange(K) + 0.5) / K
    sets, enough = [], np.ones((P, E), dtype=bool)
    R = poses[:, None, None, None, :3, :3]  # (P, E, n, K, 3, 3) broadcast
    t = poses[:, None, None, None, :3, 3]
    for fi, fam in enumerate(design.families):
        p0 = np.array([s.p0_mm for s in fam.strokes], dtype=float)
        p1 = np.array([s.p1_mm for s in fam.strokes], dtype=float)
        use = _sample_mask(design, segs, fi, k)  # (P, n, K)
        z0 = p0 @ poses[:, 2, :2].T + poses[:, 2, 3]  # (n, P)
        z1 = p1 @ poses[:, 2, :2].T + poses[:, 2, 3]
        z0, z1 = z0.T[..., None], z1.T[..., None]  # (P, n, 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = k * z0 / (z1 - k * (z1 - z0))  # evenly spaced in the image
        pts = p0[:, None, :] + u[..., None] * (p1 - p0)[:, None, :]  # (P, n, K, 2)
        q = print_points_many(
            design.plate, errors, np.broadcast_to(pts[None], (E, *pts.shape))
        ).swapaxes(0, 1)  # (P, E, n, K, 3)
        X = [
            sum(R[..., j, i] * q[..., i] for i in range(3)) + t[..., j]
            for j in range(3)
        ]
        ok = use[:, None] & (X[2] > 1e-6) & np.isfinite(u)[:, None]
        Z = np.where(ok, X[2], 1.0)
        px = np.stack([f0 * X[0] / Z + cam.cx, f0 * X[1] / Z + cam.cy], -1)
        ok &= (px[..., 0] > -0.5) & (px[..., 0] < cam.width_px - 0.5)
        ok &= (px[..., 1] > -0.5) & (px[..., 1] < cam.height_px - 0.5)
        mid, dirs, length, mask = _fit_lines_masked(px, ok, min_len)
        enough &= mask.sum(axis=-1) >= 3
        mid = np.where(mask[..., None], mid, np.array([cam.cx, cam.cy]) + 100.0)
        sets.append(LineSet(mid, dirs, length, mask=mask))
    with np.errstate(all="ignore"):
        est = estimate_focal(
            (sets[0], sets[1]),
            angle_rad=math.radians(design.alpha_deg),
            principal_point=cam.principal_point_px,
            kappa=0.05,
            initial_focal_px=np.full((P, E), f0),
        )
    f = np.asarray(est.focal_length_px, dtype=float)
    return np.where(enough, f, np.nan)


def bow_slopes(design, poses) -> np.ndarray:
    """(P, 2): Δf/f per mm (fraction) of a bow across the width and of a bow along
    the slope, line level, from a bow of :data:`BOW_STEP_MM` (the flat print's
    lines give f exactly; the shift is linear in the bow to about 1 % up to
    0.5 mm, docs/tolerances.md)."""
    h = BOW_STEP_MM
    errs = [PrintError(bow_x_mm=h), PrintError(bow_y_mm=h)]
    f = line_level_focal(design, poses, errs)
    return (f / design.camera.focal_length_px - 1.0) / h


# ------------------------------------------------------------------ the budget
@dataclass(frozen=True)
class Sensitivity:
    """How f moves at one tilt (% of f per unit of each error).

    Attributes:
        tilt_deg (float): the plate's tilt β.
        dfdalpha_pct_per_deg (float): (1/f) ∂f/∂α, % per degree.
        mismatch_pct_per_pct (float): per % of x/y scale mismatch εx − εy, the
            plate's axes along the machine's.
        mismatch_45deg_pct_per_pct (float): the same with the plate at 45° on the
            bed (zero to first order for the symmetric design).
        skew_pct_per_tenth_deg (float): per 0.1° of skew, axes aligned (zero to
            first order for the symmetric design: its effect is of second order).
        skew_45deg_pct_per_tenth_deg (float): per 0.1° of skew, the plate at 45°.
        bow_x_pct_per_mm (float | None): per mm of bow across the plate's width
            (line level; None: too few lines in the frame at this tilt). Every
            field is None where it cannot be computed (e.g. f is not observable).
        bow_y_pct_per_mm (float | None): per mm of bow along the slope.
    """

    tilt_deg: float
    dfdalpha_pct_per_deg: float | None
    mismatch_pct_per_pct: float | None
    mismatch_45deg_pct_per_pct: float | None
    skew_pct_per_tenth_deg: float | None
    skew_45deg_pct_per_tenth_deg: float | None
    bow_x_pct_per_mm: float | None
    bow_y_pct_per_mm: float | None

    def to_dict(self) -> dict:
        """The row as JSON."""
        return asdict(self)


def _finite(v, scale: float = 1.0) -> float | None:
    """``v * scale`` as a float, or None when it is not finite (JSON has no NaN)."""
    v = float(v) * scale
    return v if math.isfinite(v) else None


def _sensitivity(tilt_deg: float, dfda: float, slopes, bows) -> Sensitivity:
    """One row from the pose's (1/f) ∂f/∂α, exact slopes and bow slopes."""
    tenth = 100 * math.radians(0.1)
    return Sensitivity(
        tilt_deg=float(tilt_deg),
        dfdalpha_pct_per_deg=_finite(dfda, 100 * math.radians(1.0)),
        mismatch_pct_per_pct=_finite(slopes[0]),
        mismatch_45deg_pct_per_pct=_finite(slopes[1]),
        skew_pct_per_tenth_deg=_finite(slopes[2], tenth),
        skew_45deg_pct_per_tenth_deg=_finite(slopes[3], tenth),
        bow_x_pct_per_mm=_finite(bows[0], 100),
        bow_y_pct_per_mm=_finite(bows[1], 100),
    )


#: The grid of the exact limit search: errors from 1e-5 of the range to all of it
#: (80 samples: the limits agree with 2000 samples to 1e-4).
_GRID = np.geomspace(1e-5, 1.0, 80)


def exact_limits(design, T, kind: str, targets) -> list[float | None]:
    """The smallest |e| (either sign) at which |Δf/f| reaches each target (%), on
    the exact shift: a log-spaced grid, interpolated log-log between the two
    samples that bracket the target (the shift is a power law there to 1e-5);
    None beyond the search range (20 % or 20°)."""
    emax = _SEARCH_MAX[kind]
    e = emax * _GRID
    s = np.abs(exact_shift(design, T, kind, np.concatenate([e, -e]))).reshape(2, -1)
    out = []
    for t in np.asarray(targets, dtype=float) / 100.0:
        best = math.inf
        for row in s:
            over = np.flatnonzero(row >= t)
            if len(over) == 0:
                continue
            i = int(over[0])
            if i == 0:
                best = min(best, float(e[0]))
                continue
            x0, x1 = math.log(e[i - 1]), math.log(e[i])
            y0, y1 = math.log(max(row[i - 1], 1e-300)), math.log(row[i])
            x = x0 + (math.log(t) - y0) * (x1 - x0) / (y1 - y0) if y1 > y0 else x1
            best = min(best, math.exp(x))
        out.append(None if not math.isfinite(best) else best)
    return out


@dataclass(frozen=True)
class Hold:
    """What the print must hold for |Δf/f| ≤ ``f_within_pct``, each error alone
    (None: more than the search range, 20 % or 20°).

    Attributes:
        f_within_pct (float): the target.
        mismatch_pct (float | None): x/y scale mismatch |εx − εy|, axes aligned.
        square_sides_differ_mm (float | None): the same as |X − Y| on the
            reference square (|X − Y·NX/NY| on a rectangle).
        skew_deg (float | None): skew, axes aligned (second order).
        skew_45deg_deg (float | None): skew, the plate at 45° on the bed.
        bow_x_mm (float | None): bow across the width (sagitta over W).
        bow_y_mm (float | None): bow along the slope (sagitta over L).
        angle_deg (float | None): the angle between the families itself.
    """

    f_within_pct: float
    mismatch_pct: float | None
    square_sides_differ_mm: float | None
    skew_deg: float | None
    skew_45deg_deg: float | None
    bow_x_mm: float | None
    bow_y_mm: float | None
    angle_deg: float | None

    def to_dict(self) -> dict:
        """The row as JSON."""
        return asdict(self)


@dataclass(frozen=True)
class Tolerances:
    """The fabrication error budget of a design (the design JSON's
    ``tolerances`` block).

    Attributes:
        at_pose (Sensitivity): at the design's own pose.
        hold (tuple[Hold, ...]): per target of :data:`TARGETS_PCT`.
        vs_tilt (tuple[Sensitivity, ...]): the plate turned to each tilt.
        plate_width_mm (float): W, the bow across the width is over it.
        plate_length_mm (float): L, the bow along the slope is over it.
        square_mm (tuple[float, float] | None): the reference square's sides
            (NX, NY), or None.
        advice (dict): ``general``, ``print``, ``fdm``, ``laser`` (one paragraph
            each).
    """

    at_pose: Sensitivity
    hold: tuple[Hold, ...]
    vs_tilt: tuple[Sensitivity, ...]
    plate_width_mm: float
    plate_length_mm: float
    square_mm: tuple[float, float] | None
    advice: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``tolerances`` block of the design JSON."""
        return {
            "method": (
                "exact vanishing points for the angle and the affine errors; "
                "noise-free fitted lines and the calibrator's estimator for the "
                "bow (docs/tolerances.md)"
            ),
            "signs": (
                "mismatch = scale_x - scale_y (x longer: +); skew > 0: the printed "
                "axes meet at 90 deg - skew, acute at A; bow > 0: the middle toward "
                "the camera; positive values make f too large"
            ),
            "plate_width_mm": self.plate_width_mm,
            "plate_length_mm": self.plate_length_mm,
            "square_mm": None if self.square_mm is None else list(self.square_mm),
            "at_pose": self.at_pose.to_dict(),
            "hold": [h.to_dict() for h in self.hold],
            "vs_tilt": [r.to_dict() for r in self.vs_tilt],
            "advice": dict(self.advice),
        }


def fabrication_tolerances(design) -> Tolerances:
    """The fabrication error budget of ``design`` (see the module's docstring).

    Args:
        design (Design): the design.

    Returns:
        Tolerances: sensitivities at the pose and against tilt, the limits for
        0.1 %, 0.3 % and 1 % and the orientation advice.
    """
    T0 = np.asarray(design.T_cam_plate, dtype=float)
    tilts = sorted({*TILTS_DEG, round(float(design.beta_deg), 4)})
    poses = np.stack([T0] + [tilted_pose(design, b) for b in tilts])
    # the design's own tilt is its pose when it sits at the standard pose
    same = [i for i in range(1, len(poses)) if np.allclose(poses[i], T0, atol=1e-9)]
    todo = [i for i in range(len(poses)) if i not in same]
    bows = np.empty((len(poses), 2))
    bows[todo] = bow_slopes(design, poses[todo])
    bows[same] = bows[0]
    slopes = exact_slopes(design, poses)
    dfda = dfdalpha_rel(design, poses)
    rows = [
        _sensitivity(b, dfda[i], slopes[i], bows[i])
        for i, b in enumerate([float(design.beta_deg), *tilts])
    ]
    at_pose, rows = rows[0], tuple(rows[1:])
    try:
        sq = reference_square(design)
        square = (sq.side_x_mm, sq.side_y_mm)
    except InputError:  # a plate without room for a square
        square = None
    holds = _holds(design, T0, at_pose, square)
    tol = Tolerances(
        at_pose=at_pose,
        hold=holds,
        vs_tilt=rows,
        plate_width_mm=float(design.plate.width_mm),
        plate_length_mm=float(design.plate.length_mm),
        square_mm=square,
    )
    return replace(tol, advice=advice(tol))


def _holds(design, T0, at_pose: Sensitivity, square) -> tuple[Hold, ...]:
    lims = {
        k: exact_limits(design, T0, k, TARGETS_PCT)
        for k in ("mismatch", "skew", "skew45", "angle")
    }

    def linear(slope_pct):
        if slope_pct is None or slope_pct == 0:
            return [None] * len(TARGETS_PCT)
        return [t / abs(slope_pct) for t in TARGETS_PCT]

    bx, by = linear(at_pose.bow_x_pct_per_mm), linear(at_pose.bow_y_pct_per_mm)
    out = []
    for i, t in enumerate(TARGETS_PCT):
        mm = lims["mismatch"][i]
        out.append(
            Hold(
                f_within_pct=t,
                mismatch_pct=None if mm is None else 100 * mm,
                square_sides_differ_mm=None
                if mm is None or square is None
                else mm * square[0],
                skew_deg=_deg(lims["skew"][i]),
                skew_45deg_deg=_deg(lims["skew45"][i]),
                bow_x_mm=bx[i],
                bow_y_mm=by[i],
                angle_deg=_deg(lims["angle"][i]),
            )
        )
    return tuple(out)


def _deg(v):
    return None if v is None else math.degrees(v)


def predicted_shift_pct(sens: Sensitivity, error: PrintError) -> float | None:
    """The first-order Δf/f (% of f) of a print at the pose of ``sens`` (a row of
    the budget), every error's effect added with its sign.

    The print's in-plane part A = I + E acts through its strain S = (E + Eᵀ)/2
    (a rotation does nothing): S₁₁ − S₂₂ is an x/y mismatch along the plate's
    axes and 2 S₁₂ a skew with them aligned, whatever the bed angle (a skew at
    45° is a mismatch of σ along the plate's axes). So
    Δf/f = mismatch · (S₁₁ − S₂₂) + skew · 2 S₁₂ + bow_x h_x + bow_y h_y, with the
    row's sensitivities. None when one of them is unknown.
    """
    E = error.affine() - np.eye(2)
    a = float(E[0, 0] - E[1, 1])
    b = float(E[0, 1] + E[1, 0])
    parts = [
        (sens.mismatch_pct_per_pct, 100.0 * a),
        (sens.skew_pct_per_tenth_deg, b / math.radians(0.1)),
        (sens.bow_x_pct_per_mm, error.bow_x_mm),
        (sens.bow_y_pct_per_mm, error.bow_y_mm),
    ]
    if any(k is None and v != 0.0 for k, v in parts):
        return None
    return float(sum(k * v for k, v in parts if v != 0.0))


def _fmt(v, spec: str = ".2f", unit: str = "") -> str:
    """A number for the text, or "–" when it is not known."""
    return "–" if v is None else f"{v:{spec}}{unit}"


def _abs(v):
    return None if v is None else abs(v)


def advice(tol: Tolerances) -> dict:
    """The orientation advice that follows from the numbers (one paragraph per
    process and a general one)."""
    p, h = tol.at_pose, tol.hold[0]
    sq = tol.square_mm
    if sq is None:
        sides = ""
    elif sq[0] == sq[1]:
        sides = (
            f"; on the {sq[0]:g} mm reference square, AB and AD within "
            f"{_fmt(h.square_sides_differ_mm, '.2f', ' mm')} of each other"
        )
    else:
        sides = (
            f"; on the {sq[0]:g} x {sq[1]:g} mm reference rectangle, AB and "
            f"AD·{sq[0]:g}/{sq[1]:g} within "
            f"{_fmt(h.square_sides_differ_mm, '.2f', ' mm')} of each other"
        )
    flat = (
        f"within {_fmt(h.bow_x_mm, '.2f', ' mm')} across its "
        f"{tol.plate_width_mm:.0f} mm width"
    )
    general = (
        "Put the plate's axes along the machine's axes (turned 0° or 90°, never "
        "diagonally): the skew then drops out to second order "
        f"({_fmt(h.skew_deg, '.1f', '°')} of skew for 0.1 % of f) and only the x/y "
        f"scale mismatch counts, {_fmt(_abs(p.mismatch_pct_per_pct))} % of f per % "
        f"(0.1 % of f needs |εx − εy| ≤ {_fmt(h.mismatch_pct, '.3f', ' %')}{sides}); "
        "turned 90°, its effect changes sign. Turned 45°, the mismatch drops out "
        f"but the skew counts {_fmt(_abs(p.skew_45deg_pct_per_tenth_deg), '.3f')} % "
        "of f per 0.1°. No orientation is immune to both: measure the reference "
        f"square. A bow across the width moves f by "
        f"{_fmt(p.bow_x_pct_per_mm, '+.2f', ' %')} per mm and the square cannot see "
        f"it: for 0.1 % keep the plate flat {flat}."
    )
    return {
        "general": general,
        "print": (
            "On the paper: print pattern.pdf at 100 %, unrotated or turned by "
            "exactly 90°, on one sheet: a square measured across taped tiles "
            "measures the taping. The printer's feed and scan axes differ in "
            "scale, and paper swells more across its grain than along it: measure "
            "the square on the print as mounted. Film is steadier than paper. Mount "
            f"it flat, {flat}."
        ),
        "fdm": (
            "On the bed: keep the plate's x along the printer's X (or Y) as "
            "exported, and check that the slicer did not turn it by anything but "
            "90°; a bed-slinger's X and Y belts differ, which is the x/y mismatch. "
            "Warping is the bow, the largest risk: use a brim or an enclosure and "
            f"hold the plate flat in its pocket, {flat}."
        ),
        "laser": (
            "On the laser's sheet: engrave the plate with its x along the laser's X "
            "axis (a gantry). A galvo head distorts beyond an affine map, which the "
            "square's four readings only partly see. Measure the cut sheet's "
            "reference square first: if its sides differ by more than 0.2 mm, "
            "calibrate the axes' steps per mm before engraving the plate."
        ),
    }


def tolerance_lines(tol: Tolerances) -> list[str]:
    """The budget as text (the ``focalgrid design`` summary)."""
    p = tol.at_pose
    lines = [
        f"tolerances  f's shift at β = {p.tilt_deg:.2f}° (+: f too large; "
        "docs/tolerances.md)",
        f"  angle α            {_fmt(p.dfdalpha_pct_per_deg, '+.3f')} % per degree",
        f"  x/y mismatch       {_fmt(p.mismatch_pct_per_pct, '+.3f')} % per % "
        f"(plate at 45° on the bed: {_fmt(p.mismatch_45deg_pct_per_pct, '+.3f')})",
        f"  skew               {_fmt(p.skew_pct_per_tenth_deg, '+.4f')} % per 0.1° "
        f"(axes aligned; at 45°: {_fmt(p.skew_45deg_pct_per_tenth_deg, '+.3f')})",
        f"  bow across width   {_fmt(p.bow_x_pct_per_mm, '+.3f')} % per mm over "
        f"{tol.plate_width_mm:.0f} mm",
        f"  bow along slope    {_fmt(p.bow_y_pct_per_mm, '+.3f')} % per mm over "
        f"{tol.plate_length_mm:.0f} mm",
        "  for f within   mismatch (|X-Y| on the square)   skew  skew at 45°"
        "   bow x    bow y    α",
    ]
    for h in tol.hold:
        lines.append(
            f"  {h.f_within_pct:>6g} %      {_fmt(h.mismatch_pct, '6.3f')} % "
            f"({_fmt(h.square_sides_differ_mm, '5.2f')} mm)"
            f"               {_fmt(h.skew_deg, '4.1f')}°  "
            f"{_fmt(h.skew_45deg_deg, '6.3f')}°    {_fmt(h.bow_x_mm, '5.2f')} mm "
            f"{_fmt(h.bow_y_mm, '5.2f')} mm {_fmt(h.angle_deg, '5.3f')}°"
        )
    lines.append(
        "  against tilt β     " + " ".join(f"{r.tilt_deg:>6.1f}" for r in tol.vs_tilt)
    )
    for name, key, spec in (
        ("α (%/°)", "dfdalpha_pct_per_deg", "+6.2f"),
        ("mismatch (%/%)", "mismatch_pct_per_pct", "+6.2f"),
        ("skew 45° (%/.1°)", "skew_45deg_pct_per_tenth_deg", "+6.3f"),
        ("bow x (%/mm)", "bow_x_pct_per_mm", "+6.2f"),
        ("bow y (%/mm)", "bow_y_pct_per_mm", "+6.2f"),
    ):
        vals = [getattr(r, key) for r in tol.vs_tilt]
        lines.append(f"    {name:<17}" + " ".join(f"{_fmt(v, spec):>6}" for v in vals))
    wrap = textwrap.TextWrapper(width=88, subsequent_indent="    ")
    lines += wrap.wrap("advice  " + tol.advice["general"])
    for key in ("print", "fdm", "laser"):
        lines += wrap.wrap("  " + tol.advice[key])
    return lines


__all__ = [
    "TARGETS_PCT",
    "TILTS_DEG",
    "Hold",
    "Sensitivity",
    "Tolerances",
    "bow_slopes",
    "dfdalpha_rel",
    "exact_limits",
    "exact_shift",
    "exact_slopes",
    "fabrication_tolerances",
    "line_level_focal",
    "predicted_shift_pct",
    "tilted_pose",
    "tolerance_lines",
]
