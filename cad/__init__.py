"""Fabrication files for the optimal pattern (build123d; never imports bpy).

``fabricate`` makes the pattern plate (STEP/STL/3MF), the 1:1 printable pattern
(SVG/PDF), the laser-cut light box (SVG/DXF cut sheets) and the 3D-printable light
box and rig (STEP/STL) from a :class:`focalgrid.calib.pattern.Design`. This module
stays light: build123d is imported only when :func:`fabricate` runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from .options import ALL_FORMATS, Format, Page

if TYPE_CHECKING:
    from ..calib.pattern import Design, MakerLimits

__all__ = ["ALL_FORMATS", "Format", "Page", "fabricate"]


def fabricate(
    design: Design,
    out_dir: str | Path,
    *,
    formats: Iterable[Format | str] = ALL_FORMATS,
    material_mm: float = 3.0,
    kerf_mm: float = 0.15,
    sheet_mm: tuple[float, float] = (600.0, 400.0),
    page: Page | str = Page.A4,
    limits: MakerLimits | None = None,
    adapt: str | None = None,
    bed_mm: tuple[float, float] | str | None = None,
    svg_tiles: bool = False,
    assembly: bool = False,
    overwrite: bool = False,
    progress: Callable[[float, str], None] | None = None,
) -> list[Path]:
    """Write the fabrication files of ``design`` into ``out_dir`` (all in mm).

    See :func:`focalgrid.cad.fabricate_impl.fabricate` for the full description.

    Returns:
        list[Path]: the files written.

    Raises:
        InputError: on bad input (nothing is written then).
    """
    from .fabricate_impl import fabricate as _fabricate

    return _fabricate(
        design,
        out_dir,
        formats=formats,
        material_mm=material_mm,
        kerf_mm=kerf_mm,
        sheet_mm=sheet_mm,
        page=page,
        limits=limits,
        adapt=adapt,
        bed_mm=bed_mm,
        svg_tiles=svg_tiles,
        assembly=assembly,
        overwrite=overwrite,
        progress=progress,
    )
