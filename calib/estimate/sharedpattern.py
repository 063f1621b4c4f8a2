"""The print shared by several views: its error is one error, not one per view.

Every view of one print was solved with the same printed angle alpha (or, for a
board, the same printed cell), whose uncertainty (the reference square's
readings, or a process's default tolerance) is the same error in each. Treating
it as independent per view would shrink it by sqrt(N). :func:`.multiview.fuse_views`
therefore makes it one more shared unknown of the joint weighted least squares:

- the stroke grid (and a checkerboard's two families of edges): alpha, with
  each view's row (dg/df, sin alpha) of its constraint g = m.m' - cos alpha;
- a board fitted on every corner: the printed cell's (mismatch, skew) delta,
  with each view's row (1, -df_v/d(mismatch, skew)) of g = f - f_v - grad f_v .
  delta (first order about the cell it was fitted with);

and the prior (the readings or the default, N(alpha_p, sigma^2) or N(0, V)) is
one more pseudo-observation per parameter, on infinite degrees of freedom. When
the views cannot inform the parameter (rolls of the camera, one tilt), the
estimate reduces to the signed sum of the views' parts, never shrunk; views at
different tilts (or in-plane turns) measure it, and then the prior matters less.

``estimate_angle`` (``--angle estimate``) drops the prior: the views alone give
f and the angle (the cell's shape) with their covariance, and are refused when
they determine it no better than the tolerance they carry (:func:`separation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import InputError, NotObservableError

__all__ = ["PatternBlock", "pattern_blocks", "separation_message", "with_prior_on"]


@dataclass(frozen=True)
class PatternBlock:
    """One print's shared unknowns in the joint estimate.

    Attributes:
        kind (str): "angle" (alpha, radians; lines' views) or "cell" (a board's
            (mismatch, skew) offset from the cell it was fitted with).
        views (tuple[int, ...]): the views of that print.
        start (ndarray (k,)): the prior's mean (alpha_p, or zeros).
        prior_rows (ndarray (r, k)): each prior pseudo-observation's row (the
            whitened prior: unit variance each); none when estimated freely.
        tolerance (ndarray (k,)): the prior's standard deviation per parameter
            (the yardstick of :func:`separation`).
        base (tuple[float, ...]): the values the views were solved with (alpha_v;
            a board's (mismatch, skew)), for the report.
        prior_cov (ndarray (k, k)): the prior's covariance (the tolerance the
            views carry).
        free (tuple[bool, ...]): which parameters are estimated without a prior.
    """

    kind: str
    views: tuple[int, ...]
    start: np.ndarray
    prior_rows: np.ndarray
    tolerance: np.ndarray
    base: tuple[float, ...]
    prior_cov: np.ndarray
    free: tuple[bool, ...]

    @property
    def size(self) -> int:
        return len(self.start)


def _whitened(cov: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """Rows R with R^T R = cov^-1 on the parameters ``keep`` (all by default;
    the others are left free)."""
    cov = np.asarray(cov, dtype=float)
    k = cov.shape[0]
    keep = np.ones(k, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    idx = np.flatnonzero(keep)
    if len(idx) == 0:
        return np.zeros((0, k))
    sub = cov[np.ix_(idx, idx)]
    lam, vec = np.linalg.eigh(sub)
    rows = []
    for j in range(len(idx)):
        if lam[j] > 0:
            r = np.zeros(k)
            r[idx] = vec[:, j] / math.sqrt(lam[j])
            rows.append(r)
    return np.array(rows).reshape(-1, k)


def _angle_block(views, idx: list[int], estimate: bool) -> PatternBlock | None:
    """The lines' views' shared angle (None when exact and not estimated)."""
    angles = np.array([views[i].angle_rad for i in idx])
    stds = np.array([views[i].angle_std_rad for i in idx])
    if not (
        np.allclose(angles, angles[0], rtol=0, atol=1e-12)
        and np.allclose(stds, stds[0], rtol=1e-9, atol=0)
    ):
        raise InputError(
            "the views were solved with different angles or tolerances: one print's "
            "views share its angle (fuse views of one print, each with the same "
            "--as-built / --process)"
        )
    std = float(stds[0])
    if std <= 0 and not estimate:
        return None
    rows = np.zeros((0, 1)) if estimate else np.array([[1.0 / std]])
    return PatternBlock(
        "angle",
        tuple(idx),
        np.array([angles[0]]),
        rows,
        np.array([std]),
        (float(angles[0]),),
        np.array([[std * std]]),
        (bool(estimate),),
    )


def _cell_block(views, idx: list[int], estimate: bool) -> PatternBlock | None:
    """The boards' shared cell (mismatch, skew) offset (None when exact)."""
    have = [views[i].pattern_gradient_px is not None for i in idx]
    if not any(have):
        if estimate:
            raise InputError(
                "estimating a board's cell needs each view fitted with the cell's "
                "tolerance (a pattern that is not exact)"
            )
        return None
    if not all(have):
        raise InputError("some board views carry the cell's tolerance and some do not")
    covs = [np.asarray(views[i].pattern_cov, dtype=float) for i in idx]
    means = [np.asarray(views[i].pattern_mean, dtype=float) for i in idx]
    if not all(np.allclose(c, covs[0]) for c in covs) or not all(
        np.allclose(m, means[0], rtol=0, atol=1e-12) for m in means
    ):
        raise InputError(
            "the board views were fitted with different cells: one print's views "
            "share its cell (the same --as-built / --process for all)"
        )
    rows = np.zeros((0, 2)) if estimate else _whitened(covs[0])
    tol = np.sqrt(np.clip(np.diag(covs[0]), 0, None))
    return PatternBlock(
        "cell",
        tuple(idx),
        np.zeros(2),
        rows,
        tol,
        tuple(float(v) for v in means[0]),
        covs[0],
        (bool(estimate), bool(estimate)),
    )


