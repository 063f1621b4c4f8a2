"""``focalgrid calibrate --as-built / --as-built-sigma / --process / --design /
--angle estimate``: the pattern's source and part of sigma in the text and the
JSON (the default case too), the design's directions and process, the joint's
angle and its interval, and every refusal one line with exit status 2."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, PatternOptions, calibrate
from focalgrid.calib.camera import Camera
from focalgrid.calib.pattern import (
    DesignParams,
    MakerLimits,
    design_pattern,
    pose_matrix,
    readings_from_metric,
)
from focalgrid.calib.synth.synthetic import printer_affine, render_design
from focalgrid.cli import main

CAM = Camera(35.0 / 36.0 * 960, 960, 540)
A = printer_affine(1.0025, 0.998, 0.1)
READINGS = (
    ",".join(f"{v:.1f}" for v in readings_from_metric(A.T @ A, (185.0, 185.0))) + "@185"
)


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    """The design (saved, made by FDM), and renders of one mis-made print at
    three tilts and at three rolls of the design's tilt."""
    folder = tmp_path_factory.mktemp("asbuilt")
    design = design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))
    fdm = replace(design, extra={"fabrication": {"process": "fdm"}})
    design.save(folder / "design.json")
    fdm.save(folder / "fdm.json")
    paths = {}
    poses = {"t35": (35.0, 0.0), "t49": (design.beta_deg, 0.0), "t60": (60.0, 0.0)}
    poses |= {"r20": (design.beta_deg, 20.0), "r-30": (design.beta_deg, -30.0)}
    for k, (name, (beta, roll)) in enumerate(poses.items()):
        d = replace(
            design, T_cam_plate=pose_matrix(math.radians(beta), design.distance_mm)
        )
        si = render_design(
            d,
            print_affine=A,
            roll_deg=roll,
            noise=0.02,
            blur_px=0.6,
            rng=np.random.default_rng(50 + k),
        )
        paths[name] = folder / f"{name}.png"
        cv2.imwrite(str(paths[name]), si.image)
    paths["angle"] = si.angle_deg
    return folder, design, paths


