"""addon/verify_steps.py: Render and Verify's steps after the render, without a
render. The header's truth is the Blender camera's (calib.camera's formula); a
synthetic image of the design drawn with that truth is calibrated with it, and
the finished result holds f, its interval, the lens recovered in mm, the overlay
and result.json; the lens's estimated k1 is compared at the true f."""

from __future__ import annotations

import json
from types import SimpleNamespace

import cv2
import pytest

from focalgrid.calib.camera import Distortion
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth.synthetic import render_design


def test_compare_lens_is_at_the_true_f():
    from focalgrid.addon.verify_steps import compare_lens

    est = Distortion(-0.21, 0.04, std=(0.002, 0.01, 0, 0, 0), reference_focal_px=800.0)
    cal = SimpleNamespace(distortion=est, distortion_source="estimated (k1, k2)")
    lens = {"k1": -0.2, "k2": 0.05}
    compare_lens(lens, cal, 800.0)
    assert lens["distortion_source"] == "estimated (k1, k2)"
    assert lens["k1_estimated"] == pytest.approx(-0.21)
    assert lens["k1_error_pct"] == pytest.approx(100 * (-0.21 + 0.2) / -0.2)
    assert (lens["k1_std"], lens["k2_estimated"]) == pytest.approx((0.002, 0.04))
    # estimated with another normaliser: re-expressed at the true f first
    lens2 = {"k1": -0.2, "k2": 0.05}
    compare_lens(lens2, SimpleNamespace(distortion=est), 1600.0)
    assert lens2["k1_estimated"] == pytest.approx(-0.21 * 4)  # k1 ~ f^2
    none = {"k1": 0.0, "k2": 0.0}
    compare_lens(none, SimpleNamespace(distortion=est), 800.0)
    assert none["k1_error_pct"] is None  # no relative error of a zero k1
    plain = {"k1": -0.2, "k2": 0.0}
    compare_lens(plain, SimpleNamespace(distortion=None), 800.0)
    assert plain == {"k1": -0.2, "k2": 0.0, "distortion_source": "none"}


def test_without_a_lens_the_render_is_left_alone(tmp_path):
    from focalgrid.addon.verify_steps import apply_lens_to_render

    result = {"render": str(tmp_path / "missing.png")}
    apply_lens_to_render(result)
    assert result == {"render": str(tmp_path / "missing.png")}


@pytest.mark.blender
def test_header_calibration_and_result(tmp_path):
    import bpy

    from focalgrid.addon import scene as rig
    from focalgrid.addon.render import RenderParams
    from focalgrid.addon.verify_steps import (
        calibrate_render,
        finish_result,
        result_header,
    )
    from focalgrid.calib.camera.model import blender_intrinsics

    sc = bpy.context.scene
    cam = rig.ensure_camera(sc)
    cam.data.lens, cam.data.sensor_width = 40.0, 36.0
    cam.data.shift_x, cam.data.shift_y = 0.03, -0.02
    sc.render.resolution_x, sc.render.resolution_y = 640, 360
    sc.render.resolution_percentage = 100
    truth = blender_intrinsics(
        40.0, 36.0, 640, 360, shift_x=0.03, shift_y=-0.02
    ).camera()
    design = design_pattern(DesignParams(camera=truth))
    path = tmp_path / "render.png"
    cv2.imwrite(str(path), render_design(design, noise=0.01).image)

    params = RenderParams(samples=16, seed=3)
    head = result_header(sc, design, path, params, 0.9)
    assert head["true_focal_length_px"] == pytest.approx(truth.focal_length_px)
    assert head["principal_point_px"] == pytest.approx(list(truth.principal_point_px))
    assert head["resolution_px"] == [640, 360] and head["shift"] == pytest.approx(
        [0.03, -0.02]
    )
    assert (head["samples"], head["seed"], head["confidence"]) == (16, 3, 0.9)
    assert head["alpha_deg"] == design.alpha_deg and head["render"] == str(path)

    cal = calibrate_render(head)
    assert cal.principal_point_px == pytest.approx(truth.principal_point_px)
    assert cal.confidence == 0.9

    res = finish_result(dict(head), cal, sc, tmp_path)
    lo, hi = res["ci_px"]
    assert res["focal_length_px"] == cal.focal_length_px
    assert (lo, hi) == tuple(cal.ci_px) and res["ci95_px"] == list(cal.ci95_px)
    assert res["inside"] == (lo <= truth.focal_length_px <= hi)
    assert res["error_px"] == pytest.approx(cal.focal_length_px - truth.focal_length_px)
    assert res["lens_mm_recovered"] == pytest.approx(
        40.0 * cal.focal_length_px / truth.focal_length_px
    )
    assert abs(res["lens_mm_recovered"] - 40.0) < 0.05
    assert cv2.imread(res["overlay"]).shape == (360, 640, 3)
    assert json.loads((tmp_path / "result.json").read_text()) == json.loads(
        json.dumps(res)
    )
    assert res["message"].startswith(f"f = {cal.focal_length_px:.2f} px")
    assert "90 %" in res["message"]
