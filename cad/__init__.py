"""Fabrication files for the optimal pattern (build123d; never imports bpy).

``fabricate`` makes the pattern plate (STEP/STL/3MF), the 1:1 printable pattern
(SVG/PDF), the laser-cut light box (SVG/DXF cut sheets) and the 3D-printable light
box and rig (STEP/STL) from a :class:`focalgrid.calib.pattern.Design`. This module
stays light: build123d is imported only when :func:`fabricate` runs (the run itself
is :mod:`.fabrication`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from .options import ALL_FORMATS, FabricationOptions, Format, Page

if TYPE_CHECKING:
    from ..calib.pattern import Design

__all__ = ["ALL_FORMATS", "FabricationOptions", "Format", "Page", "fabricate"]


def fabricate(
    design: Design,
    out_dir: str | Path,
    options: FabricationOptions | None = None,
    *,
    progress: Callable[[float, str], None] | None = None,
) -> list[Path]:
    """Write the fabrication files of ``design`` into ``out_dir`` (all in mm).

    See :func:`focalgrid.cad.fabrication.fabricate` for the full description.

    Args:
        design (Design): the pattern design (or its dict, or a design file).
        out_dir (str | Path): output directory (created if missing).
        options (FabricationOptions | None): the formats and the machine.
            Defaults to every format.
        progress (Callable[[float, str], None] | None): called with a fraction in
            [0, 1] and a message as the work goes on. Defaults to None.

    Returns:
        list[Path]: the files written.

    Raises:
        InputError: on bad input (nothing is written then).
    """
    from .fabrication import fabricate as run

    return run(design, out_dir, options, progress=progress)
