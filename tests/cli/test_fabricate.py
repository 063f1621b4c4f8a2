"""`focalgrid fabricate` on the command line: bad input → exit 2, nothing written."""

from __future__ import annotations

import json

import pytest

import focalgrid.cad as cad
from focalgrid.cad import printable
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.cli import main


@pytest.fixture(scope="module")
def design():
    return design_pattern(DesignParams(camera=Camera(1866.67, 1920, 1080)))


@pytest.fixture
def design_file(design, tmp_path):
    return design.save(tmp_path / "design.json")


def _nothing_in(path) -> bool:
    return not path.exists()


def _no_temp_left(parent) -> bool:
    return not list(parent.glob(".focalgrid-fabricate-*"))


def test_cad_package_import_stays_light():
    import subprocess
    import sys

    code = (
        "import sys, focalgrid.cad; "
        "print('build123d' in sys.modules, 'bpy' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "False"]
    # and no cad module needs bpy (pure core, thin Blender shell)
    code = (
        "import sys; sys.modules['bpy'] = None; sys.modules['mathutils'] = None\n"
        "import focalgrid.cad.fabrication, focalgrid.cad.solids, "
        "focalgrid.cad.mesh3mf, "
        "focalgrid.cad.cutsheet, focalgrid.cad.printable, focalgrid.cad.lightbox, "
        "focalgrid.cli.fabricate"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)


def test_cli_writes_the_requested_formats(design_file, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(
        [
            "fabricate",
            "--design",
            str(design_file),
            "--out",
            str(out),
            "--formats",
            "svg,pdf",
            "--page",
            "letter",
            "--sheet",
            "700x500",
        ]
    )
    assert rc == 0
    names = sorted(p.name for p in out.iterdir())
    assert "pattern_letter.pdf" in names and "pattern.svg" in names
    assert not any(n.endswith((".step", ".stl", ".3mf", ".dxf")) for n in names)
    manifest = json.loads((out / "fabrication.json").read_text())
    assert manifest["sheet_mm"] == [700.0, 500.0]
    assert manifest["page"] == "letter"
    try:
        import pypdfium2
    except ImportError:  # the A4 pages are measured in test_cad_fabricate
        pypdfium2 = None
    if pypdfium2 is not None:
        doc = pypdfium2.PdfDocument(out / "pattern_letter.pdf")
        for i in range(len(doc)):
            assert sorted(doc[i].get_size()) == pytest.approx([612.0, 792.0], abs=0.01)
    printed = capsys.readouterr().out.split()
    assert sorted(p.rsplit("/", 1)[-1] for p in printed) == names
    # running again without --overwrite refuses and changes nothing
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    rc = main(["fabricate", "--design", str(design_file), "--out", str(out)])
    assert rc == 2
    assert "exists" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--sheet", "250x150"], "does not fit"),
        (["--sheet", "big"], "sheet size"),
        (["--material-mm", "40"], "too thick"),
        (["--kerf-mm", "5"], "kerf"),
        (["--formats", "step,obj"], "unknown format"),
        (["--bed", "big"], "bed size"),
        (["--bed", "10x10"], "cannot be split"),
        (["--adapt", "plate"], "--process"),
    ],
)
def test_cli_bad_options_exit_2_and_write_nothing(
    design_file, tmp_path, capsys, extra, match
):
    out = tmp_path / "out"
    rc = main(
        [
            "fabricate",
            "--design",
            str(design_file),
            "--out",
            str(out),
            "--quiet",
            *extra,
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert match in err and err.count("\n") == 1 and "Traceback" not in err
    assert _nothing_in(out) and _no_temp_left(tmp_path)


@pytest.mark.parametrize(
    "content",
    [None, "{not json", json.dumps({"schema": "something else"}), json.dumps([1, 2])],
)
def test_cli_missing_or_malformed_design(tmp_path, capsys, content):
    path = tmp_path / "design.json"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "out"
    rc = main(["fabricate", "--design", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "error" in err and "Traceback" not in err
    assert _nothing_in(out)


def test_truncated_design_is_refused(design, tmp_path, capsys):
    d = json.loads(design.to_json())
    del d["families"][0]["strokes"][0]["p1_mm"]
    path = tmp_path / "design.json"
    path.write_text(json.dumps(d))
    rc = main(["fabricate", "--design", str(path), "--out", str(tmp_path / "o")])
    assert rc == 2 and "malformed" in capsys.readouterr().err


def test_a_failure_midway_leaves_nothing(design, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(printable, "write_pdf_tiles", boom)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="disk on fire"):
        cad.fabricate(design, out, cad.FabricationOptions(formats=["svg", "pdf"]))
    assert _nothing_in(out) and _no_temp_left(tmp_path)


def test_library_accepts_enums_and_strings(design, tmp_path):
    files = cad.fabricate(
        design,
        tmp_path / "a",
        cad.FabricationOptions(formats=[cad.Format.SVG], page=cad.Page.LETTER),
    )
    assert {f.name for f in files} >= {"pattern.svg", "fabrication.json"}
    with pytest.raises(InputError, match="page"):
        cad.fabricate(
            design, tmp_path / "b", cad.FabricationOptions(formats=["svg"], page="a3")
        )
    assert _nothing_in(tmp_path / "b")


def test_cli_a_plate_that_cannot_be_meshed_closed_exits_2(
    design_file, tmp_path, capsys, monkeypatch
):
    """If a body's 3MF mesh keeps a hole that is not one flat missing patch (here
    a box with two adjacent faces gone, put in place of the plate), fabricate
    says so in one line, exits 2 and writes nothing."""
    from build123d import Box, Shell

    from focalgrid.cad import solids

    # keep the faces whose centre is not at z = +5 (top) or y = +5 (a side)
    kept = [f for f in Box(10, 10, 10).faces() if max(f.center().Y, f.center().Z) < 4]
    assert len(kept) == 4
    shell = Shell(kept)
    monkeypatch.setattr(solids, "plate_parts", lambda design: (shell, shell))
    out = tmp_path / "out"
    rc = main(["fabricate", "--design", str(design_file), "--out", str(out),
               "--formats", "3mf", "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2
    assert "cannot write a closed 3MF mesh" in err and "not flat" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert _nothing_in(out) and _no_temp_left(tmp_path)