def _run(capsys, *argv):
    rc = main(["calibrate", *map(str, argv), "--no-estimate-distortion"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _json(capsys, *argv):
    rc, out, err = _run(capsys, *argv, "--json")
    assert rc == 0, err
    return json.loads(out)


def test_the_default_is_the_print_process_and_says_so(shots, capsys):
    _, _, p = shots
    d = _json(capsys, p["t49"])
    assert d["pattern"]["source"] == "default" and d["pattern"]["process"] == "print"
    assert d["std_pattern_px"] > 0
    assert d["std_px"] == pytest.approx(
        math.hypot(d["std_lines_px"], d["std_pattern_px"])
    )
    assert d["std_pattern_px"] <= 0.007 * d["focal_length_px"]
    rc, text, _ = _run(capsys, p["t49"])
    assert rc == 0
    assert "pattern        default tolerance for --process print" in text
    assert "sigma parts    lines" in text and ", pattern " in text
    assert "the pattern's part is 0.5" in text
    # the same f as the library's exact (the default changes sigma only)
    ref = calibrate(
        p["t49"], CalibrationOptions(pattern=PatternOptions.exact())
    ).focal_length_px
    assert d["focal_length_px"] == ref


def test_readings_exact_process_and_design(shots, capsys):
    folder, design, p = shots
    f = CAM.focal_length_px
    d = _json(capsys, p["t49"], "--as-built", READINGS, "--as-built-sigma", "0.05")
    assert d["pattern"]["source"] == "readings"
    assert d["pattern"]["shape"]["readings"]["resolution_mm"] == [0.1] * 4
    lo, hi = d["ci95_px"]
    assert lo <= f <= hi and abs(d["focal_length_px"] / f - 1) <= 1e-3
    assert d["angle_deg"] == pytest.approx(p["angle"], abs=0.05)
    e = _json(capsys, p["t49"], "--as-built", "exact")
    assert e["std_pattern_px"] == 0 and e["pattern"]["source"] == "exact"
    assert e["angle_deg"] == pytest.approx(design.alpha_deg, abs=1e-12)
    fdm = _json(capsys, p["t49"], "--process", "fdm")
    assert fdm["pattern"]["process"] == "fdm"
    by_design = _json(capsys, p["t49"], "--design", folder / "fdm.json")
    assert by_design["pattern"]["process"] == "fdm"
    assert by_design["pattern"]["directions_deg"] == [
        fam.direction_deg for fam in design.families
    ]
    over = _json(
        capsys, p["t49"], "--design", folder / "fdm.json", "--process", "laser"
    )
    assert over["pattern"]["process"] == "laser"


def test_several_views_share_the_print(shots, capsys):
    """Three rolls: the joint pattern part is the views' own (never shrunk);
    three tilts with --angle estimate: the print's angle inside angle_ci95_deg
    (at --confidence: angle_ci_deg), f within 0.3 % and inside."""
    _, _, p = shots
    d = _json(capsys, p["t49"], p["r20"], p["r-30"])
    j = d["joint"]
    own = [v["std_pattern_px"] for v in d["views"]]
    assert j["std_pattern_px"] == pytest.approx(np.mean(own), rel=0.02)
    assert j["pattern"]["shared"] and not j["pattern"]["estimated"]
    d = _json(capsys, p["t35"], p["t49"], p["t60"], "--angle", "estimate")
    j = d["joint"]
    lo, hi = j["angle_ci95_deg"]
    assert lo <= p["angle"] <= hi
    assert j["angle_ci_deg"] == j["angle_ci95_deg"]
    f = CAM.focal_length_px
    assert abs(j["focal_length_px"] / f - 1) <= 3e-3
    lo, hi = j["ci95_px"]
    assert lo <= f <= hi
    assert j["pattern"]["estimated"]
    d = _json(
        capsys,
        p["t35"],
        p["t49"],
        p["t60"],
        "--angle",
        "estimate",
        "--confidence",
        "0.5",
    )
    lo, hi = d["joint"]["angle_ci_deg"]
    lo95, hi95 = d["joint"]["angle_ci95_deg"]
    assert lo95 < lo < hi < hi95
    rc, text, _ = _run(capsys, p["t35"], p["t49"], p["t60"], "--angle", "estimate")
    assert rc == 0 and "estimated from the views" in text


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--as-built", "185,185,262@185"], "four readings"),
        (
            ["--as-built", "185.3,184.9,261.8,261.3@185", "--as-built-sigma", "0.05"],
            "inconsistent",
        ),
        (["--as-built-sigma", "0.1"], "give the readings"),
        (["--as-built", "exact", "--as-built-sigma", "0.1"], "give the readings"),
        (["--angle", "estimate"], "two or more views"),
        (["--angle", "60", "--design", "DESIGN"], "give --angle or --design"),
        (["--design", "MISSING"], "cannot read design file"),
        (["--board", "9x6", "--design", "DESIGN"], "checkerboard"),
        (
            ["--board", "9x6", "--cell", "1,1", "--as-built", READINGS],
            "--cell or by --as-built",
        ),
    ],
)
def test_refusals_are_one_line_with_exit_2(shots, capsys, extra, match):
    folder, _, p = shots
    extra = [
        str(folder / "design.json")
        if a == "DESIGN"
        else str(folder / "x.json")
        if a == "MISSING"
        else a
        for a in extra
    ]
    rc, out, err = _run(capsys, p["t49"], *extra)
    assert rc == 2 and match in err and out == ""
    assert err.strip().count("\n") == 0, err


def test_rolls_cannot_estimate_the_angle(shots, capsys):
    _, _, p = shots
    rc, out, err = _run(capsys, p["t49"], p["r20"], p["r-30"], "--angle", "estimate")
    assert rc == 2 and "rolling the camera about its axis does not change" in err
    assert out == ""
    rc, _, err = _run(
        capsys, p["t49"], p["r20"], "--angle", "estimate", "--as-built", "exact"
    )
    assert rc == 2 and "give one" in err


def test_a_design_made_for_a_process_records_it(tmp_path):
    """``focalgrid design --process`` records the process the calibrator's
    default then takes (extra.fabrication.process)."""
    d = design_pattern(
        DesignParams(
            camera=CAM, stroke_width_px=3.0, limits=MakerLimits("print", dpi=2400)
        )
    )
    assert d.extra["fabrication"]["process"] == "print"
