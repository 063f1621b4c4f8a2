"""The hostile-input table (issue 25): every command, fed bad option values,
damaged or hostile input files, and outputs it cannot write, exits with status 2
and exactly one stderr line ``focalgrid COMMAND: error: ...`` that names the
input, prints no traceback and leaves nothing behind (the case's folder and the
shared inputs are byte for byte as before).

The cases run in this process through ``cli.main`` with the file descriptors
captured (``capfd``: a decoder writing to descriptor 2 would show); the ones
where the process itself matters (signals, file-size limits, closed pipes,
read-only folders, concurrent writers) are in ``test_hostile_process.py``.
"""

from __future__ import annotations

import errno
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from hostile import (
    DESIGN_VARIANTS,
    camera_files,
    design_variants,
    png_header,
    snapshot,
    write_grid,
)

from focalgrid.cli import main

W, H = 640, 480


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> Path:
    """The inputs every case reads (never written by a case)."""
    a = tmp_path_factory.mktemp("hostile-inputs")
    img = write_grid(a)
    png = (a / "grid.png").read_bytes()
    (a / "trunc.png").write_bytes(png[: len(png) // 2])
    _ok, jpg = cv2.imencode(".jpg", img)
    (a / "trunc.jpg").write_bytes(jpg.tobytes()[: len(jpg) // 3])
    _ok, tif = cv2.imencode(".tif", img)
    (a / "trunc.tif").write_bytes(tif.tobytes()[: len(tif) // 2])
    (a / "text.png").write_text("not a picture\n")
    (a / "empty.png").write_bytes(b"")
    cv2.imwrite(str(a / "one.png"), np.zeros((1, 1), np.uint8))
    cv2.imwrite(str(a / "white.png"), np.full((H, W), 255, np.uint8))
    (a / "huge.png").write_bytes(png_header(100000, 100000) + b"\0" * 64)
    (a / "wide.png").write_bytes(png_header(30000, 30000) + b"\0" * 64)
    (a / "zero.png").write_bytes(png_header(0, 480) + b"\0" * 64)
    (a / "dir.png").mkdir()
    (a / "dir.mp4").mkdir()
    (a / "loop.png").symlink_to("loop.png")
    (a / "broken.png").symlink_to("nothing-here.png")
    (a / "text.mp4").write_text("hello\n")
    (a / "empty.mp4").write_bytes(b"")
    cams = a / "cams"
    cams.mkdir()
    for name, text in camera_files().items():
        (cams / name).write_bytes(text.encode("utf-8", "surrogateescape"))
    (cams / "big.yml").write_text("%YAML:1.0\n---\n" + "# pad\n" * 200000)
    designs = a / "designs"
    designs.mkdir()
    good = json.loads((a / "design.json").read_text())
    for name, text in design_variants(good).items():
        (designs / name).write_text(text)
    with open(designs / "huge.json", "wb") as fh:  # sparse: no disk used
        fh.truncate(17 << 20)
    (designs / "loop.json").symlink_to("loop.json")
    ASSETS[:] = [a]
    return a


#: The inputs' folder, once made (for the setups that copy from it).
ASSETS: list[Path] = []


@dataclass(frozen=True)
class Case:
    """One hostile run: the argv ({A}: the inputs, {T}: the case's own folder),
    a word the error line must hold (naming the input or the problem), and a
    setup of the case's folder."""

    argv: tuple[str, ...]
    expect: str
    setup: str = ""


def _c(argv: str, expect: str, setup: str = "") -> Case:
    """A case whose arguments are separated by spaces."""
    return Case(tuple(argv.split()), expect, setup)


def _a(*argv: str, expect: str, setup: str = "") -> Case:
    """A case whose arguments may hold spaces or be empty."""
    return Case(tuple(argv), expect, setup)


G = "calibrate {A}/grid.png"
CASES: dict[str, Case] = {
    # ---- option values (the parser)
    "resolution-0x0": _c("design --resolution 0x0", "resolution"),
    "resolution-huge": _c("design --resolution 99999x99999", "65536"),
    "resolution-exp": _c("design --resolution 1e9x1e9", "resolution"),
    "resolution-empty": _a("design", "--resolution", "", expect="--resolution"),
    "lens-nan": _c("design --lens nan", "--lens"),
    "lens-inf": _c("design --lens inf", "--lens"),
    "lens-minus-inf": _c("design --lens=-inf", "--lens"),
    "lens-1e309": _c("design --lens 1e309", "--lens"),
    "lens-empty": _a("design", "--lens", "", expect="--lens"),
    "lens-minus-zero": _c("design --lens=-0", "positive"),
    "lens-negative": _c("design --lens=-35", "positive"),
    "lens-twice": _c("design --lens 35 --lens 50", "twice"),
    "lens-absurd": _c("design --lens 1e300", "--lens"),
    "focal-px-absurd": _c("design --focal-px 1e300", "--focal-px"),
    "focal-and-lens": _c("design --focal-px 500 --lens 35", "not both"),
    "kappa-negative": _c("design --kappa=-1", "--kappa"),
    "kappa-zero": _c("design --kappa 0", "--kappa"),
    "lines-exp": _c("design --lines 1e3", "--lines"),
    "lines-digits": _c("design --lines 99999999999999999999999", "--lines"),
    "lines-negative": _c("design --lines=-5", "lines"),
    "lines-zero": _c("design --lines 0", "lines"),
    "alpha-nan": _c("design --alpha nan", "--alpha"),
    "alpha-zero": _c("design --alpha 0", "α"),
    "alpha-180": _c("design --alpha 180", "α"),
    "beta-90": _c("design --beta 90", "β"),
    "beta-minus-zero": _c("design --beta=-0", "β"),
    "margin-half": _c("design --margin 0.5", "margin"),
    "margin-negative": _c("design --margin=-0.1", "margin"),
    "stroke-zero": _c("design --stroke-width-px 0", "--stroke-width-px"),
    "sensor-fit-bogus": _c("design --sensor-fit BOGUS", "--sensor-fit"),
    "unknown-option": _c("design --bogus 1", "unrecognized"),
    "pp-nan": _c("design --principal-point nan,1", "--principal-point"),
    "pp-three": _c("design --principal-point 1,2,3", "--principal-point"),
    "f-number-zero": _c("design --f-number 0", "--f-number"),
    "wavelength-nan": _c("design --wavelength-nm nan", "--wavelength-nm"),
    "distance-and-plate": _c(
        "design --distance-mm 10 --plate-width-mm 10", "--plate-width-mm"
    ),
    "focus-without-f-number": _c("design --focus-mm 100", "--f-number"),
    "nozzle-zero": _c("design --process fdm --nozzle-mm 0", "--nozzle-mm"),
    "adapt-without-process": _c("design --adapt plate", "--process"),
    "dpi-inf": _c("design --process print --dpi inf", "--dpi"),
    "no-command": _c("--bogus", "focalgrid"),
    # ---- design's outputs
    "design-out-folder": _c("design --out {T}/folder", "folder", "folder"),
    "design-out-dev-full": _c("design --out /dev/full", "No space"),
    "design-out-loop": _c("design --out {T}/loop.json", "symbolic", "loop"),
    "design-plot-bad-ending": _c(
        "design --out {T}/d.json --plot {T}/p.xyz", "cannot draw"
    ),
    "design-plot-no-ending": _c("design --out {T}/d.json --plot {T}/bad", "bad"),
    "design-plot-folder": _c("design --plot {T}/folder", "folder", "folder"),
    "design-same-path": _c("design --out {T}/x.png --plot {T}/x.png", "same file"),
    "design-out-under-file": _c(
        "design --out {T}/file.txt/x.json", "not a folder", "file"
    ),
    "design-keeps-old-file": _c(
        "design --out {T}/old.json --plot {T}/old.xyz", "cannot draw", "old"
    ),
    "design-out-empty": _a("design", "--out", "", expect="--out"),
    "design-plot-blank": _a("design", "--plot", "  ", expect="--plot"),
    "design-stdout-full": _c("design --json", "standard output", "full-stdout"),
    "design-stdout-pipe": _c("design", "standard output", "broken-pipe"),
    "design-stdout-pipe-out": _c(
        "design --out {T}/d.json", "Broken pipe", "broken-pipe"
    ),
    # ---- theory
    "theory-plot-file": _c("theory --plot {T}/file.txt", "not a folder", "file"),
    "theory-plot-dev-full": _c("theory --plot /dev/full", "not a folder"),
    "theory-plot-empty": _a("theory", "--plot", "", expect="--plot"),
    "theory-stdout-full": _c("theory --json", "standard output", "full-stdout"),
    "theory-stdout-pipe-plot": _c(
        "theory --plot {T}/figures", "Broken pipe", "broken-pipe"
    ),
    "theory-twice": _c("theory --plot {T}/a --plot {T}/b", "twice"),
    # ---- calibrate: images
    "image-missing": _c("calibrate {A}/missing.png", "no such image file"),
    "image-unicode-missing": _c("calibrate {A}/pâte-ü.png", "pâte-ü.png"),
    "image-empty": _c("calibrate {A}/empty.png", "empty"),
    "image-folder": _c("calibrate {A}/dir.png", "folder"),
    "image-loop": _c("calibrate {A}/loop.png", "symbolic link"),
    "image-broken-link": _c("calibrate {A}/broken.png", "symbolic link"),
    "image-truncated-png": _c("calibrate {A}/trunc.png", "libpng"),
    "image-truncated-jpeg": _c("calibrate {A}/trunc.jpg", "trunc.jpg"),
    "image-truncated-tiff": _c("calibrate {A}/trunc.tif", "trunc.tif"),
    "image-text": _c("calibrate {A}/text.png", "not an image"),
    "image-1x1": _c("calibrate {A}/one.png", "64 px"),
    "image-white": _c("calibrate {A}/white.png", "strokes"),
    "image-header-100000": _c("calibrate {A}/huge.png", "limit"),
    "image-header-30000": _c("calibrate {A}/wide.png", "--max-pixels"),
    "image-header-zero": _c("calibrate {A}/zero.png", "damaged"),
    "image-over-max-pixels": _c(G + " --max-pixels 1000", "limit"),
    "max-pixels-zero": _c(G + " --max-pixels 0", "--max-pixels"),
    "max-pixels-nan": _c(G + " --max-pixels nan", "--max-pixels"),
    "max-pixels-fraction": _c(G + " --max-pixels 0.5", "--max-pixels"),
    "glob-no-match": _c("calibrate {A}/nomatch*.png", "no file matches"),
    "images-one-overlay": _c(
        "calibrate {A}/grid.png {A}/grid.png --overlay {T}/o.png", "--overlay"
    ),
    # ---- calibrate: videos
    "video-text": _c("calibrate {A}/text.mp4", "moov"),
    "video-empty": _c("calibrate {A}/empty.mp4", "cannot read the video"),
    "video-folder": _c("calibrate {A}/dir.mp4", "folder"),
    "fps-zero": _c(G + " --per-frame {T}/f.csv --fps 0", "--fps"),
    "fps-nan": _c(G + " --per-frame {T}/f.csv --fps nan", "--fps"),
    "per-frame-folder": _c(G + " --per-frame {T}/folder", "folder", "folder"),
    "per-frame-missing-folder": _c(G + " --per-frame {T}/no/f.csv", "folder"),
    # ---- calibrate: numbers
    "angle-nan": _c(G + " --angle nan", "--angle"),
    "angle-1e309": _c(G + " --angle 1e309", "--angle"),
    "angle-zero": _c(G + " --angle 0", "angle"),
    "angle-180": _c(G + " --angle 180", "angle"),
    "confidence-one": _c(G + " --confidence 1", "confidence"),
    "confidence-nan": _c(G + " --confidence nan", "--confidence"),
    "min-tilt-nan": _c(G + " --min-tilt nan", "--min-tilt"),
    "min-tilt-inf": _c(G + " --min-tilt inf", "--min-tilt"),
    "sensor-width-zero": _c(G + " --sensor-width 0", "sensor"),
    "kappa-choice": _c(G + " --kappa bogus", "--kappa"),
    "target-choice": _c(G + " --target bogus", "--target"),
    # ---- calibrate: distortion text
    "distortion-empty": _a(*G.split(), "--distortion", "", expect="--distortion"),
    "distortion-nan": _c(G + " --distortion nan", "finite"),
    "distortion-six": _c(G + " --distortion 1,2,3,4,5,6", "--distortion"),
    "distortion-words": _c(G + " --distortion a,b", "--distortion"),
    "distortion-1e309": _c(G + " --distortion 1e309", "finite"),
    "distortion-f-zero": _c(G + " --distortion 0.1@0", "reference focal"),
    "distortion-f-nan": _c(G + " --distortion 0.1@nan", "reference focal"),
    "distortion-f-negative": _c(G + " --distortion=0.1@-5", "reference focal"),
    "distortion-f-empty": _c(G + " --distortion 0.1@", "@F"),
    "distortion-folds": _c(G + " --distortion=-0.5@500", "folds over"),
    "distortion-1e308": _c(G + " --distortion 1e308", "not a lens"),
    "distortion-and-file": _c(
        G + " --distortion 0.1 --camera-file {A}/cams/k1_folds.json", "not both"
    ),
    # ---- calibrate: principal point
    "pp-arg-nan": _c(G + " --principal-point nan,5", "--principal-point"),
    "pp-arg-1e309": _c(G + " --principal-point 1e309,0", "--principal-point"),
    "pp-arg-empty": _a(*G.split(), "--principal-point", "", expect="--principal-point"),
    "pp-file-deep": _c(G + " --principal-point {A}/cams/deep.json", "nests"),
    # ---- calibrate: board and cell
    "board-0x6": _c(G + " --board 0x6", "3x3"),
    "board-empty": _a(*G.split(), "--board", "", expect="--board"),
    "board-nan": _c(G + " --board nanxnan", "board"),
    "board-exp": _c(G + " --board 1e9x1e9", "board"),
    "board-negative": _c(G + " --board=-9x6", "board"),
    "board-huge": _c(G + " --board 99999x99999", "at most"),
    "board-digits": _c(G + " --board " + "9" * 5000 + "x6", "board"),
    "cell-zero": _c(G + " --board 9x6 --cell 0,1", "cell"),
    "cell-nan": _c(G + " --board 9x6 --cell nan,1", "cell"),
    "cell-1e309": _c(G + " --board 9x6 --cell 1e309,1", "cell"),
    "cell-empty": _a(*G.split(), "--cell", "", expect="--cell"),
    # ---- calibrate: exports and overlays
    "export-empty": _a(*G.split(), "--export", "", expect="--export"),
    "export-format": _c(G + " --export bogus={T}/x", "unknown format"),
    "export-no-path": _c(G + " --export json=", "FORMAT=PATH"),
    "export-folder": _c(G + " --export json={T}/folder", "folder", "folder"),
    "export-missing-folder": _c(G + " --export json={T}/no/x.json", "folder"),
    "export-twice": _c(
        G + " --export json={T}/x.json --export opencv={T}/x.json", "twice"
    ),
    "overlay-bad-ending": _c(G + " --overlay {T}/o.xyz", "overlay"),
    "overlay-folder": _c(G + " --overlay {T}/folder", "folder", "folder"),
    "overlay-missing-folder": _c(G + " --overlay {T}/no/o.png", "folder"),
    "overlay-and-export-one-step": _c(
        G + " --overlay {T}/o.png --export json={T}/no/x.json", "folder"
    ),
    "overlay-over-its-image": _c(
        "calibrate {T}/mine.png --overlay {T}/mine.png", "inputs", "image"
    ),
    "export-over-the-camera-file": _c(
        "calibrate {T}/mine.png --camera-file {T}/cam.json --export json={T}/cam.json",
        "inputs",
        "image",
    ),
    "calibrate-stdout-full": _c(
        G + " --json --overlay {T}/o.png", "standard output", "full-stdout"
    ),
    # ---- lens
    "lens-missing-photo": _c("lens {A}/missing.jpg", "missing.jpg"),
    "lens-board": _c("lens {A}/grid.png --board 0x0", "3x3"),
    "lens-out-folder": _c("lens {A}/grid.png -o {T}/folder", "folder", "folder"),
    "lens-out-missing-folder": _c("lens {A}/grid.png -o {T}/no/c.json", "folder"),
    "lens-kalibr-k3": _c("lens {A}/grid.png --export kalibr={T}/k.yaml", "--fix-k3"),
    "lens-max-pixels": _c("lens {A}/grid.png --max-pixels 10", "limit"),
    # ---- fabricate
    "fabricate-no-design": _c("fabricate --out {T}/o", "--design"),
    "fabricate-design-missing": _c(
        "fabricate --design {A}/designs/missing.json --out {T}/o", "no such design"
    ),
    "fabricate-design-folder": _c(
        "fabricate --design {A}/designs --out {T}/o", "folder"
    ),
    "fabricate-design-loop": _c(
        "fabricate --design {A}/designs/loop.json --out {T}/o", "symbolic link"
    ),
    "fabricate-design-huge": _c(
        "fabricate --design {A}/designs/huge.json --out {T}/o", "at most"
    ),
    "fabricate-out-file": _c(
        "fabricate --design {A}/design.json --out {T}/file.txt", "not a folder", "file"
    ),
    "fabricate-out-dev-full": _c(
        "fabricate --design {A}/design.json --out /dev/full", "not a folder"
    ),
    "fabricate-formats": _c(
        "fabricate --design {A}/design.json --out {T}/o --formats bogus", "format"
    ),
    "fabricate-formats-empty": _a(
        "fabricate",
        "--design",
        "{A}/design.json",
        "--out",
        "{T}/o",
        "--formats",
        "",
        expect="--formats",
    ),
    "fabricate-sheet": _c(
        "fabricate --design {A}/design.json --out {T}/o --sheet 0x0", "sheet"
    ),
    "fabricate-sheet-nan": _c(
        "fabricate --design {A}/design.json --out {T}/o --sheet nanxnan", "sheet"
    ),
    "fabricate-bed": _c(
        "fabricate --design {A}/design.json --out {T}/o --bed 0x0", "bed"
    ),
    "fabricate-material": _c(
        "fabricate --design {A}/design.json --out {T}/o --material-mm 0", "material"
    ),
    "fabricate-kerf": _c(
        "fabricate --design {A}/design.json --out {T}/o --kerf-mm=-1", "kerf"
    ),
    "fabricate-page": _c(
        "fabricate --design {A}/design.json --out {T}/o --page bogus", "--page"
    ),
    # ---- verify, study, demo (refused before anything renders)
    "verify-resolution": _c("verify --resolution 0x0 --out {T}/v", "resolution"),
    "verify-lens-nan": _c("verify --lens nan --out {T}/v", "--lens"),
    "verify-samples": _c("verify --samples 0 --out {T}/v", "samples"),
    "verify-percentage": _c("verify --percentage 0 --out {T}/v", "percentage"),
    "verify-k1": _c("verify --k1 2 --out {T}/v", "k1"),
    "verify-out-file": _c("verify --out {T}/file.txt", "not a folder", "file"),
    "verify-engine": _c("verify --engine bogus", "--engine"),
    "study-trials": _c("study --trials 0", "--trials"),
    "study-out-file": _c("study --out {T}/file.txt", "not a folder", "file"),
    "demo-resolution": _c("demo --resolution 0x0 --out {T}/d", "resolution"),
    "demo-out-file": _c("demo --out {T}/file.txt", "not a folder", "file"),
}
# every hostile camera file through --camera-file
for _name in [*sorted(camera_files()), "big.yml", "missing.yml"]:
    CASES[f"camera-file-{_name}"] = _c(G + f" --camera-file {{A}}/cams/{_name}", _name)
# every damaged design through fabricate
for _name in (*DESIGN_VARIANTS, "huge.json", "loop.json"):
    CASES[f"design-file-{_name}"] = _c(
        f"fabricate --design {{A}}/designs/{_name} --out {{T}}/o", "design"
    )


def test_the_table_has_at_least_100_cases():
    assert len(CASES) >= 100, len(CASES)


class _FullStdout:
    """A standard output on a full disk: every write fails with ENOSPC."""

    def write(self, text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def flush(self):
        pass

    def isatty(self):
        return False


class _BrokenPipe(_FullStdout):
    """A standard output whose reader has gone (``| head -c0``)."""

    def write(self, text):
        raise BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE))


def _prepare(setup: str, t: Path, monkeypatch) -> None:
    if setup == "folder":
        (t / "folder").mkdir()
    elif setup == "loop":
        (t / "loop.json").symlink_to("loop.json")
    elif setup == "file":
        (t / "file.txt").write_text("keep me\n")
    elif setup == "old":
        (t / "old.json").write_text('{"keep": "me"}\n')
    elif setup == "image":
        import shutil

        shutil.copy(ASSETS[0] / "grid.png", t / "mine.png")
        (t / "cam.json").write_text(
            json.dumps({"camera_matrix": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]})
        )
    elif setup == "full-stdout":
        monkeypatch.setattr(sys, "stdout", _FullStdout())
    elif setup == "broken-pipe":
        monkeypatch.setattr(sys, "stdout", _BrokenPipe())


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_case(name, assets, tmp_path, capfd, monkeypatch):
    case = CASES[name]
    t = tmp_path / "case"
    t.mkdir()
    _prepare(case.setup, t, monkeypatch)
    argv = [a.replace("{A}", str(assets)).replace("{T}", str(t)) for a in case.argv]
    before, inputs = snapshot(t), snapshot(assets)
    rc = main(argv)
    monkeypatch.undo()
    _out, err = capfd.readouterr()
    lines = err.splitlines()
    command = argv[0] if not argv[0].startswith("-") else None
    prefix = f"focalgrid {command}: error: " if command else "focalgrid: error: "
    assert rc == 2, (rc, err)
    assert len(lines) == 1, err
    assert lines[0].startswith(prefix), lines[0]
    assert "Traceback" not in err
    assert case.expect.lower() in lines[0].lower(), lines[0]
    assert snapshot(t) == before, "the run left something behind"
    assert snapshot(assets) == inputs


def test_a_good_run_still_works(assets, tmp_path, capfd):
    """The cases' inputs are hostile, not the command: the same commands with
    good values succeed (so that the table cannot pass by refusing everything)."""
    out = tmp_path / "d.json"
    assert main(["design", "--out", str(out), "--plot", str(tmp_path / "p.png")]) == 0
    assert out.is_file() and (tmp_path / "p.png").stat().st_size > 0
    rc = main(
        [
            "calibrate",
            str(assets / "grid.png"),
            "--overlay",
            str(tmp_path / "o.png"),
            "--export",
            f"json={tmp_path / 'c.json'}",
            "--json",
        ]
    )
    got = capfd.readouterr()
    assert rc == 0, got.err
    assert got.err == ""  # no progress off a terminal, no decoder messages
    assert cv2.imread(str(tmp_path / "o.png")) is not None
    assert main(["theory", "--plot", str(tmp_path / "fig")]) == 0
    assert len(list((tmp_path / "fig").iterdir())) == 4
