"""The printable pattern at exactly 1:1: SVG and PDF (full size, and tiled onto pages).

The drawing is laid out once as a list of primitives in document millimetres (x
right, y up, origin at the lower-left corner) and rendered twice: as SVG by hand
(``width``/``height`` in mm, a viewBox in mm) and as PDF with matplotlib's PDF
backend (figure size = document size / 25.4 inches, one axes spanning the figure,
limits in mm). The plate appears with its outline, the strokes filled black, the
reference square's corner crosses and letters A-D in the plate's border strips
(:func:`calib.pattern.reference_square`), a 100 mm scale bar, a 20 mm check square
and the design's parameters (with the square's nominal lengths) in the lower right
corner. The pattern is seen from the camera's side: plate x to the right, plate y
(up the slope, the far edge) up the page.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .options import Page

MARGIN_MM = 10.0
FOOTER_MM = 30.0
SCALE_BAR_MM = 100.0
SCALE_BAR_HEIGHT_MM = 3.0
CHECK_SQUARE_MM = 20.0
MIN_FOOTER_WIDTH_MM = 290.0
TEXT_MM = 2.5
PAGE_MARGIN_MM = 10.0
PAGE_FOOTER_MM = 16.0
OVERLAP_MM = 10.0
PT_PER_MM = 72.0 / 25.4
#: The tiles' second footer line: a square across taped tiles measures the taping.
TILE_NOTE = (
    "The reference square A-D measured across taped tiles measures the taping: "
    "for as-built readings print pattern.pdf on one sheet ({w:.0f} x {h:.0f} mm)."
)


@dataclass
class Drawing:
    """Primitives in document mm (y up)."""

    width: float
    height: float
    fills: list[tuple[str, np.ndarray]] = field(default_factory=list)  # (id, poly)
    marks: list[tuple[str, np.ndarray]] = field(default_factory=list)  # (id, poly)
    lines: list[tuple[np.ndarray, float, bool]] = field(default_factory=list)
    texts: list[tuple[float, float, float, str, str]] = field(default_factory=list)
    rects: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)


def parameter_lines(design) -> list[str]:
    """The design's parameters, as printed in the corner of the pattern."""
    cam = design.camera
    lens = ""
    if design.lens_mm is not None and design.sensor_width_mm is not None:
        lens = f" ({design.lens_mm:g} mm lens, {design.sensor_width_mm:g} mm sensor)"
    pl, lb = design.plate, design.light_box
    return [
        "focalgrid optimal grid pattern (Kanatani & Maruyama 1995) - print at 100 %",
        f"alpha = {design.alpha_deg:.4f} deg, beta = {design.beta_deg:.4f} deg, "
        f"{design.lines_per_family} lines per family, {design.stroke_width_px:g} px",
        f"camera f = {cam.focal_length_px:.2f} px{lens}, {cam.width_px} x "
        f"{cam.height_px} px",
        f"distance {design.distance_mm:.1f} mm; camera {lb.camera_distance_mm:.1f} mm "
        f"before the box, {lb.camera_height_mm:.1f} mm high",
        f"plate {pl.width_mm:.1f} x {pl.length_mm:.1f} x {pl.thickness_mm:g} mm "
        "(far edge up)",
        *square_lines(design),
    ]


def square_lines(design) -> list[str]:
    """The reference square's nominal lengths, as printed with the parameters."""
    sq = design.reference_square
    if sq is None:
        return []
    return [f"reference {sq.name} A-D: {sq.lengths_text()} (cross centres)"]


def square_marks(design) -> list[tuple[str, np.ndarray]]:
    """The reference square's marks as (id, polygon in plate mm): each corner's
    cross (two bars) and letter (its strokes)."""
    sq = design.reference_square
    if sq is None:
        return []
    out = []
    crosses = sq.cross_polygons()
    for i, name in enumerate("ABCD"):
        out += [
            (f"cross-{name}-x", crosses[2 * i]),
            (f"cross-{name}-y", crosses[2 * i + 1]),
        ]
    for name, segs in sq.letter_polygons():
        out += [(f"letter-{name}-{k}", p) for k, p in enumerate(segs)]
    return out


