"""The optimal pattern for a camera (section 9): the design and its JSON
(:mod:`.design`), the lens's depth of field and diffraction (:mod:`.optics`), the
figures (:mod:`.plots`), the pattern as made (:mod:`.asmade`: the print's error model
and the reference square) and its fabrication error budget (:mod:`.tolerances`).
Uses ``core``, ``camera``, ``grid`` and ``estimate``.
"""

from __future__ import annotations

from .asmade import (
    PrintError,
    ReferenceSquare,
    print_points,
    print_points_many,
    reference_square,
)
from .design import (
    Adapt,
    Design,
    DesignParams,
    MakerLimits,
    default_camera,
    design_pattern,
    fit_to_limits,
    plate_to_image,
    pose_matrix,
)
from .optics import (
    OpticsParams,
    measure_defocus_px,
    optics_report,
    optimization_lines,
    optimize_for_optics,
    summary_lines,
)
from .plots import plot_design, plot_theory_figures
from .tolerances import (
    Tolerances,
    exact_shift,
    fabrication_tolerances,
    line_level_focal,
    predicted_shift_pct,
    tolerance_lines,
)

__all__ = [
    "Adapt",
    "Design",
    "DesignParams",
    "MakerLimits",
    "OpticsParams",
    "PrintError",
    "ReferenceSquare",
    "Tolerances",
    "default_camera",
    "design_pattern",
    "exact_shift",
    "fabrication_tolerances",
    "fit_to_limits",
    "line_level_focal",
    "measure_defocus_px",
    "optics_report",
    "optimization_lines",
    "optimize_for_optics",
    "plate_to_image",
    "plot_design",
    "plot_theory_figures",
    "pose_matrix",
    "predicted_shift_pct",
    "print_points",
    "print_points_many",
    "reference_square",
    "summary_lines",
    "tolerance_lines",
]
