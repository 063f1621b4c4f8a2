"""The optimal pattern for a camera (section 9): the design and its JSON
(:mod:`.design`), the pattern as made (:mod:`.asbuilt`: the reference
square's readings or the process's default tolerance; :mod:`.asmade`: the print's
error model and the reference square drawn), its fabrication error budget
(:mod:`.tolerances`), the lens's depth of field and diffraction (:mod:`.optics`)
and the figures (:mod:`.plots`). Uses ``core``, ``camera``, ``grid`` and
``estimate``.
"""

from __future__ import annotations

from .asbuilt import (
    DEFAULT_READING_SIGMA_MM,
    PROCESS_TOLERANCES,
    PatternSource,
    PrintShape,
    Readings,
    angle_from_metric,
    cell_matrix,
    parse_as_built,
    readings_from_metric,
    solve_readings,
    symmetric_directions_deg,
)
from .asmade import (
    PrintError,
    ReferenceSquare,
    print_points,
    print_points_many,
    reference_square,
)
from .design import (
    MAX_DESIGN_BYTES,
    MAX_DESIGN_DEPTH,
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
from .plots import (
    PLOT_FORMATS,
    design_figure,
    plot_design,
    plot_format,
    plot_theory_figures,
    theory_figure_files,
)
from .tolerances import (
    Tolerances,
    exact_shift,
    fabrication_tolerances,
    line_level_focal,
    predicted_shift_pct,
    tolerance_lines,
)

__all__ = [
    "DEFAULT_READING_SIGMA_MM",
    "MAX_DESIGN_BYTES",
    "MAX_DESIGN_DEPTH",
    "PLOT_FORMATS",
    "PROCESS_TOLERANCES",
    "Adapt",
    "Design",
    "DesignParams",
    "MakerLimits",
    "OpticsParams",
    "PatternSource",
    "PrintError",
    "PrintShape",
    "Readings",
    "ReferenceSquare",
    "Tolerances",
    "angle_from_metric",
    "cell_matrix",
    "default_camera",
    "design_figure",
    "design_pattern",
    "exact_shift",
    "fabrication_tolerances",
    "fit_to_limits",
    "line_level_focal",
    "measure_defocus_px",
    "optics_report",
    "optimization_lines",
    "optimize_for_optics",
    "parse_as_built",
    "plate_to_image",
    "plot_design",
    "plot_format",
    "plot_theory_figures",
    "pose_matrix",
    "predicted_shift_pct",
    "print_points",
    "print_points_many",
    "readings_from_metric",
    "reference_square",
    "solve_readings",
    "summary_lines",
    "symmetric_directions_deg",
    "theory_figure_files",
    "tolerance_lines",
]