def layout(design) -> Drawing:
    """Lay out the printable pattern of ``design`` (document mm, y up)."""
    pl = design.plate
    pw, ph = pl.width_mm, pl.length_mm
    m = MARGIN_MM
    W = max(pw, MIN_FOOTER_WIDTH_MM) + 2 * m
    H = ph + 2 * m + FOOTER_MM
    dx = m + (W - 2 * m - pw) / 2 - pl.x_min_mm
    dy = m + FOOTER_MM - pl.y_min_mm
    d = Drawing(W, H)
    off = np.array([dx, dy])
    for fam_i, fam in enumerate(design.stroke_polygons()):
        for k, poly in enumerate(fam):
            d.fills.append((f"stroke-{fam_i}-{k}", np.asarray(poly) + off))
    d.marks = [(i, np.asarray(p) + off) for i, p in square_marks(design)]
    d.lines.append((pl.corners() + off, 0.2, True))  # plate outline (cut line)
    # scale bar with 10 mm ticks
    x0, y0 = m, m + 14.0
    d.rects["scale-bar"] = (x0, y0, SCALE_BAR_MM, SCALE_BAR_HEIGHT_MM)
    for i in range(11):
        x = x0 + 10.0 * i
        tick = 2.0 if i % 5 else 3.0
        d.lines.append((np.array([[x, y0], [x, y0 - tick]]), 0.2, False))
    d.texts.append((x0, y0 + SCALE_BAR_HEIGHT_MM + 1.5, TEXT_MM, "100 mm", "start"))
    d.texts.append((x0, m + 4.0, TEXT_MM, "0", "start"))
    d.texts.append((x0 + SCALE_BAR_MM, m + 4.0, TEXT_MM, "100", "end"))
    # check square
    sx, sy = x0 + SCALE_BAR_MM + 12.0, m + 2.0
    d.rects["check-square"] = (sx, sy, CHECK_SQUARE_MM, CHECK_SQUARE_MM)
    d.texts.append(
        (sx + CHECK_SQUARE_MM + 2.0, sy + 1.0, TEXT_MM, "20 x 20 mm", "start")
    )
    # parameters, lower right corner
    lines = parameter_lines(design)
    for i, text in enumerate(lines):
        y = m + 2.0 + (len(lines) - 1 - i) * (TEXT_MM * 1.5)
        d.texts.append((W - m, y, TEXT_MM * 0.8, text, "end"))
    return d


# ----------------------------------------------------------------------- SVG
def _fmt(v: float) -> str:
    return f"{v:.4f}".rstrip("0").rstrip(".")


def _esc(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _svg_elements(d: Drawing, H: float, off=(0.0, 0.0)) -> list[str]:
    """The drawing's SVG elements on a page ``H`` mm high, moved by ``off`` (mm,
    y up)."""
    ox, oy = float(off[0]), float(off[1])

    def pts(p):
        return " ".join(f"{_fmt(x + ox)},{_fmt(H - y - oy)}" for x, y in p)

    out = ['<g id="strokes" fill="#000000" stroke="none">']
    out += [f'<polygon id="{i}" points="{pts(p)}"/>' for i, p in d.fills]
    out.append("</g>")
    if d.marks:
        out.append('<g id="reference-square" fill="#000000" stroke="none">')
        out += [f'<polygon id="{i}" points="{pts(p)}"/>' for i, p in d.marks]
        out.append("</g>")
    out.append('<g id="marks" fill="#000000" stroke="none">')
    for name, (x, y, w, h) in d.rects.items():
        out.append(
            f'<rect id="{name}" x="{_fmt(x + ox)}" y="{_fmt(H - y - h - oy)}" '
            f'width="{_fmt(w)}" height="{_fmt(h)}"/>'
        )
    out.append("</g>")
    out.append('<g id="lines" fill="none" stroke="#000000">')
    for p, lw, closed in d.lines:
        tag = "polygon" if closed else "polyline"
        out.append(f'<{tag} points="{pts(p)}" stroke-width="{_fmt(lw)}"/>')
    out.append("</g>")
    out.append('<g id="text" fill="#000000" font-family="sans-serif">')
    for x, y, size, text, anchor in d.texts:
        out.append(
            f'<text x="{_fmt(x + ox)}" y="{_fmt(H - y - oy)}" '
            f'font-size="{_fmt(size)}" text-anchor="{anchor}">{_esc(text)}</text>'
        )
    out.append("</g>")
    return out


def svg_text(d: Drawing) -> str:
    """The drawing as an SVG document exactly ``width`` × ``height`` mm."""
    H = d.height
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" '
        f'width="{_fmt(d.width)}mm" height="{_fmt(H)}mm" '
        f'viewBox="0 0 {_fmt(d.width)} {_fmt(H)}">',
        "<title>focalgrid pattern, 1:1, millimetres</title>",
    ]
    out += _svg_elements(d, H)
    out += ["</svg>", ""]
    return "\n".join(out)


