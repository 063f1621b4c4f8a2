"""``--process`` on ``focalgrid design`` and ``focalgrid fabricate``: refuse (exit 2,
one line, nothing written) or adapt, and the exported strokes obey the limit."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from focalgrid.calib.pattern.design import Design
from focalgrid.cli import main


def _svg_stroke_widths(path) -> list[float]:
    """Both end widths (mm) of every stroke quadrilateral in an SVG in mm."""
    ns = {"s": "http://www.w3.org/2000/svg"}
    root = ET.parse(path).getroot()
    out = []
    for poly in root.iterfind(".//s:g[@id='strokes']/s:polygon", ns):
        q = np.array(
            [[float(v) for v in p.split(",")] for p in poly.get("points").split()]
        )
        assert q.shape == (4, 2)
        out += [np.linalg.norm(q[3] - q[0]), np.linalg.norm(q[2] - q[1])]
    return out


def test_design_refuses_a_stroke_under_the_nozzle(tmp_path, capsys):
    out = tmp_path / "d.json"
    rc = main(["design", "--process", "fdm", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "0.4 mm FDM nozzle" in err and "--adapt" in err
    assert not out.exists()


@pytest.mark.parametrize("adapt", ["plate", "strokes"])
def test_design_adapts_and_says_so(tmp_path, capsys, adapt):
    out = tmp_path / "d.json"
    rc = main(["design", "--process", "fdm", "--adapt", adapt, "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    line = next(ln for ln in text.splitlines() if ln.startswith("process"))
    assert "fdm" in line and f"adapted: {adapt}" in line
    d = Design.load(out)
    assert (
        min(
            w for f in d.families for s in f.strokes for w in (s.width0_mm, s.width1_mm)
        )
        >= 0.4
    )


def test_design_adapt_without_process_is_an_error(capsys):
    assert main(["design", "--adapt", "plate"]) == 2
    assert "--process" in capsys.readouterr().err


@pytest.fixture
def design_file(tmp_path):
    path = tmp_path / "design.json"
    assert main(["design", "--out", str(path)]) == 0
    return path


def test_fabricate_refuses_the_default_design_for_fdm(design_file, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "out"
    rc = main(
        [
            "fabricate",
            "--design",
            str(design_file),
            "--out",
            str(out),
            "--process",
            "fdm",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "under the 0.4 mm FDM nozzle" in err
    assert not out.exists() and not list(tmp_path.glob(".focalgrid-fabricate-*"))


def test_fabricate_fdm_adapted_exports_no_stroke_under_the_nozzle(
    design_file, tmp_path
):
    out = tmp_path / "out"
    before = _svg_stroke_widths_of_default(design_file, tmp_path)
    assert min(before) < 0.4  # the default design's exported strokes are too narrow
    rc = main(
        [
            "fabricate",
            "--design",
            str(design_file),
            "--out",
            str(out),
            "--formats",
            "svg",
            "--process",
            "fdm",
            "--adapt",
            "strokes",
            "--quiet",
        ]
    )
    assert rc == 0
    widths = _svg_stroke_widths(out / "pattern.svg")
    assert min(widths) >= 0.4 - 1e-4  # the SVG keeps 4 decimals
    manifest = json.loads((out / "fabrication.json").read_text())
    assert manifest["process"]["adapted"] == "strokes"
    assert manifest["plate"]["narrowest_stroke_mm"] >= 0.4
    adapted = Design.load(out / "design_adapted.json")
    assert adapted.stroke_width_px > 4.0
    assert "assembly.pdf" in manifest["files"]  # --process implies the sheet
    assert "lightbox_part1.stl" not in manifest["files"]  # no STL asked for


def _svg_stroke_widths_of_default(design_file, tmp_path):
    out = tmp_path / "plain"
    assert (
        main(
            [
                "fabricate",
                "--design",
                str(design_file),
                "--out",
                str(out),
                "--formats",
                "svg",
                "--quiet",
            ]
        )
        == 0
    )
    manifest = json.loads((out / "fabrication.json").read_text())
    # without a flag, nothing new is written
    assert "process" not in manifest and "printed_parts" not in manifest
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["fabrication.json", "pattern.svg", "lightbox_diffuser.svg"]
        + [n for n in manifest["files"] if re.fullmatch(r"lightbox_sheet\d\.svg", n)]
    )
    return _svg_stroke_widths(out / "pattern.svg")
