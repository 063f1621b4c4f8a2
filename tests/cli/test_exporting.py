"""``--export FORMAT=PATH`` on ``focalgrid calibrate`` and ``focalgrid lens``, and
``--camera-file`` reading every exported format back; bad input exits 2 with one
line and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.camerafile import CameraModel
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.camera.readers import read_camera_file
from focalgrid.calib.camera.writers import FORMATS, format_camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import exporting, main

W, H = 640, 480
NAMES = {
    "opencv": "camera.yml",
    "ros": "camera_info.yaml",
    "colmap": "cameras.txt",
    "kalibr": "camchain.yaml",
    "json": "camera.json",
    "blender": "blender.json",
}
DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "opencv-left"


@pytest.fixture(scope="module")
def photo(tmp_path_factory) -> Path:
    cam = Camera(35.0 / 36.0 * W, W, H, ((W - 1) / 2, (H - 1) / 2))
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    img = sy.render_design(
        design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(11)
    ).image
    path = tmp_path_factory.mktemp("photo") / "grid.png"
    cv2.imwrite(str(path), img)
    return path


def _exports(folder: Path, formats=FORMATS) -> list[str]:
    out = []
    for f in formats:
        out += ["--export", f"{f}={folder / NAMES[f]}"]
    return out


def test_the_parser_lists_the_formats_calib_writes():
    assert exporting.FORMATS == FORMATS


def test_calibrate_exports_every_format_and_reads_each_back(photo, tmp_path, capsys):
    formats = [f for f in FORMATS if f != "kalibr"]  # k1 only: kalibr holds it too
    assert main(["calibrate", str(photo), "--json", *_exports(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [e["format"] for e in out["exported"]] == list(FORMATS)
    f = out["focal_length_px"]
    cx, cy = out["principal_point_px"]
    for fmt in FORMATS:
        cf = read_camera_file(tmp_path / NAMES[fmt])
        assert cf.image_size == (W, H), fmt
        assert np.allclose(cf.K, [[f, 0, cx], [0, f, cy], [0, 0, 1]], rtol=1e-12)
    js = json.loads((tmp_path / "camera.json").read_text())
    assert js["std_px"] == pytest.approx(out["std_px"], rel=1e-12)
    assert js["interval_px"] == pytest.approx(out["ci_px"], rel=1e-12)
    # --camera-file takes each of them: the same principal point back
    for fmt in formats:
        assert (
            main(
                [
                    "calibrate",
                    str(photo),
                    "--json",
                    "--camera-file",
                    str(tmp_path / NAMES[fmt]),
                ]
            )
            == 0
        ), fmt
        again = json.loads(capsys.readouterr().out)
        assert again["principal_point_px"] == pytest.approx([cx, cy], abs=1e-9), fmt


def test_calibrate_text_output_names_the_files(photo, tmp_path, capsys):
    assert main(["calibrate", str(photo), *_exports(tmp_path, ["colmap"])]) == 0
    text = capsys.readouterr().out
    assert f"exported       colmap: {tmp_path / 'cameras.txt'}" in text


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("yaml=out.yml", "unknown format 'yaml'"),
        ("opencv", "FORMAT=PATH"),
        ("json=/nonexistent-folder/c.json", "does not exist"),
    ],
)
def test_bad_export_exits_2_and_writes_nothing(photo, tmp_path, capsys, value, why):
    good = tmp_path / "good.json"
    args = ["calibrate", str(photo), "--export", f"json={good}", "--export", value]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0]
    assert not good.exists()


def test_unwritable_folder_exits_2(photo, tmp_path, capsys, monkeypatch):
    """A folder the user may not write to (simulated: CI runs as root, who may write
    anywhere, so ``os.access`` is told the folder is locked)."""
    import os

    real = os.access
    locked = tmp_path / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda p, m: real(p, m) and p != locked)
    good = tmp_path / "good.yml"
    args = ["calibrate", str(photo), "--export", f"opencv={good}"]
    args += ["--export", f"ros={locked / 'c.yaml'}"]
    assert main(args) == 2
    assert "not writable" in capsys.readouterr().err
    assert not good.exists()


def test_camera_file_for_another_image_size_exits_2(photo, tmp_path, capsys):
    cam = CameraModel(np.array([[600.0, 0, 399.5], [0, 600, 299.5], [0, 0, 1]]))
    for fmt in ("colmap", "json", "opencv"):
        path = tmp_path / NAMES[fmt]
        model = CameraModel(cam.K, None, (800, 600))
        path.write_text(format_camera(model, fmt))
        assert main(["calibrate", str(photo), "--camera-file", str(path)]) == 2
        err = capsys.readouterr().err
        assert "800x600" in err and f"{W}x{H}" in err, fmt


def test_camera_file_in_no_known_format_exits_2(photo, tmp_path, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("focal length about 600 px, measured by eye\n")
    assert main(["calibrate", str(photo), "--camera-file", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read" in err[0] and "COLMAP" in err[0]


@pytest.mark.skipif(not DATA.is_dir(), reason="the sample photos are not here")
def test_lens_exports(tmp_path, capsys):
    photos = sorted(map(str, DATA.glob("left*.jpg")))
    cam = tmp_path / "lens.json"
    args = ["lens", *photos, "--quiet", "-o", str(cam)]
    formats = [f for f in FORMATS if f != "kalibr"]
    assert main([*args, *_exports(tmp_path, formats)]) == 0
    capsys.readouterr()
    ref = read_camera_file(cam)
    for fmt in formats:
        cf = read_camera_file(tmp_path / NAMES[fmt])
        assert np.allclose(cf.K, ref.K, rtol=1e-9, atol=0), fmt
        assert np.allclose(cf.dist, ref.dist, rtol=1e-9, atol=0), fmt
        assert cf.image_size == ref.image_size == (640, 480)
    # the jackknife covariance and its dof come along in opencv and json
    for fmt in ("opencv", "json"):
        cf = read_camera_file(tmp_path / NAMES[fmt])
        assert np.allclose(cf.uncertainty.cov, ref.uncertainty.cov, rtol=1e-12)
        assert cf.uncertainty.dof == ref.uncertainty.dof
    # five coefficients: kalibr's radtan cannot hold k3, and nothing is written
    out = tmp_path / "again"
    out.mkdir()
    assert main([*args[:-2], *_exports(out, ["json", "kalibr"])]) == 2
    assert "k3" in capsys.readouterr().err
    assert list(out.iterdir()) == []
