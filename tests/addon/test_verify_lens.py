"""Render and Verify through a distorting lens (issue 14's distortion proof):
Cycles renders a wide, supersampled pinhole frame, calib.lensrender remaps it
through OpenCV's k1, k2, and the calibrator, estimating k1, k2 from the strokes,
recovers f within 0.05 % with the truth inside its interval and k1 within 5 %.

The proof's renders are 960x540 at 16 samples (supersampled 2x: the wide frame
is about 1900-2100 x 1100-1200), 35-65 s each on two shared cores; the measured
numbers, and the effect of the supersampling, are in docs/blender.md.
"""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.blender

#: (k1, k2) of the proof: k2 of the opposite sign, a quarter of k1 (as real
#: lenses' k2 often partly undoes k1 towards the corners).
LENSES = [(-0.2, 0.05), (-0.1, 0.025), (0.1, -0.025)]


@pytest.mark.slow
@pytest.mark.parametrize(("k1", "k2"), LENSES)
def test_verify_through_the_lens_recovers_f_and_k1(tmp_path, k1, k2):
    import bpy

    from focalgrid.addon.verify import VerifyParams, run_verification

    r = run_verification(
        VerifyParams(resolution=(960, 540), samples=16, k1=k1, k2=k2, out_dir=tmp_path)
    )
    f_true = r["true_focal_length_px"]
    assert f_true == pytest.approx(35 / 36 * 960)
    lens = r["lens_distortion"]
    assert lens["distortion_source"].startswith("estimated")
    assert abs(r["focal_length_px"] / f_true - 1) < 5e-4, r["message"]
    lo, hi = r["ci_px"]
    assert lo <= f_true <= hi, r["message"]
    assert lens["k1_estimated"] == pytest.approx(k1, rel=0.05), lens
    # the render is the output frame; the camera and frame are as they were
    cam = bpy.context.scene.camera.data
    assert (cam.sensor_width, cam.sensor_fit) == (36.0, "AUTO")
    sc = bpy.context.scene.render
    assert (sc.resolution_x, sc.resolution_y) == (960, 540)
    import cv2

    assert cv2.imread(r["render"]).shape[:2] == (540, 960)
    wide = cv2.imread(lens["wide_render"]).shape[:2]
    assert wide == tuple(lens["source"]["resolution"][::-1])
    assert (wide[1] > 2 * 960) == (k1 < 0)  # barrel sees more than the pinhole
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["lens_distortion"]["k1_estimated"] == lens["k1_estimated"]
    assert saved["params"]["k1"] == k1


def test_a_lens_that_folds_over_is_refused_and_nothing_is_rendered(tmp_path):
    import bpy

    from focalgrid.addon.verify import VerifyParams, run_verification
    from focalgrid.calib.core.errors import InputError

    n_objects = len(bpy.data.objects)
    with pytest.raises(InputError, match="k1"):
        run_verification(VerifyParams(k1=3.0, out_dir=tmp_path))
    with pytest.raises(InputError, match="--k2 needs --k1"):
        run_verification(VerifyParams(k2=0.1, out_dir=tmp_path))
    assert len(bpy.data.objects) == n_objects  # the scene untouched
    assert not any(tmp_path.iterdir())


def test_render_verify_refuses_a_folding_lens_before_touching_anything(
    focalgrid_addon, tmp_path
):
    import bpy

    sc = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    sc.render.resolution_x, sc.render.resolution_y = 480, 270
    sc.camera.data.lens = 18.0  # wide: the corners are far out
    p = sc.focalgrid
    p.output_dir = str(tmp_path / "op")
    p.use_distortion, p.k1, p.k2 = True, -0.5, -0.5  # folds over in the corners
    bpy.ops.focalgrid.generate_rig()
    before = (sc.render.engine, sc.render.filepath, sc.camera.data.sensor_width)
    with pytest.raises(RuntimeError, match="fold over"):
        bpy.ops.focalgrid.render_verify()
    assert not p.has_result and "fold over" in p.result_message
    assert (sc.render.engine, sc.render.filepath, sc.camera.data.sensor_width) == before
    assert not (tmp_path / "op").exists()
