"""calib/pattern/plots.py: figure 8 written as PNG and SVG at their sizes, and the
design drawing holding each of the design's strokes twice (on the plate and in
the image), in its family's colour; a folder that cannot be made is an
InputError."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import cv2
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.pattern.plots import plot_design, plot_theory_figures

#: matplotlib's C0 and C3, the two families' colours.
FAMILY_FILLS = ("#1f77b4", "#d62728")


def test_theory_figures(tmp_path):
    out = tmp_path / "new" / "figs"
    written = plot_theory_figures(out)
    assert sorted(p.name for p in written) == [
        "fig8a_variance_vs_alpha.png",
        "fig8a_variance_vs_alpha.svg",
        "fig8b_inverse_variance_contours.png",
        "fig8b_inverse_variance_contours.svg",
    ]
    a = cv2.imread(str(out / "fig8a_variance_vs_alpha.png"))
    b = cv2.imread(str(out / "fig8b_inverse_variance_contours.png"))
    assert a.shape[:2] == (round(4.2 * 120), round(6.4 * 120))
    assert b.shape[:2] == (round(5.0 * 120), round(5.6 * 120))
    for p in written:
        if p.suffix == ".svg":
            ET.parse(p)  # well-formed


def test_a_folder_in_the_way_is_an_input_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="cannot create"):
        plot_theory_figures(tmp_path / "file" / "figs")


def _fills(svg) -> dict[str, int]:
    counts = dict.fromkeys(FAMILY_FILLS, 0)
    for el in ET.parse(svg).getroot().iter():
        style = el.get("style", "")
        for fill in FAMILY_FILLS:
            if f"fill: {fill}" in style:
                counts[fill] += 1
    return counts


def test_design_drawing_shows_every_stroke_twice(tmp_path):
    design = design_pattern(DesignParams(camera=Camera(500.0, 640, 360)))
    path = plot_design(design, tmp_path / "d" / "design.svg")
    assert path.is_file()
    fams = design.stroke_polygons()
    assert _fills(path) == {
        fill: 2 * len(polys) for fill, polys in zip(FAMILY_FILLS, fams, strict=True)
    }
    png = cv2.imread(str(plot_design(design, tmp_path / "design.png")))
    assert png.shape[:2] == (round(5.2 * 80), 13 * 80)