def tile_name(r: int, c: int) -> str:
    """A tile's label: row letter (A at the top of the pattern), column number."""
    return f"{chr(65 + r)}{c + 1}"


def svg_tiles(d: Drawing, page: Page) -> list[tuple[str, str]]:
    """The drawing tiled onto pages at 1:1 as SVG documents, exactly as
    :func:`write_pdf_tiles` tiles the PDF: the same windows, 10 mm overlaps marked
    by dashed lines, crosses at the window corners, the tile's label and a 100 mm
    scale bar in the footer.

    Returns:
        list[tuple[str, str]]: (tile name "A1", SVG text), row by row.
    """
    t = tiling(d, page)
    pw, ph = t.page_mm
    ww, wh = t.window_mm
    x_win, y_win = PAGE_MARGIN_MM, PAGE_MARGIN_MM + PAGE_FOOTER_MM
    lw = _fmt(0.15)
    out = []

    def seg(x0, y0, x1, y1, extra=""):
        return (
            f'<line x1="{_fmt(x0)}" y1="{_fmt(ph - y0)}" x2="{_fmt(x1)}" '
            f'y2="{_fmt(ph - y1)}" stroke-width="{lw}"{extra}/>'
        )

    for r in range(t.rows):
        for c in range(t.columns):
            wx = t.origin_mm[0] + c * t.step_mm[0]
            wy = t.origin_mm[1] + (t.rows - 1 - r) * t.step_mm[1]
            name = tile_name(r, c)
            body = [
                '<?xml version="1.0" encoding="UTF-8"?>',
                f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" '
                f'width="{_fmt(pw)}mm" height="{_fmt(ph)}mm" '
                f'viewBox="0 0 {_fmt(pw)} {_fmt(ph)}">',
                f"<title>focalgrid pattern, 1:1, millimetres, tile {name}</title>",
                '<defs><clipPath id="window">'
                f'<rect x="{_fmt(x_win)}" y="{_fmt(ph - y_win - wh)}" '
                f'width="{_fmt(ww)}" height="{_fmt(wh)}"/></clipPath></defs>',
                '<g id="pattern" clip-path="url(#window)">',
                *_svg_elements(d, ph, off=(x_win - wx, y_win - wy)),
                "</g>",
                '<g id="registration" fill="none" stroke="#000000">',
                f'<rect id="window-frame" x="{_fmt(x_win)}" '
                f'y="{_fmt(ph - y_win - wh)}" width="{_fmt(ww)}" '
                f'height="{_fmt(wh)}" stroke="#808080" stroke-width="{lw}"/>',
            ]
            dash = ' stroke="#4d4d4d" stroke-dasharray="4 3" class="overlap"'
            if c > 0:
                x = x_win + OVERLAP_MM
                body.append(seg(x, y_win, x, y_win + wh, dash))
            if c < t.columns - 1:
                x = x_win + ww - OVERLAP_MM
                body.append(seg(x, y_win, x, y_win + wh, dash))
            if r > 0:
                y = y_win + wh - OVERLAP_MM
                body.append(seg(x_win, y, x_win + ww, y, dash))
            if r < t.rows - 1:
                y = y_win + OVERLAP_MM
                body.append(seg(x_win, y, x_win + ww, y, dash))
            for cx in (x_win, x_win + ww):
                for cy in (y_win, y_win + wh):
                    body.append(seg(cx - 3, cy, cx + 3, cy, ' class="cross"'))
                    body.append(seg(cx, cy - 3, cx, cy + 3, ' class="cross"'))
            fy = PAGE_MARGIN_MM
            label = (
                f"tile {name}: row {r + 1}/{t.rows}, column {c + 1}/{t.columns}. "
                f"Print at 100 %. Overlap {OVERLAP_MM:g} mm: trim at a dashed "
                "line, align, tape."
            )
            body += [
                "</g>",
                f'<rect id="scale-bar" x="{_fmt(x_win)}" '
                f'y="{_fmt(ph - fy - 2 - SCALE_BAR_HEIGHT_MM)}" '
                f'width="{_fmt(SCALE_BAR_MM)}" '
                f'height="{_fmt(SCALE_BAR_HEIGHT_MM)}" fill="#000000"/>',
                '<g fill="#000000" font-family="sans-serif">',
                f'<text x="{_fmt(x_win)}" y="{_fmt(ph - fy - 8)}" '
                f'font-size="{_fmt(TEXT_MM)}">{_esc(label)}</text>',
                f'<text x="{_fmt(x_win)}" y="{_fmt(ph - fy - 12)}" '
                f'font-size="{_fmt(TEXT_MM * 0.8)}">'
                f"{_esc(TILE_NOTE.format(w=d.width, h=d.height))}</text>",
                f'<text x="{_fmt(x_win + SCALE_BAR_MM + 3)}" '
                f'y="{_fmt(ph - fy - 2.2)}" font-size="{_fmt(TEXT_MM)}">100 mm</text>',
                "</g>",
                "</svg>",
                "",
            ]
            out.append((name, "\n".join(body)))
    return out


