"""The assembly sheet: rasterised and read back (pypdfium2), it names every part
with its dimensions, gives the order of assembly and the camera's position."""

from __future__ import annotations

import json

import numpy as np
import pytest

from focalgrid.cad import FabricationOptions, fabricate
from focalgrid.cad.assembly import PAGE_MM
from focalgrid.calib.pattern.design import DesignParams, default_camera, design_pattern

pypdfium2 = pytest.importorskip("pypdfium2")
pytest.importorskip("build123d")


@pytest.fixture(scope="module")
def design():
    cam, lens, sensor = default_camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )


def _read(path):
    doc = pypdfium2.PdfDocument(path)
    pages = [doc[i] for i in range(len(doc))]
    text = "\n".join(p.get_textpage().get_text_range() for p in pages)
    return doc, pages, " ".join(text.split())


@pytest.mark.parametrize("bed", ["220x220", None])
def test_the_sheet_names_and_dimensions_every_part(design, tmp_path, bed):
    out = tmp_path / "out"
    fabricate(
        design, out, FabricationOptions(formats=["pdf"], bed_mm=bed, assembly=True)
    )
    manifest = json.loads((out / "fabrication.json").read_text())
    _, pages, text = _read(out / "assembly.pdf")
    assert len(pages) == 3
    for p in pages:  # A4 landscape
        assert p.get_size() == pytest.approx(
            (PAGE_MM[0] * 72 / 25.4, PAGE_MM[1] * 72 / 25.4), abs=0.5
        )
    pl, lb = design.plate, design.light_box
    assert f"pattern plate {pl.width_mm:.1f} x {pl.length_mm:.1f} x 3" in text
    d = manifest["diffuser_sheet_mm"]
    assert f"diffuser {d[0]:.1f} x {d[1]:.1f} x 2" in text
    for name in ("BOTTOM", "FRONT", "BACK", "SIDE L", "SIDE R", "TOP", "LIP"):
        assert f"laser panel {name} " in text
    if bed is not None:
        parts = manifest["printed_parts"]["parts"]
        assert len(parts) == 2
        for p in parts:
            x, y, z = p["size_mm"]
            assert f"printed box {p['name']} {x:.1f} x {y:.1f} x {z:.1f}" in text
            assert f"lightbox_{p['name'].replace(' ', '')}.stl" in text
        assert "dovetails" in text
    else:
        assert "printed box (one piece)" in text
        assert "FRONT" in text and "LIP" in text
    # the camera's position and the box's dimensions, drawn and in the steps
    for v in (
        lb.camera_distance_mm,
        lb.camera_height_mm,
        lb.front_height_mm,
        lb.back_height_mm,
        lb.depth_mm,
        lb.width_mm,
        design.distance_mm,
    ):
        assert f"{v:.1f}" in text
    assert f"{lb.incline_deg:.2f} deg" in text
    assert "Order of assembly" in text and "1. " in text and "5. " in text
    assert "camera" in text.lower()
    # page 3: how to measure the print
    sq = design.reference_square
    for needle in (
        "X = AB",
        "Y = AD",
        "D1 = AC",
        "D2 = BD",
        "lower left seen from the camera",
        "mirrored",
        "D1 = BD, D2 = AC",
        "type every decimal",
        f"Nominal: X = AB = Y = AD = {sq.side_mm:.1f} mm, D1 = AC = D2 = BD = "
        f"{sq.diagonal_mm:.1f} mm",
        f"--as-built X,Y,D1,D2@{sq.side_mm:g}",
        "measures the taping",
    ):
        assert needle in text, needle


def test_the_sheet_rasterises_to_drawings(design, tmp_path):
    out = tmp_path / "out"
    fabricate(
        design,
        out,
        FabricationOptions(formats=["pdf"], bed_mm="220x220", assembly=True),
    )
    _doc, pages, _ = _read(out / "assembly.pdf")
    for i, p in enumerate(pages):
        img = np.asarray(p.render(scale=1.0).to_pil().convert("L"), dtype=float)
        ink = (img < 128).mean()
        assert 0.002 < ink < 0.3, f"page {i + 1} looks empty or black ({ink:.4f})"
    # page 2 has the grey box of both views and the red camera
    rgb = np.asarray(pages[1].render(scale=1.0).to_pil().convert("RGB"), dtype=int)
    red = (rgb[..., 0] > 180) & (rgb[..., 1] < 150) & (rgb[..., 2] < 150)
    assert red.sum() > 100


def test_writing_3mf_leaves_the_locale_alone(tmp_path):
    """lib3mf sets LC_ALL=C; fabricate puts it back (or a later subprocess with
    text=True decodes UTF-8 as ASCII)."""
    import locale

    from focalgrid.calib.camera.model import Camera

    before = locale.setlocale(locale.LC_ALL)
    small = design_pattern(
        DesignParams(camera=Camera(800, 640, 480), plate_width_mm=120)
    )
    fabricate(small, tmp_path / "o", FabricationOptions(formats=["3mf"]))
    assert locale.setlocale(locale.LC_ALL) == before
