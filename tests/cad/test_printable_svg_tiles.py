"""The 1:1 SVG tiled onto pages exactly as the PDF is: the same windows, overlaps,
registration crosses, labels and scale bars (``--svg-tiles``)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from focalgrid.cad.options import Page
from focalgrid.cad.printable import (
    OVERLAP_MM,
    PAGE_FOOTER_MM,
    PAGE_MARGIN_MM,
    PT_PER_MM,
    layout,
    svg_tiles,
    tiling,
    write_pdf_tiles,
)
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern

NS = {"s": "http://www.w3.org/2000/svg"}


def _pts(text: str) -> np.ndarray:
    return np.array([[float(v) for v in p.split(",")] for p in text.split()])


@pytest.mark.parametrize(
    ("plate_mm", "page"), [(300.0, Page.A4), (520.0, Page.A4), (300.0, Page.LETTER)]
)
def test_svg_tiles_are_the_pdf_tiles(plate_mm, page, tmp_path):
    design = design_pattern(
        DesignParams(camera=Camera(1866.67, 1920, 1080), plate_width_mm=plate_mm)
    )
    d = layout(design)
    t = tiling(d, page)
    tiles = svg_tiles(d, page)
    assert len(tiles) == t.rows * t.columns
    assert [n for n, _ in tiles] == [
        f"{chr(65 + r)}{c + 1}" for r in range(t.rows) for c in range(t.columns)
    ]
    pw, ph = t.page_mm
    ww, wh = t.window_mm
    x_win, y_win = PAGE_MARGIN_MM, PAGE_MARGIN_MM + PAGE_FOOTER_MM
    covered = np.zeros(sum(len(p) for _, p in d.fills), dtype=bool)
    doc_pts = np.vstack([p for _, p in d.fills])
    for k, (name, text) in enumerate(tiles):
        r, c = divmod(k, t.columns)
        root = ET.fromstring(text)
        assert root.get("width") == f"{pw:g}mm" and root.get("height") == f"{ph:g}mm"
        assert [float(v) for v in root.get("viewBox").split()] == [0, 0, pw, ph]
        clip = root.find(".//s:clipPath/s:rect", NS)
        assert [float(clip.get(a)) for a in ("x", "y", "width", "height")] == (
            pytest.approx([x_win, ph - y_win - wh, ww, wh])
        )
        # every stroke at 1:1, moved to the tile's window
        wx = t.origin_mm[0] + c * t.step_mm[0]
        wy = t.origin_mm[1] + (t.rows - 1 - r) * t.step_mm[1]
        polys = root.findall(".//s:g[@id='pattern']/s:g[@id='strokes']/s:polygon", NS)
        assert len(polys) == len(d.fills)
        for (_, p), el in zip(d.fills, polys, strict=True):
            q = _pts(el.get("points"))
            page_y_up = np.column_stack([q[:, 0], ph - q[:, 1]])
            np.testing.assert_allclose(
                page_y_up, p + np.array([x_win - wx, y_win - wy]), atol=1e-4
            )
        # which of the document's points this tile's window shows
        inside = (
            (doc_pts[:, 0] >= wx)
            & (doc_pts[:, 0] <= wx + ww)
            & (doc_pts[:, 1] >= wy)
            & (doc_pts[:, 1] <= wy + wh)
        )
        covered |= inside
        # overlap marks where there is a neighbour, crosses at the four corners
        dashed = root.findall(".//s:line[@class='overlap']", NS)
        n_neigh = (c > 0) + (c < t.columns - 1) + (r > 0) + (r < t.rows - 1)
        assert len(dashed) == n_neigh
        for ln in dashed:
            x1, x2 = float(ln.get("x1")), float(ln.get("x2"))
            if x1 == x2:  # vertical: OVERLAP_MM inside the window's left or right
                assert min(abs(x1 - x_win), abs(x_win + ww - x1)) == pytest.approx(
                    OVERLAP_MM
                )
        assert len(root.findall(".//s:line[@class='cross']", NS)) == 8
        bar = root.find(".//s:rect[@id='scale-bar']", NS)
        assert float(bar.get("width")) == 100.0
        texts = " ".join(e.text for e in root.iter(f"{{{NS['s']}}}text"))
        assert re.search(
            rf"tile {name}: row {r + 1}/{t.rows}, column {c + 1}/{t.columns}", texts
        )
        assert "100 mm" in texts
    assert covered.all()  # the tiles show every stroke
    # the PDF has the same pages
    pypdfium2 = pytest.importorskip("pypdfium2")
    write_pdf_tiles(d, tmp_path / "t.pdf", page)
    doc = pypdfium2.PdfDocument(tmp_path / "t.pdf")
    assert len(doc) == len(tiles)
    for i in range(len(doc)):
        assert doc[i].get_size() == pytest.approx(
            (pw * PT_PER_MM, ph * PT_PER_MM), abs=0.01
        )
