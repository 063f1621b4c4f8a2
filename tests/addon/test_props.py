"""addon/props.py: ``Scene.focalgrid`` (its defaults the paper's optimum), a
result copied into it, and the calib objects its settings stand for: the
fabrication process's limits, the lens, the design's keywords, the depth of
field, and the panel's camera written into the scene."""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.blender


@pytest.fixture
def props(focalgrid_addon):
    import bpy

    return bpy.context.scene.focalgrid


def test_registered_with_the_optimum_as_default(focalgrid_addon):
    import bpy

    from focalgrid.addon import props as P
    from focalgrid.calib.estimate import ALPHA_STAR_DEG, BETA_STAR_DEG

    p = bpy.context.scene.focalgrid
    assert isinstance(p, P.FocalgridProperties)
    # (Blender stores FloatProperty in single precision)
    assert p.alpha_deg == pytest.approx(ALPHA_STAR_DEG, abs=1e-5)
    assert p.beta_deg == pytest.approx(BETA_STAR_DEG, abs=1e-5)
    assert p.beta_optimal and p.use_scene_camera and not p.has_result


def test_unregister_removes_it():
    import bpy

    import focalgrid.addon

    focalgrid.addon.register()
    assert hasattr(bpy.types.Scene, "focalgrid")
    focalgrid.addon.unregister()
    assert not hasattr(bpy.types.Scene, "focalgrid")
    assert not hasattr(bpy.types, "FOCALGRID_OT_generate_rig")


def test_store_result(props):
    from focalgrid.addon.props import store_result

    result = {
        "message": "f = 1000.00 px",
        "true_focal_length_px": 999.5,
        "focal_length_px": 1000.0,
        "std_px": 0.5,
        "ci95_px": [999.0, 1001.0],
        "ci_px": [999.2, 1000.8],
        "confidence": 0.9,
        "inside": True,
        "lens_mm_recovered": 35.01,
        "lens_interval_mm": [34.9, 35.1],
    }
    store_result(props, result, source="render.png")
    assert props.has_result and props.result_source == "render.png"
    assert props.result_message == "f = 1000.00 px" and props.result_inside
    got = (props.result_f_px, props.result_std_px, props.result_true_f_px)
    assert got == pytest.approx((1000.0, 0.5, 999.5))
    assert (props.result_ci_low_px, props.result_ci_high_px) == pytest.approx(
        (999.0, 1001.0)
    )
    assert (props.result_ci_low_px_at, props.result_ci_high_px_at) == pytest.approx(
        (999.2, 1000.8)
    )
    assert props.result_confidence == pytest.approx(0.9)
    assert (props.result_lens_low_mm, props.result_lens_high_mm) == pytest.approx(
        (34.9, 35.1)
    )
    assert json.loads(props.result_json) == result
    # a photo's result has no truth: zeros; the 95 % interval stands for ci_px
    store_result(props, {"focal_length_px": 800.0, "ci95_px": [790, 810]}, source="p")
    assert props.result_true_f_px == 0.0 and props.result_lens_mm == 0.0
    assert props.result_ci_low_px_at == 790.0 and not props.result_inside


def test_maker_limits_and_lens(props):
    from focalgrid.addon.props import lens_model, maker_limits
    from focalgrid.calib.pattern import MakerLimits
    from focalgrid.calib.synth import LensModel

    assert maker_limits(props) is None  # "Any"
    props.process, props.nozzle_mm = "FDM", 0.6
    lim = maker_limits(props)
    want = MakerLimits("fdm", nozzle_mm=0.6, kerf_mm=props.kerf_mm, dpi=props.dpi)
    assert lim.process == want.process
    assert lim.min_feature_mm == pytest.approx(want.min_feature_mm)
    assert lens_model(props) is None
    props.use_distortion, props.k1, props.k2 = True, -0.15, 0.03
    lens = lens_model(props)
    assert isinstance(lens, LensModel)
    assert (lens.k1, lens.k2) == pytest.approx((-0.15, 0.03))
    assert lens.supersample == props.lens_supersample


def test_design_kwargs(props):
    from focalgrid.addon.props import design_kwargs

    kw = design_kwargs(props)
    assert kw["limits"] is None and kw["adapt"] is None
    assert kw["beta_deg"] is None  # the optimal beta
    assert kw["lines_per_family"] is None  # 0: as many as fit
    assert kw["distance_mm"] is None
    assert kw["plate_width_mm"] == pytest.approx(props.plate_width_mm)
    props.size_mode, props.distance_mm = "DISTANCE", 900.0
    props.beta_optimal, props.beta_deg, props.lines_per_family = False, 45.0, 9
    props.process, props.adapt = "LASER", "STROKES"
    kw = design_kwargs(props)
    assert kw["distance_mm"] == 900.0 and kw["plate_width_mm"] is None
    assert kw["beta_deg"] == 45.0 and kw["lines_per_family"] == 9
    assert kw["limits"].process == "laser" and kw["adapt"] == "STROKES"
    props.adapt = "REFUSE"
    assert design_kwargs(props)["adapt"] is None


def test_depth_of_field(props):
    from focalgrid.addon.props import depth_of_field

    assert depth_of_field(props) == (None, None)
    props.use_dof, props.f_number, props.focus_mm = True, 8.0, 0.0
    assert depth_of_field(props) == (8.0, None)  # 0: the balanced focus
    props.focus_mm = 750.0
    assert depth_of_field(props) == (8.0, 750.0)


def test_apply_custom_camera(props):
    import bpy

    from focalgrid.addon.props import apply_custom_camera
    from focalgrid.addon.scene import scene_intrinsics
    from focalgrid.calib.camera.model import blender_intrinsics

    sc = bpy.context.scene
    before = (sc.camera.data.lens, sc.render.resolution_x)
    props.lens_mm, props.sensor_width_mm = 85.0, 24.0
    props.resolution_x, props.resolution_y = 800, 600
    apply_custom_camera(sc, props)  # the scene camera is used: nothing changes
    assert (sc.camera.data.lens, sc.render.resolution_x) == before
    props.use_scene_camera = False
    sc.render.resolution_percentage = 50
    apply_custom_camera(sc, props)
    got = scene_intrinsics(sc)
    want = blender_intrinsics(85.0, 24.0, 800, 600)
    assert (got.width_px, got.height_px) == (800, 600)
    assert got.fx == pytest.approx(want.fx)