# ----------------------------------------------------------------------- PDF
def _figure(width_mm: float, height_mm: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_mm / 25.4, height_mm / 25.4), dpi=72)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width_mm)
    ax.set_ylim(0, height_mm)
    ax.set_axis_off()
    return fig, ax


def _draw(ax, d: Drawing, offset=(0.0, 0.0), clip=None) -> None:
    from matplotlib.patches import Polygon, Rectangle

    off = np.asarray(offset, dtype=float)
    arts = []
    for _, p in [*d.fills, *d.marks]:
        arts.append(ax.add_patch(Polygon(p + off, closed=True, fc="black", lw=0)))
    for x, y, w, h in d.rects.values():
        arts.append(
            ax.add_patch(Rectangle((x + off[0], y + off[1]), w, h, fc="black", lw=0))
        )
    for p, lw, closed in d.lines:
        q = np.vstack([p, p[:1]]) if closed else p
        (ln,) = ax.plot(*(q + off).T, color="black", lw=lw * PT_PER_MM)
        ln.set_solid_capstyle("butt")
        arts.append(ln)
    for x, y, size, text, anchor in d.texts:
        ha = {"start": "left", "end": "right", "middle": "center"}[anchor]
        arts.append(
            ax.text(
                x + off[0],
                y + off[1],
                text,
                fontsize=size * PT_PER_MM,
                ha=ha,
                va="baseline",
                family="sans-serif",
            )
        )
    if clip is not None:
        for a in arts:
            a.set_clip_path(clip)


def write_pdf_full(d: Drawing, path: Path) -> None:
    """One page exactly the document's size."""
    from matplotlib.backends.backend_pdf import PdfPages

    fig, ax = _figure(d.width, d.height)
    _draw(ax, d)
    with PdfPages(path, metadata={"Title": "focalgrid pattern 1:1"}) as pdf:
        pdf.savefig(fig)


@dataclass(frozen=True)
class Tiling:
    """How the document is split onto pages (all mm)."""

    page_mm: tuple[float, float]
    columns: int
    rows: int
    window_mm: tuple[float, float]
    origin_mm: tuple[float, float]  # document point at the first tile's lower left
    step_mm: tuple[float, float]


