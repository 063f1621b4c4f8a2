"""Options of :func:`focalgrid.cad.fabricate` (light: no build123d import)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from enum import StrEnum

from ..calib.core import InputError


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
