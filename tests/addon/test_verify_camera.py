"""A render through a colour camera's pipeline: ``focalgrid verify
--camera-pipeline``, the Render and Verify operator's toggle, and Calibrate Photo
on a colour photo (green first, f per channel, the lateral CA)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest


def _args(*argv):
    from focalgrid.cli import verify as cmd

    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    return p, p.parse_args(list(argv))


def test_flags_map_onto_the_camera_and_are_forwarded():
    from focalgrid.cli.verify import params_from_args, script_argv

    p, args = _args("--camera-pipeline", "phone,demosaic=vng", "--camera-seed", "3")
    params = params_from_args(args)
    cam = params.camera()
    assert cam.demosaic == "vng" and cam.jpeg_quality == 92 and params.camera_seed == 3
    assert vars(p.parse_args(script_argv(args))) == vars(args)
    _, plain = _args("--camera-pipeline")
    assert params_from_args(plain).camera().bayer == "RGGB"  # the default preset
    assert params_from_args(_args()[1]).camera() is None


def test_a_bad_camera_is_a_user_error_and_writes_nothing(tmp_path, capsys):
    from focalgrid.cli import main

    out = tmp_path / "out"
    assert (
        main(["verify", "--camera-pipeline", "default,zoom=3", "--out", str(out)]) == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown parameter 'zoom'" in err[0]
    assert not out.exists()


def _check(result: dict, cam: dict) -> None:
    f_true = result["true_focal_length_px"]
    assert result["render"].endswith("render_camera.png")
    assert result["render_grey"].endswith("render.png")
    c = result["calibration"]
    assert c["channel"] == "g" and set(c["focal_length_px_by_channel"]) == {
        "r",
        "g",
        "b",
    }
    # one render is one draw: green within 4 sigma of the truth; red and blue
    # magnified as the camera made them
    assert abs(result["focal_length_px"] - f_true) < 4 * result["std_px"]
    for k, a in (("r", cam["ca_red"]), ("b", cam["ca_blue"])):
        m = c["lateral_ca"][k]
        assert abs(m["scale"] - a) < 0.2 * abs(a) + 4 * m["std"], (k, m)
    assert "lateral CA vs green" in result["message"]


@pytest.mark.blender
def test_verify_through_a_camera(tmp_path):
    from focalgrid.addon.verify import VerifyParams, run_verification

    params = VerifyParams(
        resolution=(480, 270),
        samples=8,
        out_dir=tmp_path,
        camera_pipeline="default,ca_red=0.004,ca_blue=-0.003",
        camera_seed=5,
    )
    result = run_verification(params)
    cam = result["camera_pipeline"]
    assert cam["seed"] == 5 and cam["pipeline"]["bayer"] == "RGGB"
    assert cam["ca_true"] == {"r": 0.004, "b": -0.003}
    assert result["params"]["camera_pipeline"].startswith("default")
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["camera_pipeline"]["measured"] == cam["measured"]
    _check(result, cam["pipeline"])


@pytest.mark.blender
def test_render_verify_operator_with_the_camera_toggle(focalgrid_addon, tmp_path):
    import bpy

    sc = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    sc.render.resolution_x, sc.render.resolution_y = 480, 270
    p = sc.focalgrid
    p.samples = 8
    p.output_dir = str(tmp_path / "op")
    p.use_camera_pipeline = True
    p.camera_pipeline = "default,ca_red=0.004,ca_blue=-0.003"
    bpy.ops.focalgrid.generate_rig()
    assert bpy.ops.focalgrid.render_verify() == {"FINISHED"}
    result = json.loads((tmp_path / "op" / "result.json").read_text())
    _check(result, result["camera_pipeline"]["pipeline"])
    assert "lateral CA" in p.result_message
    p.camera_pipeline = "nonsense"
    with pytest.raises(RuntimeError, match="unknown camera pipeline"):
        bpy.ops.focalgrid.render_verify()


@pytest.mark.blender
def test_calibrate_photo_operator_on_a_colour_photo(focalgrid_addon, tmp_path):
    import bpy
    import cv2

    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth import CameraPipeline, camera_image, design_radiance

    cam = blender_intrinsics(35.0, 36.0, 640, 360).camera()
    d = design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))
    bgr = camera_image(
        design_radiance(d, ca_red=0.003, ca_blue=-0.002, roll_deg=5.0),
        CameraPipeline(bayer="BGGR", demosaic="ea", full_well_e=20000.0),
        np.random.default_rng(0),
        pp=cam.principal_point_px,
    )
    photo = tmp_path / "colour.png"
    cv2.imwrite(str(photo), bgr)
    sc = bpy.context.scene
    p = sc.focalgrid
    assert bpy.ops.focalgrid.calibrate_image(filepath=str(photo)) == {"FINISHED"}
    assert p.has_result and "green channel; lateral CA vs green" in p.result_message
    saved = json.loads(p.result_json)
    assert saved["calibration"]["channel"] == "g"
    assert saved["calibration"]["colour"]["green_sites"]["orders"] == ["RGGB", "BGGR"]
