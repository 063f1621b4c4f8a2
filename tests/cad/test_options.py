"""cad/options.py: the fabrication options and their parsers (formats, page,
laser sheet, print bed): every spelling the command line takes, and one
InputError naming what was wrong otherwise. Light: no build123d."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from focalgrid.cad import options as fo
from focalgrid.cad.options import Format, Page
from focalgrid.calib.core.errors import InputError


def test_defaults():
    o = fo.FabricationOptions()
    assert tuple(o.formats) == fo.ALL_FORMATS == tuple(Format)
    assert (o.material_mm, o.kerf_mm, o.sheet_mm, o.page) == (
        3.0,
        0.15,
        (600, 400),
        "a4",
    )
    assert o.limits is None and o.adapt is None and o.bed_mm is None
    assert not (o.svg_tiles or o.assembly or o.overwrite)
    with pytest.raises(AttributeError):
        o.kerf_mm = 0.2  # frozen


@pytest.mark.parametrize(
    ("given", "want"),
    [
        ("step,stl", (Format.STEP, Format.STL)),
        (" STEP , .3mf ,, svg", (Format.STEP, Format.THREE_MF, Format.SVG)),
        (["pdf", Format.DXF, "pdf"], (Format.PDF, Format.DXF)),  # once each
        (fo.ALL_FORMATS, fo.ALL_FORMATS),
    ],
)
def test_parse_formats(given, want):
    assert fo.parse_formats(given) == want


@pytest.mark.parametrize(
    ("given", "match"),
    [("step,obj", "unknown format 'obj'"), ("", "no output format"), ([], "no out")],
)
def test_parse_formats_refuses(given, match):
    with pytest.raises(InputError, match=match) as info:
        fo.parse_formats(given)
    if "unknown" in match:
        assert all(f.value in str(info.value) for f in Format)  # lists the known


def test_pages():
    assert fo.parse_page(" Letter ") is Page.LETTER
    assert fo.parse_page(Page.A4) is Page.A4
    assert Page.A4.size_mm == (210.0, 297.0)
    assert Page.LETTER.size_mm == pytest.approx((8.5 * 25.4, 11 * 25.4))
    with pytest.raises(InputError, match="unknown page size 'a3'"):
        fo.parse_page("a3")


@pytest.mark.parametrize("parse", [fo.parse_sheet, fo.parse_bed])
def test_sizes(parse):
    assert parse("600x400") == (600.0, 400.0)
    assert parse("220.5×220") == (220.5, 220.0)
    assert parse((300, 200)) == (300.0, 200.0)
    word = "sheet" if parse is fo.parse_sheet else "bed"
    for bad in ("600", "axb", (1, 2, 3)):
        with pytest.raises(InputError, match=f"{word} size must look like"):
            parse(bad)
    for bad in ("0x400", "600x-1", (math.inf, 10), "nanx10"):
        with pytest.raises(InputError, match=f"{word} size must be positive"):
            parse(bad)


def test_options_import_no_build123d():
    code = "import sys, focalgrid.cad.options; sys.exit('build123d' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
