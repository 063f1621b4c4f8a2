"""``focalgrid design``: the design JSON for the camera given (its f from the
lens, sensor and frame as Blender computes it), the summary and the files it
writes, the optics block with ``--f-number``, the predicted sigma growing with
the square root of kappa, and one-line refusals."""

from __future__ import annotations

import json
import re

import pytest

from focalgrid.calib.camera.model import blender_intrinsics
from focalgrid.calib.pattern.design import Design
from focalgrid.cli import main

CAMERA = ["--lens", "50", "--sensor-width", "36", "--resolution", "960x540"]


def _design(capsys, *extra) -> dict:
    assert main(["design", *CAMERA, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_json_is_the_design_for_that_camera(capsys):
    d = _design(capsys)
    design = Design.from_dict(d)
    f = blender_intrinsics(50.0, 36.0, 960, 540).fx
    assert design.camera.focal_length_px == pytest.approx(f)
    assert (design.camera.width_px, design.camera.height_px) == (960, 540)
    assert design.alpha_deg == pytest.approx(66.42182152, abs=1e-6)
    assert design.stroke_width_px == 4.0 and "optics" not in d


def test_options_reach_the_design(capsys):
    design = Design.from_dict(
        _design(capsys, "--lines", "7", "--alpha", "80", "--stroke-width-px", "5")
    )
    assert design.lines_per_family == 7 and design.alpha_deg == 80.0
    assert design.stroke_width_px == 5.0


def test_summary_and_files(tmp_path, capsys):
    out, plot = tmp_path / "d" / "design.json", tmp_path / "design.png"
    assert main(["design", *CAMERA, "--out", str(out), "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    for head in ("camera", "angles", "pose", "plate", "strokes", "light box"):
        assert re.search(rf"^{head} ", text, re.M), head
    assert f"wrote {out}" in text and f"wrote {plot}" in text
    design = Design.load(out)
    assert f"{design.camera.focal_length_px:.2f} px, 960x540" in text
    assert plot.stat().st_size > 0
    assert not list(out.parent.glob(".*.tmp"))  # written atomically


def _sigma(capsys, kappa: str) -> float:
    assert main(["design", *CAMERA, "--kappa", kappa]) == 0
    m = re.search(r"predicted   σ_f = ([0-9.]+) px", capsys.readouterr().out)
    assert m, "no predicted sigma"
    return float(m.group(1))


def test_the_predicted_sigma_scales_with_the_root_of_kappa(capsys):
    # (sigma printed to 1e-3 px: kappa large enough for the rounding to be 0.1 %)
    assert _sigma(capsys, "50") / _sigma(capsys, "0.5") == pytest.approx(10, rel=3e-3)


def test_f_number_adds_the_optics(capsys):
    d = _design(capsys, "--f-number", "8")
    assert d["optics"]["f_number"] == 8.0
    assert main(["design", *CAMERA, "--f-number", "8"]) == 0
    assert "diffraction" in capsys.readouterr().out.lower()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--focus-mm", "500"], "--focus-mm needs --f-number"),
        (["--optimize-for-optics"], "--optimize-for-optics needs --f-number"),
        (["--lens", "35", "--focal-px", "900"], "--lens or --focal-px"),
    ],
)
def test_refusals_are_one_line(argv, message, capsys, tmp_path):
    out = tmp_path / "d.json"
    assert main(["design", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_distance_and_plate_width_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as info:
        main(["design", "--distance-mm", "800", "--plate-width-mm", "300"])
    assert info.value.code == 2
    assert "not allowed with" in capsys.readouterr().err
