"""Step 5 of the pipeline: f and V[f] from the two families of fitted lines.

One object, :class:`FocalSolver`, gives the focal length and its variance for a
principal point and a lens distortion: the lines are undistorted and refitted
(if a distortion is given), kappa is estimated from the fitted lines
(:mod:`.kappa`), and :func:`.focal.estimate_focal` gives f by eq. 12 and V[f] by
eq. 14, iterated on the tentative f. A distortion normalised by the tentative f
(no ``reference_focal_px``) makes f the solution of f = F(f)
(:func:`.plumbline.solve_focal_fixed_point`), its variance scaled by
1 / (1 - F')^2. :meth:`FocalSolver.solve_robust` also peels off, one per family
and round, lines inconsistent with their family's vanishing point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..core import NotObservableError
from ..grid import RidgeLine
from .focal import FocalEstimate, LineSet, estimate_focal
from .kappa import KappaEstimate, KappaMethod, estimate_kappa
from .nvector import CovarianceModel, segment_nvectors

#: Families of lines: one list of fitted lines per family.
Families = Sequence[Sequence[RidgeLine]]


@dataclass(frozen=True)
class SolverOptions:
    """How f is solved for.

    Attributes:
        angle_rad (float): angle between the two families on the plate (radians,
            in (0, pi)).
        kappa_method (KappaMethod): the rule of the kappa that weights the line
            fits (eq. 2). Defaults to ``RESIDUAL`` (``RENORMALIZATION`` rescales
            afterwards, in :mod:`.budget`).
        covariance_model (CovarianceModel): V[n] model. Defaults to eq. 2.
        max_rounds (int): estimates at most in :meth:`FocalSolver.solve_robust`
            (outlier rounds). Defaults to 12.
    """

    angle_rad: float
    kappa_method: KappaMethod = KappaMethod.RESIDUAL
    covariance_model: CovarianceModel = CovarianceModel.PAPER
    max_rounds: int = 12


@dataclass(frozen=True)
class FocalSolution:
    """One estimate of f.

    Attributes:
        estimate (FocalEstimate): f_hat, V[f] (``variance_px2`` includes
            ``variance_factor``), the vanishing points and iterations.
        line_sets (tuple[LineSet, LineSet]): the line sets fitted.
        kappa (KappaEstimate): kappa from the lines actually fitted (the
            undistorted ones when a distortion is given).
        variance_factor (float): the factor V[f] was multiplied by:
            1 / (1 - F')^2 when the distortion is normalised by the tentative f,
            1 else.
        lines (list[list[RidgeLine]]): the fitted (undistorted) lines per family.
    """

    estimate: FocalEstimate
    line_sets: tuple[LineSet, LineSet]
    kappa: KappaEstimate
    variance_factor: float
    lines: list[list[RidgeLine]] = field(repr=False)

    @property
    def focal_length_px(self) -> float:
        """f_hat (pixels; NaN when there is none)."""
        return float(self.estimate.focal_length_px)


@dataclass(frozen=True)
class RobustSolution:
    """The result of :meth:`FocalSolver.solve_robust`.

    Attributes:
        solution (FocalSolution): the last estimate.
        families (list[list[RidgeLine]]): the lines kept per family (image fits).
        rejected (list[ndarray (k, 2, 2)]): the extents of the lines dropped, one
            array per dropped batch (pixels).
        distortion (object | None): the distortion of the last estimate (refitted
            after each round by ``refit_distortion``, if given).
    """

    solution: FocalSolution
    families: list[list[RidgeLine]] = field(repr=False)
    rejected: list[np.ndarray] = field(repr=False)
    distortion: object | None = None


def line_sets(families: Families) -> tuple[LineSet, LineSet]:
    """The two families as :class:`~.focal.LineSet` (midpoints, directions,
    lengths and the lengths the points cover)."""
    out = []
    for f in families:
        out.append(
            LineSet(
                np.array([ln.midpoint for ln in f]),
                np.array([ln.direction for ln in f]),
                np.array([ln.length for ln in f]),
                offset_lengths=np.array([len(ln.points) / ln.density for ln in f]),
            )
        )
    return out[0], out[1]


class FocalSolver:
    """f and V[f] from fixed lines, for any principal point and distortion.

    Args:
        options (SolverOptions): the angle, the kappa rule and the V[n] model.
    """

    def __init__(self, options: SolverOptions) -> None:
        self.options = options

    def solve(
        self,
        families: Families,
        principal_point: tuple[float, float],
        initial_focal_px: float,
        distortion=None,
    ) -> FocalSolution:
        """Lines -> [undistort and refit] -> kappa -> f (eq. 12) and V[f] (eq. 14).

        Args:
            families (Families): the image's fitted lines per family.
            principal_point (tuple[float, float]): (cx, cy) pixels.
            initial_focal_px (float): the starting f (pixels).
            distortion (object | None): lens distortion with ``undistort_points``
                (e.g. :class:`~.distortion.Distortion`). Defaults to None.

        Returns:
            FocalSolution: the estimate (f_hat NaN when no fixed point is found).
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._solve(families, principal_point, initial_focal_px, distortion)

    def focal_px(
        self,
        families: Families,
        principal_point: tuple[float, float],
        initial_focal_px: float,
        distortion=None,
    ) -> float:
        """f_hat alone (pixels) of :meth:`solve` (for finite differences)."""
        sol = self.solve(families, principal_point, initial_focal_px, distortion)
        return float(sol.estimate.focal_length_px)

    def _fit(self, lines, pp, f_init):
        o = self.options
        lines = [list(lines[0]), list(lines[1])]
        kest = estimate_kappa(lines[0] + lines[1], o.kappa_method)
        sets = line_sets(lines)
        est = estimate_focal(
            sets,
            angle_rad=o.angle_rad,
            principal_point=pp,
            kappa=kest.kappa,
            initial_focal_px=f_init,
            covariance_model=o.covariance_model,
        )
        return est, sets, kest, lines

    def _solve(self, fams, pp, f0, distortion) -> FocalSolution:
        from ..grid import refit_lines
        from .plumbline import solve_focal_fixed_point

        if distortion is None:
            est, sets, kest, lines = self._fit(fams, pp, f0)
            return FocalSolution(est, sets, kest, 1.0, lines)

        flat = [ln for fam in fams for ln in fam]
        stacked = np.concatenate([ln.points for ln in flat])
        splits = np.cumsum([len(ln.points) for ln in flat])[:-1]

        def undistorted(f):
            # one vectorised call for all the points, then a refit per line
            und = np.split(distortion.undistort_points(stacked, f, pp), splits)
            lines = refit_lines(flat, und)
            # (a line left with < 5 points keeps its fit; the families stay
            # aligned with ``fams`` for the outlier test)
            lines = [
                ln if ln is not None else old.refit(u)
                for ln, old, u in zip(lines, flat, und, strict=True)
            ]
            n0 = len(fams[0])
            return [lines[:n0], lines[n0:]]

        if getattr(distortion, "reference_focal_px", None) is not None:
            # a fixed map in pixels: undistort once
            est, sets, kest, lines = self._fit(undistorted(f0), pp, f0)
            return FocalSolution(est, sets, kest, 1.0, lines)
        # normalised by the tentative f: solve f = F(f)
        calls = [0]

        def F(f):
            if not (math.isfinite(f) and f > 0):
                return math.nan
            e = self._fit(undistorted(f), pp, f)[0]
            calls[0] += e.iterations
            return float(e.focal_length_px)

        try:
            f, slope = solve_focal_fixed_point(F, f0)
        except NotObservableError:
            f, slope = f0, math.nan
        est, sets, kest, lines = self._fit(undistorted(f), pp, f)
        amp = 1.0 / (1.0 - slope) ** 2 if math.isfinite(slope) else math.inf
        est = replace(
            est,
            iterations=est.iterations + calls[0],
            variance_px2=np.asarray(est.variance_px2) * amp,
        )
        if not math.isfinite(slope):
            est = replace(est, focal_length_px=np.asarray(math.nan))
        return FocalSolution(est, sets, kest, amp, lines)

    def solve_robust(
        self,
        families: Families,
        principal_point: tuple[float, float],
        initial_focal_px: float,
        distortion=None,
        *,
        refit_distortion: Callable[[list[list[RidgeLine]], object], object]
        | None = None,
    ) -> RobustSolution:
        """:meth:`solve`, then drop the worst line of each family if it is
        inconsistent with its vanishing point (:func:`outlying_lines`; a family
        keeps >= 3) and repeat, warm-started, until nothing is dropped or
        ``max_rounds`` estimates are made.

        Args:
            families (Families): the image's fitted lines per family.
            principal_point (tuple[float, float]): (cx, cy) pixels.
            initial_focal_px (float): the first starting f (pixels).
            distortion (object | None): lens distortion. Defaults to None.
            refit_distortion (callable | None): (kept lines, distortion) -> the
                distortion re-estimated from them, after a round that dropped
                lines. Defaults to None (the distortion stays).

        Returns:
            RobustSolution: the last estimate, the lines kept and dropped.
        """
        fams = [list(f) for f in families]
        rejected: list[np.ndarray] = []
        pp = principal_point
        sol = None
        max_rounds = self.options.max_rounds
        for _round in range(max_rounds):
            f_start = initial_focal_px
            if sol is not None and math.isfinite(sol.focal_length_px):
                f_start = sol.focal_length_px  # warm start after peeling a line
            sol = self.solve(fams, pp, f_start, distortion)
            if _round == max_rounds - 1:
                break
            # drop lines inconsistent with their vanishing point, then repeat
            changed = False
            for k in range(2):
                bad = outlying_lines(sol.line_sets[k], sol.estimate, k, pp)
                if bad.any() and len(fams[k]) - bad.sum() >= 3:
                    rejected.append(
                        np.array([fams[k][i].extent for i in np.flatnonzero(bad)])
                    )
                    fams[k] = [ln for ln, b in zip(fams[k], bad, strict=True) if not b]
                    changed = True
            if not changed:
                break
            if refit_distortion is not None:
                distortion = refit_distortion(fams, distortion)
        assert sol is not None
        return RobustSolution(sol, fams, rejected, distortion)


def outlying_lines(
    sets: LineSet, est: FocalEstimate, k: int, principal_point
) -> np.ndarray:
    """The worst line of family ``k`` if its deleted residual (from the vanishing
    point fitted to the other lines) is beyond 4 robust sigmas (chi-square, 1 dof);
    one line per call, so that several outliers are peeled off one by one.

    Args:
        sets (LineSet): the family's fitted lines.
        est (FocalEstimate): the estimate they gave.
        k (int): the family (0 or 1).
        principal_point (tuple[float, float]): (cx, cy) pixels.

    Returns:
        ndarray (n,) bool: True for the line to drop (none if < 5 lines).
    """
    vp = est.vanishing[k]
    f = float(est.focal_length_px)
    out = np.zeros(len(sets.lengths), dtype=bool)
    if not math.isfinite(f) or len(out) < 5:
        return out
    n = segment_nvectors(sets.midpoints, sets.directions, f, principal_point)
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
