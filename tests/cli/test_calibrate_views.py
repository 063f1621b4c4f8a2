"""``focalgrid calibrate A.png B.png ...``: each view as for one image, then the
joint f; --json {views, excluded, joint}; a view without the pattern is left out
and reported; a glob; one image unchanged; --principal-point estimate refused
from one view; the seven tilted real photos fused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from focalgrid.calib import calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

ROOT = Path(__file__).resolve().parents[2]
PHOTOS = ROOT.parent / "shared/data/opencv-left"
CAM = Camera(35.0 / 36.0 * 640, 640, 360)
ROLLS = [0.0, 12.0, -15.0]


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    folder = tmp_path_factory.mktemp("views")
    design = design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))
    paths = []
    for k, roll in enumerate(ROLLS):
        si = sy.render_design(
            design,
            roll_deg=roll,
            noise=0.02,
            blur_px=0.5,
            rng=np.random.default_rng(100 + k),
        )
        path = folder / f"view{k}.png"
        cv2.imwrite(str(path), si.image)
        paths.append(path)
    blank = folder / "blank.png"
    cv2.imwrite(str(blank), np.full((360, 640), 128, np.uint8))
    return paths, blank


def _json(capsys, argv):
    # renders: the print is the design (--as-built exact), as the library's default
    argv = [*map(str, argv), "--json", "--no-estimate-distortion"]
    rc = main(["calibrate", *argv, "--as-built", "exact"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_several_views_give_each_view_and_the_joint_f(views, capsys):
    paths, blank = views
    d = _json(capsys, [*paths, blank])
    assert [v["image"] for v in d["views"]] == [str(p) for p in paths]
    assert [e["image"] for e in d["excluded"]] == [str(blank)]
    assert d["excluded"][0]["error"]
    j = d["joint"]
    assert j["n_views"] == 3 and j["chi2_dof"] == 2
    for key in ("focal_length_px", "std_px", "ci95_px", "chi2", "p_value", "flagged"):
        assert key in j
    # each view's object is the one-image object (plus its name)
    one = _json(capsys, [paths[1]])
    two = dict(d["views"][1])
    assert two.pop("image") == str(paths[1])
    assert two == one
    # the joint sigma is about sigma_single / sqrt(3) (a little more: Meier's
    # factor for weights from estimated variances), the truth inside
    s = np.array([v["std_px"] for v in d["views"]])
    pooled = 1 / math.sqrt(np.sum(1 / s**2))
    assert pooled <= j["std_px"] <= 1.2 * pooled
    lo, hi = j["ci95_px"]
    assert lo <= CAM.focal_length_px <= hi
    assert "principal_point_px" not in j


def test_a_glob_is_expanded_and_text_has_the_joint_block(views, capsys):
    paths, _ = views
    pattern = str(paths[0].parent / "view*.png")
    rc = main(["calibrate", pattern, "--no-estimate-distortion"])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.count("== view") == 3 and "== joint: 3 views" in out
    assert "chi2" in out


def test_one_image_is_as_before(views, capsys):
    paths, _ = views
    d = _json(capsys, [paths[0]])
    assert "joint" not in d and "views" not in d
    ref = calibrate(paths[0]).to_dict()  # (no distortion by default in calibrate)
    for key in ("focal_length_px", "std_px", "ci95_px", "n_lines"):
        assert d[key] == ref[key]


def test_estimate_from_one_view_is_refused(views, capsys):
    paths, _ = views
    rc = main(["calibrate", str(paths[0]), "--principal-point", "estimate"])
    assert rc == 2
    assert "from 1 view" in capsys.readouterr().err


def test_no_view_with_the_pattern_is_an_error(views, capsys):
    _, blank = views
    rc = main(["calibrate", str(blank), str(blank)])
    assert rc == 2
    assert "no view gave an answer" in capsys.readouterr().err


@pytest.mark.skipif(not (PHOTOS / "left02.jpg").is_file(), reason="no sample photos")
def test_the_seven_tilted_real_photos_fused(capsys):
    names = ["left02", "left05", "left06", "left08", "left09", "left11", "left13"]
    rc = main(
        [
            "calibrate",
            *(str(PHOTOS / f"{n}.jpg") for n in names),
            "--board",
            "9x6",
            "--angle",
            "90",
            "--principal-point",
            "342.05,235.98",
            "--distortion=-0.2659,-0.0414,0.0020,-0.0003,0.2419",
            "--json",
        ]
    )
    out = capsys.readouterr()
    assert rc == 0, out.err
    j = json.loads(out.out)["joint"]
    assert j["n_views"] == 7
    # within 1 % of the 12-view reference 536.45 px, sigma below every view's
    assert j["focal_length_px"] == pytest.approx(536.45, rel=0.01)
    views = json.loads(out.out)["views"]
    assert j["std_px"] < min(v["std_px"] for v in views)
    # The reference is itself an estimate: its jackknife sigma over the 12 views is
    # 2.23 px (focalgrid lens on the same photos). The joint f must agree with it
    # within the two uncertainties together (t quantile of the joint's dof).
    from scipy.stats import t

    both = (j["std_px"] ** 2 + 2.23**2) ** 0.5
    assert abs(j["focal_length_px"] - 536.45) <= t.ppf(0.975, j["dof"]) * both
    assert j["p_value"] > 1e-3  # the board fits' sigmas carry the views' scatter


def _shifted_views(folder, rolls):
    from shifted_views import shifted_renders

    cam, images = shifted_renders(rolls, seed=200)
    paths = [folder / f"shift{k}.png" for k in range(len(images))]
    for path, img in zip(paths, images, strict=True):
        cv2.imwrite(str(path), img)
    return cam, paths


def test_principal_point_estimate(tmp_path, capsys):
    cam, paths = _shifted_views(tmp_path, [0.0, 40.0, -40.0])
    argv = [*paths, "--principal-point", "estimate"]
    j = _json(capsys, argv)["joint"]
    assert j["principal_point_estimated"]
    (clo, chi), (ylo, yhi) = j["principal_point_ci95_px"]
    assert clo <= cam.cx <= chi and ylo <= cam.cy <= yhi
    assert np.allclose(j["principal_point_px"], cam.principal_point_px, atol=1.0)
    assert len(j["principal_point_std_px"]) == 2
    lo, hi = j["ci95_px"]
    assert lo <= cam.focal_length_px <= hi
    rc = main(["calibrate", *map(str, argv), "--no-estimate-distortion"])
    out = capsys.readouterr().out
    assert rc == 0 and "; estimated)" in out


def test_principal_point_estimate_at_one_roll_is_refused(tmp_path, capsys):
    _, paths = _shifted_views(tmp_path, [10.0, 10.0, 10.0])
    rc = main(["calibrate", *map(str, paths), "--principal-point", "estimate"])
    assert rc == 2
    assert "all rolls alike" in capsys.readouterr().err


def test_estimate_refusal_names_the_views_left_out(views, capsys):
    paths, blank = views
    rc = main(
        [
            "calibrate",
            str(paths[0]),
            str(paths[1]),
            str(blank),
            "--principal-point",
            "estimate",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert "from 2 views" in err and "left out" in err and "blank.png" in err
