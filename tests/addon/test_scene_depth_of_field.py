"""Depth of field in Blender: the rig's camera gets a real lens's f-stop and focus
from the design, renders through it, and the design's predicted defocus blur is what
the render shows (calib/pattern/optics.py, addon/scene.set_depth_of_field)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _grey(path):
    from focalgrid.calib.core.imageio import srgb_to_linear

    return srgb_to_linear(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))


@pytest.mark.slow
def test_render_through_the_lens_matches_the_predicted_blur(tmp_path):
    import bpy

    from focalgrid.addon.verify import VerifyParams, run_verification
    from focalgrid.calib.pattern.design import Design
    from focalgrid.calib.pattern.optics import (
        OpticsParams,
        balanced_focus_mm,
        measure_defocus_px,
        optics_report,
        pattern_depths_mm,
    )

    base = dict(resolution=(480, 270), samples=16)
    sharp = run_verification(VerifyParams(**base, out_dir=tmp_path / "sharp"))
    assert not bpy.context.scene.camera.data.dof.use_dof
    design = Design.load(sharp["design"])
    n = 4.0
    r = run_verification(VerifyParams(**base, f_number=n, out_dir=tmp_path / "dof"))
    dof = bpy.context.scene.camera.data.dof
    s = balanced_focus_mm(*pattern_depths_mm(design))
    assert dof.use_dof and dof.focus_distance == pytest.approx(s * 1e-3, rel=1e-6)
    # Cycles is a pinhole with an aperture: it gets the f-stop of the same blur
    assert dof.aperture_fstop == pytest.approx(n * (s - 35.0) / s, rel=1e-6)
    assert r["optics"]["f_number"] == n and r["params"]["f_number"] == n
    assert "f_number" not in sharp["params"]  # a pinhole run's JSON is unchanged
    rep = optics_report(design, OpticsParams(f_number=n))
    pts = measure_defocus_px(
        _grey(r["render"]), _grey(sharp["render"]), design, report=rep
    )
    pred = np.array([p["predicted_px"] for p in pts])
    meas = np.array([p["measured_px"] for p in pts])
    big = pred >= 2.0
    assert big.sum() >= 20
    ratio = float(np.median(meas[big] / pred[big]))
    assert ratio == pytest.approx(1.0, abs=0.2), ratio
    # and the calibrator still holds the truth through the lens
    lo, hi = r["ci_px"]
    assert lo <= r["true_focal_length_px"] <= hi
    assert abs(r["focal_length_px"] / r["true_focal_length_px"] - 1) < 5e-4


def test_generate_rig_sets_the_panels_depth_of_field(focalgrid_addon):
    import bpy

    p = bpy.context.scene.focalgrid
    p.use_dof, p.f_number, p.focus_mm = True, 11.0, 250.0
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    dof = bpy.context.scene.camera.data.dof
    lens = bpy.context.scene.camera.data.lens
    assert dof.use_dof and dof.focus_distance == pytest.approx(0.25, rel=1e-6)
    assert dof.aperture_fstop == pytest.approx(11.0 * (250.0 - lens) / 250.0, rel=1e-6)
    p.use_dof = False
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    assert not bpy.context.scene.camera.data.dof.use_dof
