"""Options of :func:`focalgrid.cad.fabricate` (light: no build123d import)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

from ..calib.core import InputError

if TYPE_CHECKING:
    from ..calib.pattern import MakerLimits


class Format(StrEnum):
    """Output formats of ``focalgrid fabricate``."""

    STEP = "step"
    STL = "stl"
    THREE_MF = "3mf"
    SVG = "svg"
    DXF = "dxf"
    PDF = "pdf"


class Page(StrEnum):
    """Paper sizes the printable pattern is tiled onto."""

    A4 = "a4"
    LETTER = "letter"

    @property
    def size_mm(self) -> tuple[float, float]:
        """(width, height) in mm, portrait."""
        return {Page.A4: (210.0, 297.0), Page.LETTER: (215.9, 279.4)}[self]


ALL_FORMATS: tuple[Format, ...] = tuple(Format)


@dataclass(frozen=True)
class FabricationOptions:
    """What :func:`focalgrid.cad.fabricate` writes, and for which machine.

    Attributes:
        formats (Iterable[Format | str]): which formats to write. Defaults to all.
        material_mm (float): laser-cut sheet thickness. Defaults to 3.
        kerf_mm (float): laser kerf (width of material the beam removes); outlines
            are offset by half of it. Defaults to 0.15.
        sheet_mm (tuple[float, float] | str): laser-cutter sheet (width, height)
            or "600x400". Defaults to (600, 400).
        page (Page | str): paper for the tiled PDF (and SVG). Defaults to A4.
        limits (MakerLimits | None): the process the plate is made with: its
            narrowest stroke must be at least the smallest feature
            (:func:`focalgrid.calib.pattern.fit_to_limits`). Defaults to None.
        adapt (str | None): "plate" or "strokes" re-derives a design whose
            strokes are too narrow (written as ``design_adapted.json``); None
            refuses. Defaults to None.
        bed_mm (tuple[float, float] | str | None): print bed; the printed light
            box is split into parts that fit it, joined by dovetails
            (``lightbox_part<i>.step/.stl``). Defaults to None (one piece only).
        svg_tiles (bool): also write ``pattern_<page>_<tile>.svg``, one per page
            of the tiled PDF. Defaults to False.
        assembly (bool): write ``assembly.pdf``. Defaults to False.
        overwrite (bool): replace existing files. Defaults to False.
    """

    formats: Iterable[Format | str] = ALL_FORMATS
    material_mm: float = 3.0
    kerf_mm: float = 0.15
    sheet_mm: tuple[float, float] | str = (600.0, 400.0)
    page: Page | str = Page.A4
    limits: MakerLimits | None = None
    adapt: str | None = None
    bed_mm: tuple[float, float] | str | None = None
    svg_tiles: bool = False
    assembly: bool = False
    overwrite: bool = False


def parse_formats(formats: Iterable[Format | str] | str) -> tuple[Format, ...]:
    """Formats from enums or strings ("step,stl" or ["step", "stl"]).

    Raises:
        InputError: on an unknown format or an empty list.
    """
    if isinstance(formats, str):
        formats = [f for f in formats.split(",") if f.strip()]
    out: list[Format] = []
    for f in formats:
        try:
            fmt = Format(str(f).strip().lower().lstrip("."))
        except ValueError:
            known = ", ".join(x.value for x in Format)
            raise InputError(f"unknown format {f!r} (known: {known})") from None
        if fmt not in out:
            out.append(fmt)
    if not out:
        raise InputError("no output format given")
    return tuple(out)


def parse_page(page: Page | str) -> Page:
    """A :class:`Page` from an enum or a string ("a4", "letter")."""
    try:
        return Page(str(page).strip().lower())
    except ValueError:
        raise InputError(f"unknown page size {page!r} (use a4 or letter)") from None


def parse_sheet(sheet: str | tuple[float, float] | list[float]) -> tuple[float, float]:
    """A laser-cutter sheet size in mm from "600x400" or (600, 400).

    Raises:
        InputError: if it is not two positive numbers.
    """
    from ..calib.core import parse_pair

    w, h = parse_pair(
        sheet, float, f"sheet size must look like 600x400 (mm), got {sheet!r}"
    )
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise InputError(f"sheet size must be positive, got {w:g}x{h:g}")
    return (w, h)


def parse_bed(bed: str | tuple[float, float] | list[float]) -> tuple[float, float]:
    """A print bed size in mm from "220x220" or (220, 220).

    Raises:
        InputError: if it is not two positive numbers.
    """
    from ..calib.core import parse_pair

    w, h = parse_pair(bed, float, f"bed size must look like 220x220 (mm), got {bed!r}")
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise InputError(f"bed size must be positive, got {w:g}x{h:g}")
    return (w, h)