def tiling(d: Drawing, page: Page) -> Tiling:
    """Choose portrait or landscape (fewer pages) and the tiles' windows."""
    best = None
    pw, ph = page.size_mm
    for size in ((pw, ph), (ph, pw)):
        ww = size[0] - 2 * PAGE_MARGIN_MM
        wh = size[1] - 2 * PAGE_MARGIN_MM - PAGE_FOOTER_MM
        sx, sy = ww - OVERLAP_MM, wh - OVERLAP_MM
        nx = max(1, math.ceil((d.width - OVERLAP_MM) / sx))
        ny = max(1, math.ceil((d.height - OVERLAP_MM) / sy))
        if d.width <= ww:
            nx = 1
        if d.height <= wh:
            ny = 1
        ox = (d.width - (nx * sx + OVERLAP_MM)) / 2 if nx > 1 else (d.width - ww) / 2
        oy = (d.height - (ny * sy + OVERLAP_MM)) / 2 if ny > 1 else (d.height - wh) / 2
        t = Tiling(size, nx, ny, (ww, wh), (ox, oy), (sx, sy))
        if best is None or nx * ny < best.columns * best.rows:
            best = t
    return best


def write_pdf_tiles(d: Drawing, path: Path, page: Page) -> Tiling:
    """The document tiled onto pages at 1:1, with overlap marks and labels."""
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.patches import Rectangle

    t = tiling(d, page)
    pw, ph = t.page_mm
    ww, wh = t.window_mm
    x_win, y_win = PAGE_MARGIN_MM, PAGE_MARGIN_MM + PAGE_FOOTER_MM
    with PdfPages(path, metadata={"Title": "focalgrid pattern 1:1, tiled"}) as pdf:
        for r in range(t.rows):  # row 1 is the top of the pattern
            for c in range(t.columns):
                fig, ax = _figure(pw, ph)
                wx = t.origin_mm[0] + c * t.step_mm[0]
                wy = t.origin_mm[1] + (t.rows - 1 - r) * t.step_mm[1]
                clip = Rectangle((x_win, y_win), ww, wh, transform=ax.transData)
                _draw(ax, d, offset=(x_win - wx, y_win - wy), clip=clip)
                lw = 0.15 * PT_PER_MM
                ax.add_patch(
                    Rectangle((x_win, y_win), ww, wh, fill=False, lw=lw, ec="0.5")
                )
                dash = {"color": "0.3", "lw": lw, "ls": (0, (4, 3))}
                if c > 0:
                    x = x_win + OVERLAP_MM
                    ax.plot([x, x], [y_win, y_win + wh], **dash)
                if c < t.columns - 1:
                    x = x_win + ww - OVERLAP_MM
                    ax.plot([x, x], [y_win, y_win + wh], **dash)
                if r > 0:
                    y = y_win + wh - OVERLAP_MM
                    ax.plot([x_win, x_win + ww], [y, y], **dash)
                if r < t.rows - 1:
                    y = y_win + OVERLAP_MM
                    ax.plot([x_win, x_win + ww], [y, y], **dash)
                # corner crosses on the window corners
                for cx in (x_win, x_win + ww):
                    for cy in (y_win, y_win + wh):
                        ax.plot([cx - 3, cx + 3], [cy, cy], color="black", lw=lw)
                        ax.plot([cx, cx], [cy - 3, cy + 3], color="black", lw=lw)
                # footer: label and a 100 mm scale bar
                fy = PAGE_MARGIN_MM
                ax.add_patch(
                    Rectangle(
                        (x_win, fy + 2),
                        SCALE_BAR_MM,
                        SCALE_BAR_HEIGHT_MM,
                        fc="black",
                        lw=0,
                    )
                )
                label = (
                    f"tile {chr(65 + r)}{c + 1}: row {r + 1}/{t.rows}, column "
                    f"{c + 1}/{t.columns}. Print at 100 %. Overlap "
                    f"{OVERLAP_MM:g} mm: trim at a dashed line, align, tape."
                )
                ax.text(
                    x_win,
                    fy + 8,
                    label,
                    fontsize=TEXT_MM * PT_PER_MM,
                    ha="left",
                    va="baseline",
                )
                ax.text(
                    x_win + SCALE_BAR_MM + 3,
                    fy + 2.2,
                    "100 mm",
                    fontsize=TEXT_MM * PT_PER_MM,
                    ha="left",
                    va="baseline",
                )
                ax.text(
                    x_win,
                    fy + 12,
                    TILE_NOTE.format(w=d.width, h=d.height),
                    fontsize=TEXT_MM * 0.8 * PT_PER_MM,
                    ha="left",
                    va="baseline",
                )
                pdf.savefig(fig)
    return t
