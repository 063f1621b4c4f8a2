"""Synthetic images with known truth, for tests, the study and benchmarks:
exact renders of a design or a checkerboard and simulated line fits
(:mod:`.synthetic`), the image-formation chain of a camera (:mod:`.degrade`) and
renders through a distorting lens (:mod:`.lensrender`). Uses every room below it;
no stage of the calibrator uses it.
"""

from __future__ import annotations

from .degrade import Degradation, degrade, gradient_field, trial_rng
from .lensrender import LensModel, SourceFrame, render_through_lens, source_frame
from .synthetic import (
    optimal_grid_trials,
    path_traced,
    render_checkerboard,
    render_design_defocus,
)

__all__ = [
    "Degradation",
    "LensModel",
    "SourceFrame",
    "degrade",
    "gradient_field",
    "optimal_grid_trials",
    "path_traced",
    "render_checkerboard",
    "render_design_defocus",
    "render_through_lens",
    "source_frame",
    "trial_rng",
]
