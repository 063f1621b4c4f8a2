"""The paper's estimators and their extensions: N-vectors and V[n] (eq. 1-2,
:mod:`.nvector`), vanishing points by renormalization (eq. 4-9, :mod:`.vanishing`), f
and V[f] (eq. 10-14, :mod:`.focal`), kappa (eq. 3, :mod:`.kappa`), the robust focal
solver (:mod:`.solver`), the uncertainty budget (:mod:`.budget`), several views
(:mod:`.multiview`), the plumb-line distortion (:mod:`.plumbline`) and the theory of
the optimal grid (eq. 31-59, :mod:`.theory`). Uses ``core``, ``camera`` and
``grid``.
"""

from __future__ import annotations

from .budget import (
    MAX_RELATIVE_STD,
    UncertaintyBudget,
    add_independent_part,
    camera_variance,
    focal_per_radian,
    uncertainty_budget,
)
from .focal import (
    FocalEstimate,
    LineSet,
    estimate_focal,
    family_variance_shares,
    observability_denominator,
    predict_focal_std,
    renormalized_std,
)
from .kappa import KappaEstimate, KappaMethod, estimate_kappa
from .multiview import ViewObservation, fuse_views
from .nvector import CovarianceModel
from .plumbline import estimate_radial_distortion
from .solver import FocalSolution, FocalSolver, SolverOptions
from .theory import (
    ALPHA_STAR,
    ALPHA_STAR_DEG,
    BETA_STAR_DEG,
    THETA_STAR_DEG,
    inverse_variance_grid,
    normalised_variance,
    optimal_beta,
    optimal_grid_summary,
    theta_for_beta,
    variance_curve,
    variance_eq31,
)
from .vanishing import VanishingPoint, vanishing_point_px

__all__ = [
    "ALPHA_STAR",
    "ALPHA_STAR_DEG",
    "BETA_STAR_DEG",
    "MAX_RELATIVE_STD",
    "THETA_STAR_DEG",
    "CovarianceModel",
    "FocalEstimate",
    "FocalSolution",
    "FocalSolver",
    "KappaEstimate",
    "KappaMethod",
    "LineSet",
    "SolverOptions",
    "UncertaintyBudget",
    "VanishingPoint",
    "ViewObservation",
    "add_independent_part",
    "camera_variance",
    "estimate_focal",
    "estimate_kappa",
    "estimate_radial_distortion",
    "family_variance_shares",
    "focal_per_radian",
    "fuse_views",
    "inverse_variance_grid",
    "normalised_variance",
    "observability_denominator",
    "optimal_beta",
    "optimal_grid_summary",
    "predict_focal_std",
    "renormalized_std",
    "theta_for_beta",
    "uncertainty_budget",
    "vanishing_point_px",
    "variance_curve",
    "variance_eq31",
]
