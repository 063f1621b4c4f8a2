"""The printable pattern's layout and its tiling onto pages (no build123d)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from focalgrid.cad.options import Page
from focalgrid.cad.printable import (
    OVERLAP_MM,
    PAGE_FOOTER_MM,
    PAGE_MARGIN_MM,
    Drawing,
    layout,
    svg_text,
    tiling,
)
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern


@settings(max_examples=60, deadline=None)
@given(
    w=st.floats(50, 2000),
    h=st.floats(50, 2000),
    page=st.sampled_from(list(Page)),
)
def test_tiles_cover_the_document_with_the_overlap(w, h, page):
    t = tiling(Drawing(w, h), page)
    pw, ph = t.page_mm
    assert sorted((pw, ph)) == sorted(page.size_mm)
    ww, wh = t.window_mm
    assert ww == pytest.approx(pw - 2 * PAGE_MARGIN_MM)
    assert wh == pytest.approx(ph - 2 * PAGE_MARGIN_MM - PAGE_FOOTER_MM)
    for n, size, win, step, origin in (
        (t.columns, w, ww, t.step_mm[0], t.origin_mm[0]),
        (t.rows, h, wh, t.step_mm[1], t.origin_mm[1]),
    ):
        starts = origin + step * np.arange(n)
        assert starts[0] <= 1e-9 and starts[-1] + win >= size - 1e-9  # covered
        if n > 1:
            assert win - step == pytest.approx(OVERLAP_MM)  # neighbours overlap
        # no wasted tile: without the last one the document is not covered
        if n > 1:
            assert starts[-2] + win < size
    # the other orientation would not need fewer pages
    other = (ph, pw)
    ww2 = other[0] - 2 * PAGE_MARGIN_MM
    wh2 = other[1] - 2 * PAGE_MARGIN_MM - PAGE_FOOTER_MM

    def count(size, win):
        return (
            1 if size <= win else int(np.ceil((size - OVERLAP_MM) / (win - OVERLAP_MM)))
        )

    assert t.columns * t.rows <= count(w, ww2) * count(h, wh2)


def test_layout_fits_the_plate_and_the_marks():
    d = design_pattern(DesignParams(camera=Camera(800, 640, 480), plate_width_mm=120))
    lay = layout(d)
    pts = np.vstack([p for _, p in lay.fills])
    assert pts.min() >= 0 and pts[:, 0].max() <= lay.width
    assert pts[:, 1].max() <= lay.height
    for x, y, w, h in lay.rects.values():
        assert 0 <= x and x + w <= lay.width and 0 <= y and y + h <= lay.height
        # the marks are below the plate, never on the pattern
        assert y + h < pts[:, 1].min()
    assert lay.rects["scale-bar"][2] == 100.0
    text = svg_text(lay)
    n_polygons = len(lay.fills) + len(lay.marks)
    assert 'width="' in text and text.count("<polygon id=") == n_polygons
    assert lay.width >= 100 + 2 * 10  # a narrow plate still has room for the bar
