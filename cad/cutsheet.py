"""Laser-cutter sheets of the light box: SVG and DXF with build123d (mm).

Cut lines are hairlines (0.01 mm, red) on the layer "cut"; part labels are engraved
text outlines (blue) on the layer "engrave". The SVG document is exactly the sheet
size in mm. Outlines are kerf-compensated (see :mod:`.lightbox`).

Every sheet with room for it also carries, on the engrave layer, a reference square
(:func:`sheet_square`, at most 200 mm, in the largest free square of the sheet): four
corner crosses A (lower-left), B, C, D and a line of its nominal lengths. Measured
after engraving, it checks the laser's own x/y scale and squareness before the
plate is engraved; the readings ``calibrate --as-built`` wants are the plate's own
square, not this one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from build123d import Location, Text, Unit, Vector, Wire
from build123d.exporters import ColorIndex, ExportDXF, ExportSVG

from .lightbox import Panel, Placement
from .poly import point_in_polygon, polygons_meet

CUT_LAYER = "cut"
ENGRAVE_LAYER = "engrave"
HAIRLINE_MM = 0.01
LABEL_MM = 6.0
#: The sheets' reference square's crosses (half arm) and letters (mm).
SHEET_CROSS_MM = 3.0
SHEET_LETTER_MM = 5.0


def square_shapes(sq) -> list:
    """The engraved marks of a sheet's :class:`.lightbox.SheetSquare`: the crosses
    (lines), the letters A-D outward of the corners and its nominal lengths at its
    centre (text)."""
    from build123d import Edge

    r = SHEET_CROSS_MM
    out = []
    off = r + SHEET_LETTER_MM * 0.8
    for name, (x, y), (sx, sy) in zip(
        "ABCD", sq.corners_mm, ((-1, -1), (1, -1), (1, 1), (-1, 1)), strict=True
    ):
        out.append(Edge.make_line((x - r, y, 0), (x + r, y, 0)))
        out.append(Edge.make_line((x, y - r, 0), (x, y + r, 0)))
        txt = Text(name, font_size=SHEET_LETTER_MM)
        out.append(txt.moved(Location((x + sx * off, y + sy * off, 0))))
    (ax, ay), (cx, cy) = sq.corners_mm[0], sq.corners_mm[2]
    lines = (
        f"REFERENCE SQUARE {sq.side_mm:g} MM",
        f"AB = AD = {sq.side_mm:.1f}  AC = BD = {sq.diagonal_mm:.1f}",
    )
    for k, line in enumerate(lines):
        txt = Text(line, font_size=LABEL_MM * 0.7)
        out.append(
            txt.moved(Location(((ax + cx) / 2, (ay + cy) / 2 + (0.5 - k) * 7, 0)))
        )
    return out


@dataclass(frozen=True)
class Label:
    """Engraved text on a panel: text, centre (panel mm) and font size."""

    text: str
    centre: tuple[float, float]
    size: float


def place_label(panel: Panel, text: str, *, size: float = LABEL_MM) -> Label | None:
    """Find a spot inside ``panel`` (clear of holes and edges) for ``text``."""
    w, h = 0.62 * size * len(text) + size, 1.6 * size
    lo, hi = panel.outline.min(axis=0), panel.outline.max(axis=0)
    centroid = panel.outline.mean(axis=0)
    best = None
    for sz in (size, size * 0.6):
        w, h = 0.62 * sz * len(text) + sz, 1.6 * sz
        xs = np.linspace(lo[0] + w / 2, hi[0] - w / 2, 25)
        ys = np.linspace(lo[1] + h / 2, hi[1] - h / 2, 25)
        cands = sorted(
            ((x, y) for x in xs for y in ys),
            key=lambda p: (p[0] - centroid[0]) ** 2 + (p[1] - centroid[1]) ** 2,
        )
        for x, y in cands:
            box = np.array(
                [
                    [x - w / 2, y - h / 2],
                    [x + w / 2, y - h / 2],
                    [x + w / 2, y + h / 2],
                    [x - w / 2, y + h / 2],
                ]
            )
            if not np.all(point_in_polygon(box, panel.outline)):
                continue
            if polygons_meet(box, panel.outline):
                continue
            clash = False
            for hole in panel.holes:
                if polygons_meet(box, hole) or np.any(point_in_polygon(hole, box)):
                    clash = True
                    break
                if np.any(point_in_polygon(box, hole)):
                    clash = True
                    break
            for c in panel.circles:
                cx, cy = c.centre
                nx = min(max(cx, x - w / 2), x + w / 2)
                ny = min(max(cy, y - h / 2), y + h / 2)
                if (nx - cx) ** 2 + (ny - cy) ** 2 <= (c.radius + 1.0) ** 2:
                    clash = True
            if not clash:
                best = Label(text, (float(x), float(y)), sz)
                break
        if best is not None:
            break
    return best


def _wire(pts: np.ndarray) -> Wire:
    return Wire.make_polygon([Vector(float(x), float(y), 0) for x, y in pts], True)


def sheet_shapes(
    panels: dict[str, Panel],
    placements: list[Placement],
    labels: dict[str, Label | None],
    sheet: int,
):
    """build123d wires (cut) and text faces (engrave) of one sheet, placed."""
    cut, engrave = [], []
    for pl in placements:
        if pl.sheet != sheet:
            continue
        p = panels[pl.name]
        cut.append(_wire(pl.apply(p.outline)))
        for hole in p.holes:
            cut.append(_wire(pl.apply(hole)))
        for c in p.circles:
            cx, cy = pl.apply(np.array(c.centre))
            cut.append(Wire.make_circle(c.radius).moved(Location((cx, cy, 0))))
        lab = labels.get(pl.name)
        if lab is not None:
            x, y = pl.apply(np.array(lab.centre))
            txt = Text(lab.text, font_size=lab.size)
            engrave.append(
                txt.moved(Location((x, y, 0), (0, 0, 90 if pl.rotated else 0)))
            )
    return cut, engrave


def write_svg(cut, engrave, sheet_mm: tuple[float, float], path: Path) -> None:
    """One sheet as SVG, document exactly the sheet size (mm)."""
    svg = ExportSVG(unit=Unit.MM, margin=0, line_weight=HAIRLINE_MM)
    svg.add_layer(CUT_LAYER, line_color="red", line_weight=HAIRLINE_MM)
    svg.add_layer(
        ENGRAVE_LAYER, line_color="blue", fill_color=None, line_weight=HAIRLINE_MM
    )
    svg.add_shape(cut, layer=CUT_LAYER)
    if engrave:
        svg.add_shape(engrave, layer=ENGRAVE_LAYER)
    svg.write(str(path))
    w, h = sheet_mm
    text = Path(path).read_text(encoding="utf-8")
    head = f'<svg width="{w:g}mm" height="{h:g}mm" viewBox="0 {-h:g} {w:g} {h:g}"'
    text, n = re.subn(
        r'<svg width="[^"]*" height="[^"]*" viewBox="[^"]*"', head, text, count=1
    )
    if n != 1:  # pragma: no cover - build123d changed its SVG header
        raise RuntimeError("unexpected SVG header from build123d's ExportSVG")
    Path(path).write_text(text, encoding="utf-8")


def write_dxf(cut, engrave, path: Path) -> None:
    """One sheet as DXF (units mm) with layers "cut" and "engrave".

    build123d writes each straight edge as a LINE; the cut outlines are then
    joined into closed LWPOLYLINEs, which laser software treats as one shape.
    """
    dxf = ExportDXF(unit=Unit.MM)
    dxf.add_layer(CUT_LAYER, color=ColorIndex.RED)
    dxf.add_layer(ENGRAVE_LAYER, color=ColorIndex.BLUE)
    dxf.add_shape(cut, layer=CUT_LAYER)
    if engrave:
        dxf.add_shape(engrave, layer=ENGRAVE_LAYER)
    dxf.write(str(path))
    _join_cut_lines(Path(path))


def _join_cut_lines(path: Path) -> None:
    import ezdxf

    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    lines = [e for e in msp if e.dxf.layer == CUT_LAYER and e.dxftype() == "LINE"]
    nxt: dict[tuple[float, float], list[tuple[float, float]]] = {}
    for e in lines:
        a = (round(e.dxf.start.x, 9), round(e.dxf.start.y, 9))
        b = (round(e.dxf.end.x, 9), round(e.dxf.end.y, 9))
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    if any(len(v) != 2 for v in nxt.values()):  # pragma: no cover - a bug upstream
        raise RuntimeError("cut outlines are not simple closed loops")
    seen: set[tuple[float, float]] = set()
    loops = []
    for start in nxt:
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            a, b = nxt[cur]
            step = b if a == prev else a
            if step == start:
                break
            loop.append(step)
            seen.add(step)
            prev, cur = cur, step
        loops.append(loop)
    for e in lines:
        msp.delete_entity(e)
    for loop in loops:
        msp.add_lwpolyline(loop, close=True, dxfattribs={"layer": CUT_LAYER})
    doc.saveas(path)
