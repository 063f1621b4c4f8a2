"""The optimal pattern for a camera (section 9): the design and its JSON
(:mod:`.design`), the pattern as made (:mod:`.asbuilt`: the reference
square's readings or the process's default tolerance), the lens's depth of
field and diffraction (:mod:`.optics`) and the figures (:mod:`.plots`). Uses
``core``, ``camera``, ``grid`` and ``estimate``.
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

__all__ = [
    "DEFAULT_READING_SIGMA_MM",
    "PROCESS_TOLERANCES",
    "Adapt",
    "Design",
    "DesignParams",
    "MakerLimits",
    "OpticsParams",
    "PatternSource",
    "PrintShape",
    "Readings",
    "angle_from_metric",
    "cell_matrix",
    "default_camera",
    "design_pattern",
    "fit_to_limits",
    "measure_defocus_px",
    "optics_report",
    "optimization_lines",
    "optimize_for_optics",
    "parse_as_built",
    "plate_to_image",
    "plot_design",
    "plot_theory_figures",
    "pose_matrix",
    "readings_from_metric",
    "solve_readings",
    "summary_lines",
    "symmetric_directions_deg",
]
