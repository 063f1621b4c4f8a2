"""Several views, one answer: a joint focal length (and optionally the principal
point) from the vanishing points of several views.

Each view gives two vanishing points, N-vectors m, m' defined with its own f_v and
principal point c_v, with covariances V[m], V[m'] (eq. 8, rescaled as the view's
budget rescales them). For the unknowns theta = (f) or (f, cx, cy) the same image
points have the N-vectors

    m(theta) = N[K_theta^-1 K_v m],   K = [[f, 0, cx], [0, f, cy], [0, 0, 1]],

and the known angle alpha between the two scene directions is one constraint per
view:

    g_v(theta) = (m(theta), m'(theta)) - cos alpha = 0.

To first order V[g_v] = (m', J V[m] J^T m') + (m, J' V[m'] J'^T m) with J the
Jacobian of m(theta) in m. The joint estimate minimises sum_v g_v^2 / V[g_v]
(Gauss-Newton, the weights re-evaluated at every step). For one view it is that
view's f and V[f] = V[g] / (dg/df)^2 is eq. 14; for several it is the weighted
least-squares solution of the views' constraints, not an average of answers.

Its covariance is (J^T W J)^-1. Each V[g_v] is estimated from the view's lines
with the view's degrees of freedom; the joint ones follow by Welch-Satterthwaite.
Because the weights come from estimated variances, the estimate varies more than
(J^T W J)^-1 says: each parameter's variance is multiplied by Meier's (1953)
factor 1 + 4 sum_v s_v (1 - s_v) / nu_v (s_v: view v's share of that variance;
1 for one view or known variances).
The residual sum chi^2 = sum g_v^2 / V[g_v] tests whether the views agree with one
f (n - p degrees of freedom); each view's deleted residual flags the ones that do
not.

With the principal point unknown, each view constrains (f, cx, cy) to a surface:
for alpha = 90 deg the principal point lies on the circle (c - mid)^2 = |p - p'|^2
/ 4 - f^2 about the midpoint of the two vanishing points p, p'. Views whose
circles' centres are not collinear pin (f, cx, cy) down; views at one roll (the
vanishing points of all of them symmetric about one line through c) do not, which
shows as a near-singular normal matrix (see ``docs/multiview.md``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..core import InputError, NotObservableError, quantile
from .budget import MAX_RELATIVE_STD
from .sharedpattern import pattern_blocks, separation_message, with_prior_on

__all__ = [
    "JointCalibration",
    "JointPattern",
    "ViewObservation",
    "fuse_views",
]

#: Refuse a principal point whose weakest direction has a standard deviation
#: above this fraction of f.
MAX_PRINCIPAL_POINT_RELATIVE_STD = 0.02
#: Tail probability (family-wise, Bonferroni over the views) of the flag test.
FLAG_LEVEL = 0.05
#: A print's shared angle is looked for within this many degrees of the views'
#: (the design's, or the as-built readings'): 2 degrees is a 4 % difference of a
#: print's x and y scales, far beyond any printer, and beyond it the views'
#: constraints admit the degenerate solution f -> 0 at the image angle of the
#: families (90 degrees at the optimal pose), which views that disagree with one
#: f (a zoom) run to.
MAX_ANGLE_SHIFT_DEG = 2.0


@dataclass(frozen=True)
class ViewObservation:
    """One view's vanishing points as the joint estimate uses them.

    Attributes:
        m (ndarray (2, 3)): the two vanishing points' N-vectors (m_3 >= 0),
            defined with ``focal_px`` and ``principal_point``.
        cov (ndarray (2, 2... 3, 3)): their covariances, rescaled as the view's
            sigma of the lines is (noise levels, 1 / (1 - F')^2).
        focal_px (float): the view's own f_hat (defines ``m``).
        principal_point (tuple[float, float]): the view's (cx, cy).
        angle_rad (float): the angle between the two scene directions.
        std_px (float): the view's own sigma (all parts).
        extra_var_px2 (float): the view's own independent variance beyond the
            lines' (an estimated distortion's), in f (px^2).
        common_std_px (float): a part common to all views (a camera file's, a
            colour photo's allowances for its JPEG chroma and its sharpened
            demosaic: the same camera's, the same sign in every view), in f
            (px): not reduced by fusing.
        dof (float): degrees of freedom of the view's sigma.
        image_size (tuple[int, int] | None): (W, H).
        label (str): the view's name (file).
    """

    m: np.ndarray
    cov: np.ndarray
    focal_px: float
    principal_point: tuple[float, float]
    angle_rad: float
    std_px: float
    extra_var_px2: float = 0.0
    common_std_px: float = 0.0
    dof: float = math.inf
    image_size: tuple[int, int] | None = None
    label: str = ""
    #: A board fitted on every corner (:mod:`.board`) has no vanishing points of
    #: its own: its constraint is its f itself (g = f - f_view, V[g] = its
    #: variance), the first-order joint estimate when f is the only parameter the
    #: views share. ``m`` then holds the board's row and column directions (for
    #: the roll and tilt in messages), and it says nothing about the principal
    #: point.
    board: bool = False
    #: The print's angle's standard deviation (radians; the reference square's
    #: readings or a process's default tolerance): one error shared by every view
    #: of that print, never reduced by fusing (0: the pattern is exact).
    angle_std_rad: float = 0.0
    #: A board's df/d(mismatch, skew) of its printed cell (pixels per unit), the
    #: cell's (mismatch, skew) it was fitted with, and their covariance (2, 2).
    pattern_gradient_px: tuple[float, float] | None = None
    pattern_mean: tuple[float, float] = (0.0, 0.0)
    pattern_cov: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_calibration(cls, cal, label: str = "") -> ViewObservation:
        """From a :class:`~.pipeline.Calibration` (its ``vanishing`` and
        ``budget``)."""
        if cal.vanishing is None and getattr(cal, "board_fit", None) is not None:
            return cls._from_board(cal, label)
        if cal.vanishing is None:
            raise InputError("the calibration carries no vanishing points")
        infl = cal.variance_inflation
        m = np.array([np.asarray(v.m, dtype=float) for v in cal.vanishing])
        cov = np.array(
            [
                np.asarray(v.cov, dtype=float) * float(k) * float(cal.variance_factor)
                for v, k in zip(cal.vanishing, infl, strict=True)
            ]
        )
        pattern = getattr(cal, "pattern", None)
        return cls(
            m=m,
            cov=cov,
            focal_px=float(cal.focal_length_px),
            principal_point=tuple(float(c) for c in cal.principal_point_px),
            angle_rad=math.radians(cal.angle_deg),
            std_px=float(cal.std_px),
            extra_var_px2=float(cal.std_distortion_px) ** 2,
            common_std_px=math.hypot(float(cal.std_camera_px), _colour_part_px(cal)),
            dof=_dof_without_pattern(cal),
            angle_std_rad=0.0
            if pattern is None
            else math.radians(float(pattern.angle_std_deg)),
            image_size=tuple(int(v) for v in cal.image_size),
            label=label,
        )

    @classmethod
    def from_estimate(
        cls,
        est,
        principal_point,
        angle_rad: float,
        *,
        levels=(1.0, 1.0),
        dof: float = math.inf,
        image_size=None,
        label: str = "",
        angle_std_rad: float = 0.0,
    ) -> ViewObservation:
        """From an unbatched :class:`~.focal.FocalEstimate` (line-level
        simulations), each V[m] times its family's noise ``levels``;
        ``angle_std_rad``: the print's angle's tolerance."""
        from .focal import focal_variance

        m = np.array([np.asarray(v.m, dtype=float) for v in est.vanishing])
        cov = np.array(
            [
                np.asarray(v.cov, dtype=float) * float(k)
                for v, k in zip(est.vanishing, levels, strict=True)
            ]
        )
        f = float(est.focal_length_px)
        var = float(focal_variance(m[0], cov[0], m[1], cov[1], f, angle_rad))
        return cls(
            m=m,
            cov=cov,
            focal_px=f,
            principal_point=tuple(float(c) for c in principal_point),
            angle_rad=float(angle_rad),
            std_px=math.sqrt(var),
            dof=float(dof),
            image_size=image_size,
            label=label,
            angle_std_rad=float(angle_std_rad),
        )

    @classmethod
    def _from_board(cls, cal, label: str) -> ViewObservation:
        rot = np.asarray(cal.board_fit.rotation, dtype=float)
        common = float(cal.std_camera_px)
        pat = float(getattr(cal, "std_pattern_px", 0.0))
        own = max(float(cal.std_px) ** 2 - common**2 - pat**2, 0.0)
        pattern = getattr(cal, "pattern", None)
        extra = {}
        if pattern is not None and pattern.gradient_px is not None:
            shape = pattern.shape
            extra = {
                "pattern_gradient_px": tuple(float(v) for v in pattern.gradient_px),
                "pattern_mean": (float(shape.mismatch), float(shape.skew_rad)),
                "pattern_cov": np.asarray(shape.cov, dtype=float),
            }
        return cls(
            m=np.array([rot[:, 0], rot[:, 1]]),
            cov=np.zeros((2, 3, 3)),
            focal_px=float(cal.focal_length_px),
            principal_point=tuple(float(c) for c in cal.principal_point_px),
            angle_rad=math.radians(cal.angle_deg),
            std_px=float(cal.std_px),
            extra_var_px2=own,
            common_std_px=common,
            dof=_dof_without_pattern(cal),
            image_size=tuple(int(v) for v in cal.image_size),
            label=label,
            board=True,
            **extra,
        )

    def pattern_variance(self) -> float:
        """This view's pattern part of V[g] if its print were its own (the
        views of different prints)."""
        if self.board:
            if self.pattern_gradient_px is None or self.pattern_cov is None:
                return 0.0
            g = np.asarray(self.pattern_gradient_px)
            return float(g @ self.pattern_cov @ g)
        return (math.sin(self.angle_rad) * self.angle_std_rad) ** 2

    def constraint(self, f: float, c) -> tuple[float, float, np.ndarray]:
        """g(theta), V[g] and dg/d(f, cx, cy) at the focal length ``f`` and the
        principal point ``c``."""
        if self.board:
            return f - self.focal_px, self.extra_var_px2, np.array([1.0, 0.0, 0.0])
        fv = self.focal_px
        cxv, cyv = self.principal_point
        cx, cy = float(c[0]), float(c[1])
        ms, js, ds = [], [], []
        for m in self.m:
            q = np.array([fv * m[0] + cxv * m[2], fv * m[1] + cyv * m[2], m[2]])
            h = np.array([(q[0] - cx * q[2]) / f, (q[1] - cy * q[2]) / f, q[2]])
            nh = float(np.linalg.norm(h))
            mt = h / nh
            proj = (np.eye(3) - np.outer(mt, mt)) / nh
            # dh/dm = K_theta^-1 K_v
            a = np.array(
                [
                    [fv / f, 0.0, (cxv - cx) / f],
                    [0.0, fv / f, (cyv - cy) / f],
                    [0.0, 0.0, 1.0],
                ]
            )
            dh = np.array(
                [
                    [-h[0] / f, -q[2] / f, 0.0],
                    [-h[1] / f, 0.0, -q[2] / f],
                    [0.0, 0.0, 0.0],
                ]
            )
            ms.append(mt)
            js.append(proj @ a)
            ds.append(proj @ dh)
        m1, m2 = ms
        g = float(m1 @ m2) - math.cos(self.angle_rad)
        grad = m2 @ ds[0] + m1 @ ds[1]
        var = float(
            m2 @ js[0] @ self.cov[0] @ js[0].T @ m2
            + m1 @ js[1] @ self.cov[1] @ js[1].T @ m1
        )
        var += self.extra_var_px2 * float(grad[0]) ** 2
        return g, var, grad

    def roll_deg(self) -> float:
        """Direction of the plate's tilt in the image (the plate normal
        m x m' projected; degrees, modulo 180)."""
        n = np.cross(self.m[0], self.m[1])
        return math.degrees(math.atan2(float(n[1]), float(n[0]))) % 180.0

    def tilt_deg(self) -> float:
        """Angle between the plate's normal and the optical axis (degrees)."""
        n = np.cross(self.m[0], self.m[1])
        nn = float(np.linalg.norm(n))
        return math.degrees(math.acos(min(1.0, abs(float(n[2])) / nn))) if nn else 0.0


@dataclass(frozen=True)
class JointPattern:
    """The print's angle (and a board's cell) in the joint estimate.

    Attributes:
        angle_deg (float): the angle between the families (a board: between its
            cells' edges) the joint estimate holds.
        angle_std_deg (float): its standard deviation (0: fixed, an exact
            pattern).
        angle_dof (float): its degrees of freedom.
        shared (bool): a shared unknown of the views (its prior the tolerance the
            views carry); False: fixed at the views' angle.
        estimated (bool): estimated from the views alone (no prior).
        cell_mismatch (float | None): a board's printed cell: x/y mismatch.
        cell_mismatch_std (float): its standard deviation.
        cell_skew_deg (float | None): its skew (degrees).
        cell_skew_std_deg (float): its standard deviation.
        cell_dof (tuple[float, float]): their degrees of freedom.
        cell_estimated (tuple[bool, bool]): which of the two the views estimated
            without a prior.
        focal_correlation (float): the correlation of f with the angle (a
            board: with the cell's mismatch); 0 when fixed.
    """

    angle_deg: float
    angle_std_deg: float = 0.0
    angle_dof: float = math.inf
    shared: bool = False
    estimated: bool = False
    cell_mismatch: float | None = None
    cell_mismatch_std: float = 0.0
    cell_skew_deg: float | None = None
    cell_skew_std_deg: float = 0.0
    cell_dof: tuple[float, float] = (math.inf, math.inf)
    cell_estimated: tuple[bool, bool] = (False, False)
    focal_correlation: float = 0.0

    def interval(self, confidence: float) -> tuple[float, float]:
        """angle -+ t sigma (degrees)."""
        z = quantile(confidence, self.angle_dof)
        return (
            self.angle_deg - z * self.angle_std_deg,
            self.angle_deg + z * self.angle_std_deg,
        )

    def to_dict(self, confidence: float) -> dict:
        out = {
            "angle_deg": _num(self.angle_deg),
            "angle_std_deg": float(self.angle_std_deg),
            "angle_dof": _num(self.angle_dof),
            "angle_ci_deg": [_num(v) for v in self.interval(confidence)],
            "shared": bool(self.shared),
            "estimated": bool(self.estimated),
            "focal_correlation": float(self.focal_correlation),
        }
        if self.cell_mismatch is not None:
            z = [quantile(confidence, d) for d in self.cell_dof]
            out["cell"] = {
                "mismatch": float(self.cell_mismatch),
                "mismatch_std": float(self.cell_mismatch_std),
                "mismatch_ci": [
                    float(self.cell_mismatch - z[0] * self.cell_mismatch_std),
                    float(self.cell_mismatch + z[0] * self.cell_mismatch_std),
                ],
                "skew_deg": float(self.cell_skew_deg),
                "skew_std_deg": float(self.cell_skew_std_deg),
                "skew_ci_deg": [
                    float(self.cell_skew_deg - z[1] * self.cell_skew_std_deg),
                    float(self.cell_skew_deg + z[1] * self.cell_skew_std_deg),
                ],
                "estimated": [bool(v) for v in self.cell_estimated],
            }
        return out


@dataclass(frozen=True)
class JointCalibration:
    """The result of :func:`fuse_views`.

    Attributes:
        focal_length_px (float): the joint f_hat.
        std_px (float): its sigma (the views' independent parts fused, plus a
            part common to all views).
        dof (float): degrees of freedom of ``std_px`` (Welch-Satterthwaite).
        confidence (float): level of ``ci_px``.
        ci_px (tuple[float, float]): f_hat -+ t sigma at ``confidence``.
        n_views (int): views fused.
        chi2 (float): sum of the squared standardised residuals.
        chi2_dof (int): n_views minus the unknowns.
        p_value (float | None): P(chi^2 >= observed) (None without dof).
        residuals (list[float]): each view's deleted (studentised) residual.
        flagged (list[int]): indices of the views that disagree with the others
            beyond their uncertainty.
        labels (list[str]): the views' names.
        principal_point_px (tuple[float, float]): the principal point used (the
            estimate when ``principal_point_estimated``; else the first view's).
        principal_point_std_px (tuple[float, float] | None): its sigmas when
            estimated.
        principal_point_estimated (bool): whether (cx, cy) were estimated.
        covariance (ndarray (p, p)): of (f) or (f, cx, cy).
        view_focal_px (list[float]): each view's own f (for the report).
        view_std_px (list[float]): each view's own sigma.
        iterations (int): Gauss-Newton steps.
        std_pattern_px (float): the part of ``std_px`` from the print's
            tolerance (its prior; one error shared by the views, not reduced by
            fusing; 0 for an exact pattern or with ``estimate_angle``).
        pattern (JointPattern): the print's angle (a board's cell) as the joint
            estimate holds it (``angle_ci_deg``, ``angle_ci95_deg``).
    """

    focal_length_px: float
    std_px: float
    dof: float
    confidence: float
    ci_px: tuple[float, float]
    n_views: int
    chi2: float
    chi2_dof: int
    p_value: float | None
    residuals: list[float]
    flagged: list[int]
    labels: list[str]
    principal_point_px: tuple[float, float]
    principal_point_std_px: tuple[float, float] | None
    principal_point_estimated: bool
    covariance: np.ndarray = field(repr=False)
    view_focal_px: list[float] = field(default_factory=list)
    view_std_px: list[float] = field(default_factory=list)
    principal_point_dof: tuple[float, float] | None = None
    iterations: int = 0
    std_pattern_px: float = 0.0
    pattern: JointPattern = field(default_factory=lambda: JointPattern(math.nan))

    @property
    def angle_ci_deg(self) -> tuple[float, float]:
        """The print's angle -+ t sigma at ``confidence``."""
        return self.pattern.interval(self.confidence)

    @property
    def angle_ci95_deg(self) -> tuple[float, float]:
        """The print's angle -+ t_0.975 sigma."""
        return self.pattern.interval(0.95)

    @property
    def ci95_px(self) -> tuple[float, float]:
        """f_hat -+ t_0.975(dof) sigma."""
        z = quantile(0.95, self.dof)
        return (
            self.focal_length_px - z * self.std_px,
            self.focal_length_px + z * self.std_px,
        )

    @property
    def birge_ratio(self) -> float:
        """max(1, sqrt(chi^2 / dof)): how much wider the views' scatter is than
        their sigmas say (1 without dof)."""
        if self.chi2_dof <= 0:
            return 1.0
        return max(1.0, math.sqrt(self.chi2 / self.chi2_dof))

    @property
    def ci95_scaled_px(self) -> tuple[float, float]:
        """f_hat -+ t_0.975(chi2_dof) sigma times :attr:`birge_ratio`: the
        interval when the views' scatter, not their sigmas, is trusted (only
        differs when they disagree)."""
        r = self.birge_ratio
        if r <= 1.0:
            return self.ci95_px
        z = quantile(0.95, self.chi2_dof)
        s = self.std_px * r
        return (self.focal_length_px - z * s, self.focal_length_px + z * s)

    @property
    def principal_point_ci95_px(self) -> list[tuple[float, float]] | None:
        """cx, cy -+ t_0.975 sigma when estimated."""
        if self.principal_point_std_px is None:
            return None
        out = []
        for c, s, d in zip(
            self.principal_point_px,
            self.principal_point_std_px,
            self.principal_point_dof,
            strict=True,
        ):
            z = quantile(0.95, d)
            out.append((c - z * s, c + z * s))
        return out

    def to_dict(self) -> dict:
        """The ``joint`` object of ``--json``."""
        out = {
            "focal_length_px": float(self.focal_length_px),
            "std_px": float(self.std_px),
            "ci95_px": [float(v) for v in self.ci95_px],
            "ci_px": [float(v) for v in self.ci_px],
            "confidence": float(self.confidence),
            "dof": _num(self.dof),
            "n_views": int(self.n_views),
            "chi2": float(self.chi2),
            "chi2_dof": int(self.chi2_dof),
            "p_value": None if self.p_value is None else float(self.p_value),
            "birge_ratio": float(self.birge_ratio),
            "ci95_scaled_px": [float(v) for v in self.ci95_scaled_px],
            "residuals": [_num(r) for r in self.residuals],
            "flagged": [self.labels[i] or i for i in self.flagged],
            "views": list(self.labels),
            "principal_point_estimated": bool(self.principal_point_estimated),
            "std_pattern_px": float(self.std_pattern_px),
            "angle_deg": _num(self.pattern.angle_deg),
            "angle_std_deg": float(self.pattern.angle_std_deg),
            "angle_ci_deg": [_num(v) for v in self.angle_ci_deg],
            "angle_ci95_deg": [_num(v) for v in self.angle_ci95_deg],
            "pattern": self.pattern.to_dict(self.confidence),
        }
        if self.principal_point_estimated:
            out["principal_point_px"] = [float(v) for v in self.principal_point_px]
            out["principal_point_std_px"] = [
                float(v) for v in self.principal_point_std_px
            ]
            out["principal_point_ci95_px"] = [
                [float(a), float(b)] for a, b in self.principal_point_ci95_px
            ]
            out["covariance"] = [[float(v) for v in r] for r in self.covariance]
        return out


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _colour_part_px(cal) -> float:
    """A colour photo's allowances (px of f): the relative ``chroma_std`` and
    ``sites_std`` of the colour report the calibration carries (its JPEG chroma
    and its sharpened demosaic), 0 for any other view."""
    rep = getattr(cal, "colour", None)
    if rep is None:
        return 0.0
    rel = math.hypot(getattr(rep, "chroma_std", 0.0), getattr(rep, "sites_std", 0.0))
    return float(cal.focal_length_px) * rel


def _dof_without_pattern(cal) -> float:
    """The degrees of freedom of a view's sigma without its pattern part (which
    has infinite degrees of freedom: Welch-Satterthwaite's denominator is the
    same without it)."""
    dof = float(cal.dof)
    pat = float(getattr(cal, "std_pattern_px", 0.0))
    std = float(cal.std_px)
    if not (pat > 0 and math.isfinite(dof) and std > 0):
        return dof
    rest = max(std * std - pat * pat, 0.0)
    return dof * (rest / (std * std)) ** 2


def fuse_views(
    views: Sequence[ViewObservation],
    *,
    estimate_principal_point: bool = False,
    confidence: float = 0.95,
    max_iterations: int = 100,
    estimate_angle: bool = False,
    one_print: bool = True,
) -> JointCalibration:
    """One f (and optionally one principal point) from several views.

    The pattern as made (:mod:`.sharedpattern`): views of one print share its
    error, so its angle (a board's cell) is one more shared unknown with the
    views' tolerance as its prior, and the pattern's part of sigma is never
    reduced by sqrt(N). Exact views (the library's default) have none.

    Args:
        views (Sequence[ViewObservation]): the views (at least one; three with
            ``estimate_principal_point``).
        estimate_principal_point (bool): estimate (cx, cy) common to all views
            (same image size) with f; else each view keeps its own principal
            point. Defaults to False.
        confidence (float): level of ``ci_px``. Defaults to 0.95.
        max_iterations (int): Gauss-Newton steps at most. Defaults to 100.
        estimate_angle (bool): estimate the print's angle (a board's cell aspect
            and skew) from the views alone, without the tolerance as a prior
            (``--angle estimate``); refused when the views cannot separate it
            from f. Defaults to False.
        one_print (bool): the views are of one print (its error shared); False:
            each view's pattern part is its own (views of different prints).
            Defaults to True.

    Returns:
        JointCalibration: the joint estimate, its covariance and the chi^2 test.

    Raises:
        InputError: no views, or views of different sizes with
            ``estimate_principal_point``, or views of one print solved with
            different angles.
        NotObservableError: the views cannot pin the principal point down, or
            (``estimate_angle``) cannot separate f from the angle (the message
            names the degeneracy).
    """
    views = list(views)
    _check_views(views, estimate_principal_point)
    blocks = pattern_blocks(views, estimate=estimate_angle, one_print=one_print)
    fit = _JointFit(views, estimate_principal_point, blocks, not one_print)
    theta, iterations, fit = _solve_separating(fit, max_iterations)
    g, var, jac, nu = fit.evaluate(theta)
    w = 1.0 / var
    normal = _normal_matrix(jac, w)
    _check_observable(
        views, normal, g, float(theta[0]), estimate_principal_point, fit.base
    )
    unc = _covariance(views, normal, jac, w, var, nu, fit.fixed_angle_std)
    test = _chi2_test(g, w, jac, nu, len(views))
    return _joint_result(views, theta, unc, test, confidence, iterations, fit)


def _solve_separating(fit: _JointFit, max_iterations: int):
    """Solve; with a freely estimated angle (cell), refuse views that cannot
    separate it from f, and keep an undetermined board skew at its prior."""
    theta, iterations = fit.solve(max_iterations)
    if fit.at_bound(theta):
        free = [k for k, b in enumerate(fit.blocks) if b.kind == "angle" and b.free[0]]
        if free:
            k = free[0]
            why = separation_message(fit.views, fit.blocks[k], fit.block_std(theta, k))
            raise NotObservableError(
                why
                or "--angle estimate: the views do not agree with one f and one "
                f"angle (the angle ran more than {MAX_ANGLE_SHIFT_DEG:g} degrees "
                "from the design's): are they of one print, through one lens at "
                "one zoom?"
            )
        fit = fit.without_angle()
        theta, iterations = fit.solve(max_iterations)
    for k, b in enumerate(fit.blocks):
        if not any(b.free):
            continue
        std = fit.block_std(theta, k)
        if b.kind == "cell" and not std[1] < b.tolerance[1]:
            fit = fit.with_block(k, with_prior_on(b, [False, True]))
            theta, iterations = fit.solve(max_iterations)
            std = fit.block_std(theta, k)
        why = separation_message(fit.views, fit.blocks[k], std)
        if why is not None:
            raise NotObservableError(why)
    return theta, iterations, fit


def _check_views(views: list[ViewObservation], estimate_principal_point: bool):
    """Refuse no views, a view without a finite f or sigma, and views that cannot
    carry a principal point (of different sizes, or fewer than three)."""
    n = len(views)
    if n == 0:
        raise InputError("no views to fuse")
    for v in views:
        if not (
            math.isfinite(v.focal_px)
            and v.focal_px > 0
            and math.isfinite(v.std_px)
            and np.all(np.isfinite(v.m))
            and np.all(np.isfinite(v.cov))
        ):
            raise NotObservableError(
                f"f is not observable from the view {v.label or views.index(v)}: "
                "it has no finite f or sigma of its own"
            )
    if not estimate_principal_point:
        return
    sizes = {v.image_size for v in views}
    if len(sizes) > 1:
        raise InputError(
            f"the principal point is estimated for views of one size; got {sizes}"
        )
    if n < 3:
        raise NotObservableError(
            f"the principal point cannot be estimated from {n} view"
            f"{'s' if n > 1 else ''}: each view's two vanishing points give one "
            "constraint on (f, cx, cy), so at least 3 views with differently "
            "oriented plates are needed (roll the camera about its axis, or turn "
            "the rig, between views)"
        )


def _normal_matrix(jac: np.ndarray, w: np.ndarray) -> np.ndarray:
    """J^T W J."""
    return jac.T @ (w[:, None] * jac)


class _JointFit:
    """The weighted least squares of the views' constraints in theta = (f) or
    (f, cx, cy), then each print's shared unknowns (:mod:`.sharedpattern`),
    with their priors as pseudo-observations, minimised by Gauss-Newton with
    step halving."""

    def __init__(
        self,
        views: list[ViewObservation],
        estimate_principal_point: bool,
        blocks=(),
        independent_pattern: bool = False,
    ):
        self.views = views
        self.estimate_pp = estimate_principal_point
        self.base = 3 if estimate_principal_point else 1
        self.blocks = list(blocks)
        self.independent_pattern = independent_pattern
        self.offsets = []
        p = self.base
        for b in self.blocks:
            self.offsets.append(p)
            p += b.size
        self.p = p
        self.n_prior = sum(len(b.prior_rows) for b in self.blocks)
        #: the views' angle's tolerance when it is not a shared unknown but
        #: propagated (the views disagree: :meth:`without_angle`)
        self.fixed_angle_std = 0.0

    def with_block(self, k: int, block) -> _JointFit:
        """The same fit with block ``k`` replaced."""
        blocks = list(self.blocks)
        blocks[k] = block
        return _JointFit(self.views, self.estimate_pp, blocks, self.independent_pattern)

    def start(self) -> np.ndarray:
        """The inverse-variance weighted mean of the views' f (and their mean
        principal point), the shared unknowns at their priors."""
        fs = np.array([v.focal_px for v in self.views])
        ws = 1.0 / np.array([v.std_px for v in self.views]) ** 2
        f0 = float(np.sum(ws * fs) / np.sum(ws))
        c0 = np.mean([v.principal_point for v in self.views], axis=0)
        th = [f0, *c0] if self.estimate_pp else [f0]
        for b in self.blocks:
            th.extend(float(v) for v in b.start)
        return np.array(th)

    def _view_rows(self, th):
        """The views' g, V[g] and dg/dtheta."""
        n = len(self.views)
        g, var, jac = np.empty(n), np.empty(n), np.zeros((n, self.p))
        for i, v in enumerate(self.views):
            c = th[1:3] if self.estimate_pp else v.principal_point
            g[i], var[i], grad = v.constraint(float(th[0]), c)
            jac[i, : self.base] = grad[: self.base]
            if self.independent_pattern:
                var[i] += v.pattern_variance()
        for b, off in zip(self.blocks, self.offsets, strict=True):
            for i in b.views:
                v = self.views[i]
                if b.kind == "angle":
                    a = float(th[off])
                    g[i] += math.cos(v.angle_rad) - math.cos(a)
                    jac[i, off] = math.sin(a)
                else:
                    grad = np.asarray(v.pattern_gradient_px, dtype=float)
                    g[i] -= float(grad @ th[off : off + 2])
                    jac[i, off : off + 2] = -grad
        return g, var, jac

    def evaluate(self, th):
        """Every row's g, V[g], dg/dtheta and degrees of freedom: the views',
        then the priors' (infinite dof)."""
        g, var, jac = self._view_rows(th)
        nu = [v.dof for v in self.views]
        rows_g, rows_j = [], []
        for b, off in zip(self.blocks, self.offsets, strict=True):
            for r in b.prior_rows:
                row = np.zeros(self.p)
                row[off : off + b.size] = r
                rows_g.append(float(r @ (th[off : off + b.size] - b.start)))
                rows_j.append(row)
        if rows_g:
            g = np.concatenate([g, rows_g])
            var = np.concatenate([var, np.ones(len(rows_g))])
            jac = np.vstack([jac, rows_j])
            nu += [math.inf] * len(rows_g)
        return g, var, jac, np.array(nu, dtype=float)

    def cost(self, th) -> float:
        """sum g^2 / V[g] (inf for a non-positive f)."""
        if not th[0] > 0:
            return math.inf
        g, var, _, _ = self.evaluate(th)
        return float(np.sum(g * g / var))

    def gauss_newton_step(self, theta):
        """The Gauss-Newton step at ``theta`` (None when the normal matrix is
        singular)."""
        g, var, jac, _ = self.evaluate(theta)
        w = 1.0 / var
        try:
            return -np.linalg.solve(_normal_matrix(jac, w), jac.T @ (w * g))
        except np.linalg.LinAlgError:
            return None

    def block_std(self, theta, k: int) -> np.ndarray:
        """Block ``k``'s standard deviations at ``theta`` (inf where the normal
        matrix is singular)."""
        _, var, jac, _ = self.evaluate(theta)
        off, size = self.offsets[k], self.blocks[k].size
        try:
            cov = np.linalg.inv(_normal_matrix(jac, 1.0 / var))
        except np.linalg.LinAlgError:
            return np.full(size, math.inf)
        d = np.diag(cov)[off : off + size]
        return np.where(d > 0, np.sqrt(np.abs(d)), math.inf)

    def line_search(self, theta, step, s_now):
        """(lambda, theta + lambda step, its cost) for the first lambda = 1, 1/2,
        ... that does not raise the cost (None below 1e-6)."""
        lam = 1.0
        while lam > 1e-6:
            trial = self.bounded(theta + lam * step)
            s_try = self.cost(trial)
            if s_try <= s_now * (1 + 1e-12):
                return lam, trial, s_try
            lam *= 0.5
        return None

    def bounded(self, th) -> np.ndarray:
        """``th`` with each shared angle kept within :data:`MAX_ANGLE_SHIFT_DEG`
        of the views' angle."""
        th = np.array(th, dtype=float)
        bound = math.radians(MAX_ANGLE_SHIFT_DEG)
        for b, off in zip(self.blocks, self.offsets, strict=True):
            if b.kind == "angle":
                a0 = float(b.start[0])
                th[off] = min(max(th[off], a0 - bound), a0 + bound)
        return th

    def at_bound(self, th) -> bool:
        """Whether a shared angle ran to its bound (no minimum inside)."""
        bound = math.radians(MAX_ANGLE_SHIFT_DEG)
        return any(
            abs(float(th[off]) - float(b.start[0])) >= 0.99 * bound
            for b, off in zip(self.blocks, self.offsets, strict=True)
            if b.kind == "angle"
        )

    def without_angle(self) -> _JointFit:
        """The fit with the angle fixed at the views' (its tolerance then
        propagated, :func:`_covariance`)."""
        blocks = [b for b in self.blocks if b.kind != "angle"]
        fit = _JointFit(self.views, self.estimate_pp, blocks, self.independent_pattern)
        fit.fixed_angle_std = next(
            float(b.tolerance[0]) for b in self.blocks if b.kind == "angle"
        )
        return fit

    def solve(self, max_iterations: int) -> tuple[np.ndarray, int]:
        """theta_hat and the number of steps taken."""
        theta = self.start()
        it = 0
        s_now = self.cost(theta)
        for it in range(1, max_iterations + 1):  # noqa: B007
            step = self.gauss_newton_step(theta)
            if step is None:
                break
            found = self.line_search(theta, step, s_now)
            if found is None:
                break
            lam, theta, s_now = found
            if np.max(np.abs(lam * step[: self.base])) <= 1e-10 * theta[0] and (
                np.max(np.abs(lam * step[self.base :]), initial=0.0) <= 1e-13
            ):
                break
        return theta, it


def _check_observable(
    views, normal, g, f_hat: float, estimate_principal_point, base: int = 1
):
    """Refuse a joint estimate that is not finite, or a principal point whose
    weakest direction is looser than MAX_PRINCIPAL_POINT_RELATIVE_STD f (in the
    (f, cx, cy) block: ``base`` parameters before the print's)."""
    p = normal.shape[0]
    if not (np.all(np.isfinite(normal)) and np.all(np.isfinite(g)) and f_hat > 0):
        raise NotObservableError(
            _degeneracy(views, math.inf, np.full(base, math.nan), f_hat)
            if estimate_principal_point
            else "f is not observable from these views (no finite joint estimate)"
        )
    if not estimate_principal_point:
        return
    if p == base:
        lam_n, vec_n = np.linalg.eigh(normal)
        weakest = 1.0 / math.sqrt(lam_n[0]) if lam_n[0] > 0 else math.inf
        direction = vec_n[:, 0]
    else:
        try:
            block = np.linalg.inv(normal)[:base, :base]
            lam_c, vec_c = np.linalg.eigh(block)
            weakest = math.sqrt(lam_c[-1]) if lam_c[-1] > 0 else math.inf
            direction = vec_c[:, -1]
        except np.linalg.LinAlgError:
            weakest, direction = math.inf, np.full(base, math.nan)
    if not (
        math.isfinite(weakest) and weakest < MAX_PRINCIPAL_POINT_RELATIVE_STD * f_hat
    ):
        raise NotObservableError(_degeneracy(views, weakest, direction, f_hat))


@dataclass(frozen=True)
class _Uncertainty:
    """The joint estimate's covariance (Meier's factor applied), each
    parameter's degrees of freedom, sigma_f with the part common to all views,
    and sigma_f's part from the print's prior."""

    cov: np.ndarray
    dof: list[float]
    std: float
    std_pattern: float


def _covariance(
    views, normal, jac, w, var, nu, fixed_angle_std: float = 0.0
) -> _Uncertainty:
    """The covariance of theta_hat (Meier's factor applied), each parameter's
    degrees of freedom (Welch-Satterthwaite), sigma_f with the part common to
    all views, and the priors' part of sigma_f (the rows after the views'; or,
    the angle fixed, its tolerance ``fixed_angle_std`` propagated with the signed
    sum of the views' sensitivities: one error in all of them)."""
    p = normal.shape[0]
    n = len(views)
    cov = np.linalg.inv(normal)
    # theta_hat - theta = -B g to first order: B's rows give each row's share
    b = cov @ (jac.T * w)
    shares = b * b * var  # (p, rows): row i's part of Var[theta_k]
    dof = [_satterthwaite(shares[k], nu) for k in range(p)]
    meier = _meier_factor(shares, nu)
    scale = np.sqrt(meier)
    cov = cov * np.outer(scale, scale)
    shares = shares * meier[:, None]
    # a part common to all views (a camera file's) is not reduced by fusing:
    # at most the weighted sum of the views' parts (same sign)
    common = float(
        np.sum(
            np.abs(b[0, :n] * jac[:n, 0]) * np.array([v.common_std_px for v in views])
        )
    )
    var_f = float(cov[0, 0])
    std = math.sqrt(var_f + common**2)
    if common > 0:
        den = float(np.sum(shares[0] ** 2 / nu)) + common**4 / float(np.min(nu))
        dof[0] = (var_f + common**2) ** 2 / den if den > 0 else math.inf
    std_pattern = math.sqrt(max(float(np.sum(shares[0, n:])), 0.0))
    if fixed_angle_std > 0:
        # f_hat moves by -sum_v b_v dg_v/dalpha when the views' angle does
        sens = [math.sin(v.angle_rad) if not v.board else 0.0 for v in views]
        std_pattern = abs(float(np.sum(b[0, :n] * np.array(sens)))) * fixed_angle_std
        std, dof[0] = _with_part(std, dof[0], std_pattern)
    return _Uncertainty(cov, dof, std, std_pattern)


def _with_part(std: float, dof: float, part: float) -> tuple[float, float]:
    """sigma with one more part on infinite dof, and Welch-Satterthwaite's dof."""
    total = math.sqrt(std * std + part * part)
    if not math.isfinite(dof):
        return total, dof
    return total, dof * (total / std) ** 4 if std > 0 else math.inf


def _meier_factor(shares: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Per parameter, 1 + 4 sum s (1 - s) / nu (s: each view's share).

    The weights come from estimated variances, so the weighted estimate varies
    more than (J^T W J)^-1 says (Meier 1953, for the weighted mean); applied per
    parameter with its shares; 1 where it is not finite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = shares / shares.sum(axis=1, keepdims=True)
        meier = 1.0 + 4.0 * np.sum(
            np.where(np.isfinite(nu), frac * (1 - frac) / nu, 0.0), axis=1
        )
    return np.where(np.isfinite(meier), meier, 1.0)


def _chi2_test(
    g, w, jac, nu, n_views: int
) -> tuple[float, int, float | None, list, list[int]]:
    """chi^2, its degrees of freedom, its p-value, each view's deleted residual
    and the flagged views (the last three only with dof > 0); the rows after
    the first ``n_views`` are the priors'."""
    rows, p = jac.shape
    e = g * np.sqrt(w)
    chi2_val = float(np.sum(e * e))
    chi2_dof = rows - p
    p_value = None
    residuals = [math.nan] * n_views
    flagged: list[int] = []
    if chi2_dof > 0:
        from scipy.stats import chi2 as chi2_dist

        p_value = float(chi2_dist.sf(chi2_val, chi2_dof))
        residuals, flagged = _flag_views(g, w, jac, nu, n_views)
    return chi2_val, chi2_dof, p_value, residuals, flagged


def _joint_result(
    views, theta, unc: _Uncertainty, test, confidence: float, iterations: int, fit
) -> JointCalibration:
    """The :class:`JointCalibration` (refused when sigma_f is too large)."""
    cov, dof, std = unc.cov, unc.dof, unc.std
    chi2_val, chi2_dof, p_value, residuals, flagged = test
    f_hat = float(theta[0])
    estimate_principal_point = fit.estimate_pp
    z = quantile(confidence, dof[0])
    pp_std = pp_dof = None
    pp = tuple(float(c) for c in views[0].principal_point)
    if estimate_principal_point:
        pp = (float(theta[1]), float(theta[2]))
        pp_std = (math.sqrt(cov[1, 1]), math.sqrt(cov[2, 2]))
        pp_dof = (float(dof[1]), float(dof[2]))
    if not std < MAX_RELATIVE_STD * f_hat:
        raise NotObservableError(
            f"f is not observable from these views (relative uncertainty "
            f"{std / f_hat:.0%})"
        )
    return JointCalibration(
        focal_length_px=f_hat,
        std_px=std,
        dof=float(dof[0]),
        confidence=float(confidence),
        ci_px=(f_hat - z * std, f_hat + z * std),
        n_views=len(views),
        chi2=chi2_val,
        chi2_dof=chi2_dof,
        p_value=p_value,
        residuals=residuals,
        flagged=flagged,
        labels=[v.label for v in views],
        principal_point_px=pp,
        principal_point_std_px=pp_std,
        principal_point_estimated=bool(estimate_principal_point),
        covariance=cov,
        view_focal_px=[float(v.focal_px) for v in views],
        view_std_px=[float(v.std_px) for v in views],
        principal_point_dof=pp_dof,
        iterations=iterations,
        std_pattern_px=unc.std_pattern,
        pattern=_pattern_result(views, theta, unc, fit),
    )


def _pattern_result(views, theta, unc: _Uncertainty, fit) -> JointPattern:
    """The print's angle (a board's cell) as the joint estimate has it: shared
    and refined by the views, estimated freely, or fixed (exact)."""
    lines = [v for v in views if not v.board]
    angle = lines[0].angle_rad if lines else math.pi / 2
    # (an angle fixed at the views' because they disagree keeps its tolerance)
    out = JointPattern(
        angle_deg=math.degrees(angle), angle_std_deg=math.degrees(fit.fixed_angle_std)
    )
    for b, off in zip(fit.blocks, fit.offsets, strict=True):
        sl = slice(off, off + b.size)
        est = tuple(float(v) for v in theta[sl])
        std = tuple(math.sqrt(max(float(c), 0.0)) for c in np.diag(unc.cov)[sl])
        dof = tuple(float(d) for d in unc.dof[sl])
        c = unc.cov
        corr = (
            float(c[0, off] / math.sqrt(c[0, 0] * c[off, off]))
            if c[off, off] > 0
            else 0.0
        )
        out = replace(out, focal_correlation=corr)
        if b.kind == "angle":
            out = replace(
                out,
                angle_deg=math.degrees(est[0]),
                angle_std_deg=math.degrees(std[0]),
                angle_dof=dof[0],
                shared=True,
                estimated=b.free[0],
            )
        else:
            d = b.base[0] + est[0]
            s = b.base[1] + est[1]
            out = replace(
                out,
                cell_mismatch=d,
                cell_mismatch_std=std[0],
                cell_skew_deg=math.degrees(s),
                cell_skew_std_deg=math.degrees(std[1]),
                cell_dof=dof,
                cell_estimated=b.free,
                shared=True,
                estimated=out.estimated or b.free[0],
            )
            if not lines:
                # the cells' edges: 90 degrees less the skew
                out = replace(
                    out,
                    angle_deg=math.degrees(math.acos(s / math.sqrt(1 - d * d))),
                    angle_std_deg=math.degrees(std[1]),
                    angle_dof=dof[1],
                )
    return out


def _flag_views(g, w, jac, nu, n_views: int) -> tuple[list[float], list[int]]:
    """Each view's deleted residual (its constraint against the others' joint
    estimate, standardised; linearised at the joint estimate), and the views that
    disagree: the worst beyond the Bonferroni quantile is flagged and left out,
    and the test repeated on the rest, so that one bad view does not drag the
    others' residuals. Rows after the first ``n_views`` (the priors) are never
    flagged."""
    rows, p = jac.shape
    is_view = np.arange(rows) < n_views
    active = np.ones(rows, dtype=bool)
    flagged: list[int] = []
    residuals = [math.nan] * n_views
    first = True
    while active.sum() > p:
        ja, wa, ga = jac[active], w[active], g[active]
        normal = ja.T @ (wa[:, None] * ja)
        try:
            cov = np.linalg.inv(normal)
        except np.linalg.LinAlgError:
            break
        # the linearised estimate from the active views, and everyone's residual
        step = -cov @ (ja.T @ (wa * ga))
        e = (g + jac @ step) * np.sqrt(w)
        hat = w * np.einsum("ip,pq,iq->i", jac, cov, jac)
        t = np.full(rows, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            # active views: deleted residual e / sqrt(1 - h); left-out views: their
            # prediction error from the active ones, e / sqrt(1 + h)
            t = np.where(active, e / np.sqrt(1 - hat), e / np.sqrt(1 + hat))
        t = np.where(active & (hat >= 1 - 1e-9), np.nan, t)
        if first:
            residuals = [float(v) for v in t[:n_views]]
            first = False
        k = int((active & is_view).sum())
        z = np.array([quantile(1 - FLAG_LEVEL / k, v) for v in nu])
        score = np.where(active & is_view & np.isfinite(t), np.abs(t) / z, -np.inf)
        worst = int(np.argmax(score))
        if not score[worst] > 1:
            break
        flagged.append(worst)
        active[worst] = False
    return residuals, sorted(flagged)


def _satterthwaite(shares: np.ndarray, nu: np.ndarray) -> float:
    """(sum a)^2 / sum a^2 / nu (inf when every part is on infinite dof)."""
    den = float(np.sum(shares**2 / nu))
    total = float(np.sum(shares))
    return total**2 / den if den > 0 else math.inf


def _degeneracy(views, weakest: float, direction: np.ndarray, f: float) -> str:
    """The refusal's message: which degeneracy keeps (f, cx, cy) loose."""
    tilts = [v.tilt_deg() for v in views]
    rolls = np.array([v.roll_deg() for v in views])
    # the spread of the tilt directions modulo 180 degrees
    ang = np.radians(2 * rolls)
    spread = (
        math.degrees(
            max(
                abs(math.atan2(math.sin(a - b), math.cos(a - b)))
                for a in ang
                for b in ang
            )
        )
        / 2
    )
    loose = ", ".join(
        f"{name} {abs(float(d)):.2f}"
        for name, d in zip("f cx cy".split(), direction, strict=True)
    )
    head = (
        "the principal point cannot be estimated from these views: the joint "
        f"normal equations are (nearly) singular (sigma {weakest:.3g} px along "
        f"({loose}))"
    )
    if max(tilts) < 10.0:
        why = (
            "the plate is (nearly) parallel to the image in every view "
            f"(tilts {', '.join(f'{t:.1f}' for t in tilts)} degrees); incline it"
        )
    elif spread < 10.0:
        why = (
            "all rolls alike: the plate's tilt direction is the same in every "
            f"view (within {spread:.1f} degrees), so the vanishing points of every "
            "view are symmetric about one line through the principal point and "
            "the point may slide along the tangent there; roll the camera about "
            "its axis (e.g. 0, 60, 120 degrees) or turn the rig between views"
        )
    else:
        why = (
            "the views' constraints are nearly dependent (the midpoints of their "
            "vanishing-point pairs lie near one line); add views with other "
            "plate orientations"
        )
    del f
    return f"{head}: {why}"