def with_prior_on(block: PatternBlock, keep) -> PatternBlock:
    """The block with its prior on the parameters ``keep`` (the others free)."""
    from dataclasses import replace

    keep = np.asarray(keep, dtype=bool)
    return replace(
        block,
        prior_rows=_whitened(block.prior_cov, keep),
        free=tuple(bool(not k) for k in keep),
    )


def pattern_blocks(views, *, estimate: bool, one_print: bool) -> list[PatternBlock]:
    """The shared unknowns of the views' print(s): the lines' views share one
    angle, the boards one cell (a grid and a board are two prints).

    Raises:
        InputError: views of one print solved with different angles, or
            ``estimate`` without ``one_print``.
    """
    if estimate and not one_print:
        raise InputError("the angle is estimated from views of one print")
    if not one_print:
        return []
    lines = [i for i, v in enumerate(views) if not v.board]
    boards = [i for i, v in enumerate(views) if v.board]
    out = []
    if lines:
        b = _angle_block(views, lines, estimate)
        if b is not None:
            out.append(b)
    if boards:
        b = _cell_block(views, boards, estimate)
        if b is not None:
            out.append(b)
    if estimate:
        _check_estimable(views, out)
    return out


def _check_estimable(views, blocks: list[PatternBlock]) -> None:
    """Refuse ``estimate`` with too few views or without a tolerance to compare
    the estimate with."""
    for b in blocks:
        n = len(b.views)
        need = 2 if b.kind == "angle" else 3
        if n < need:
            what = "angle" if b.kind == "angle" else "cell's aspect and skew"
            raise NotObservableError(
                f"the {what} cannot be estimated from {n} view{'s' * (n != 1)} of "
                f"the print: each view gives one constraint, so f and the {what} "
                f"need at least {need} (3 or more recommended) views at different "
                "tilts, e.g. 35, 49 and 60 degrees"
            )
        if not np.all(b.tolerance > 0):
            raise InputError(
                "estimating the print's angle compares it with the tolerance the "
                "views carry: calibrate the views with the process's default (not "
                "exact)"
            )


def separation_message(views, block: PatternBlock, std: np.ndarray) -> str | None:
    """Why the views cannot separate f from the print's angle (cell): the
    estimate's standard deviation is no better than the tolerance the views
    carry (a process's default), so the views add nothing to assuming it; None
    when they separate it. The rule: an estimate worth reporting is one that
    beats the assumption it replaces.

    Args:
        views: the views.
        block (PatternBlock): the print's unknowns, estimated freely.
        std (ndarray (k,)): their standard deviations from the views.
    """
    bad = ~(np.asarray(std) < block.tolerance)
    if block.kind == "cell":
        bad = bad[:1]  # the aspect decides (an undetermined skew keeps its prior)
    if not np.any(bad):
        return None
    tilts = [views[i].tilt_deg() for i in block.views]
    spread = max(tilts) - min(tilts)
    if block.kind == "angle":
        est = f"the angle from them is +-{math.degrees(float(std[0])):.3g} deg"
        tol = f"+-{math.degrees(float(block.tolerance[0])):.3g} deg"
    else:
        est = f"the cell's aspect from them is +-{100 * float(std[0]):.3g} %"
        tol = f"+-{100 * float(block.tolerance[0]):.3g} %"
    why = (
        "their plates make about the same angle with the optical axis (tilts "
        + ", ".join(f"{t:.1f}" for t in tilts)
        + " deg), and rolling the camera about its axis does not change that"
        if spread < 10.0
        else "their tilts differ too little for their noise"
    )
    return (
        f"--angle estimate: the views cannot separate f from the print's "
        f"{'angle' if block.kind == 'angle' else 'cell'}: {est}, no better than "
        f"the print's tolerance {tol}: {why}; take views of the print at tilts at "
        "least 20 degrees apart (e.g. 35, 49 and 60) or turned in its plane, or "
        "measure the reference square (--as-built)"
    )
