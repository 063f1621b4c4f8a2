"""addon/panel.py: the panels draw; the panel's fabrication process (fdm/laser/print
and its smallest feature) for the design, and its lens-distortion option for Render
and Verify."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

pytestmark = pytest.mark.blender


def _scene(bpy, res=(480, 270)):
    sc = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])  # it would sit on the rig
    sc.render.resolution_x, sc.render.resolution_y = res
    return sc


def _rig_design(bpy):
    from focalgrid.addon import scene
    from focalgrid.calib.pattern.design import Design

    return Design.from_json(scene.rig_design_json(bpy.context.scene))


def test_process_refuses_a_too_narrow_stroke_and_leaves_the_scene(focalgrid_addon):
    import bpy

    from focalgrid.addon import scene

    sc = _scene(bpy)
    p = sc.focalgrid
    p.use_scene_camera = False  # the panel's camera is applied, then put back
    p.lens_mm, p.resolution_x, p.resolution_y = 50.0, 640, 360
    p.process, p.nozzle_mm = "FDM", 5.0  # wider than any stroke of this design
    lens_before = sc.camera.data.lens
    with pytest.raises(RuntimeError, match="narrowest stroke"):
        bpy.ops.focalgrid.generate_rig()
    assert scene.rig_collection(sc) is None
    assert sc.camera.data.lens == lens_before
    assert (sc.render.resolution_x, sc.render.resolution_y) == (480, 270)


@pytest.mark.parametrize(
    ("process", "setting", "value", "feature"),
    [("FDM", "nozzle_mm", 2.5, 2.5), ("LASER", "kerf_mm", 3.0, 3.0),
     ("PRINT", "dpi", 20.0, 2 * 25.4 / 20.0)],
)  # fmt: skip
def test_process_adapts_the_plate_to_its_smallest_feature(
    focalgrid_addon, process, setting, value, feature
):
    import bpy

    sc = _scene(bpy)
    p = sc.focalgrid
    bpy.ops.focalgrid.generate_rig()
    plain = _rig_design(bpy)
    from focalgrid.calib.pattern.design import narrowest_stroke_mm

    assert narrowest_stroke_mm(plain) < feature  # so that it must adapt
    p.process, p.adapt = process, "PLATE"
    setattr(p, setting, value)
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    fitted = _rig_design(bpy)
    fab = fitted.extra["fabrication"]
    assert fab["process"] == process.lower() and fab["adapted"] == "plate"
    assert fab["min_feature_mm"] == pytest.approx(feature)
    assert fab["narrowest_stroke_mm"] >= feature * (1 - 1e-9)
    assert fitted.distance_mm > plain.distance_mm  # the plate grew to fit
    p.adapt = "STROKES"
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    wide = _rig_design(bpy)
    assert wide.extra["fabrication"]["adapted"] == "strokes"
    assert wide.stroke_width_px > plain.stroke_width_px
    assert wide.distance_mm == pytest.approx(plain.distance_mm)


def test_panel_draws_the_process_and_the_lens(focalgrid_addon):
    import bpy

    from focalgrid.addon import panel

    props = []

    class Layout:
        use_property_split = use_property_decorate = enabled = False

        def __getattr__(self, name):
            def f(*args, **kw):
                if name == "prop":
                    props.append(args[1])
                if name == "label":
                    props.append(kw.get("text", ""))
                return Layout()

            return f

    class Ctx:
        scene = bpy.context.scene

    p = bpy.context.scene.focalgrid
    for process in ("NONE", "FDM", "LASER", "PRINT"):
        p.process = process
        for cls in panel.CLASSES:
            cls.draw(SimpleNamespace(layout=Layout()), Ctx())
    assert {"process", "nozzle_mm", "kerf_mm", "dpi", "adapt"} <= set(props)
    assert {"use_distortion", "k1", "k2", "lens_supersample"} <= set(props)
    assert "Min feature 0.169 mm" in props  # 2 dots at 300 dpi


@pytest.mark.slow
def test_render_verify_through_the_panels_lens(focalgrid_addon, tmp_path):
    import bpy

    sc = _scene(bpy, res=(640, 360))
    p = sc.focalgrid
    p.samples, p.output_dir = 8, str(tmp_path / "op")
    p.use_distortion, p.k1, p.k2 = True, -0.1, 0.025
    bpy.ops.focalgrid.generate_rig()
    assert bpy.ops.focalgrid.render_verify() == {"FINISHED"}
    result = json.loads((tmp_path / "op" / "result.json").read_text())
    lens = result["lens_distortion"]
    assert (lens["k1"], lens["k2"], lens["supersample"]) == pytest.approx(
        (-0.1, 0.025, 2)
    )
    assert lens["k1_estimated"] == pytest.approx(-0.1, rel=0.1)
    assert p.has_result and p.result_f_px == pytest.approx(result["focal_length_px"])
    assert "k1" in p.result_message
    # the camera and the frame are the scene's again
    assert (sc.render.resolution_x, sc.render.resolution_y) == (640, 360)
    assert sc.camera.data.sensor_fit == "AUTO" and sc.camera.data.shift_x == 0


def test_panel_draws(focalgrid_addon):
    """The panel classes draw without errors for the default and custom settings
    (called with a stand-in layout, as there is no UI region headless)."""
    import bpy

    from focalgrid.addon import panel

    calls = []

    class Layout:
        use_property_split = use_property_decorate = enabled = False

        def __getattr__(self, name):
            def f(*args, **kw):
                calls.append((name, args, kw))
                return Layout()

            return f

    class Ctx:
        scene = bpy.context.scene

    for custom in (False, True):
        bpy.context.scene.focalgrid.use_scene_camera = not custom
        bpy.context.scene.focalgrid.has_result = custom
        for cls in panel.CLASSES:
            cls.draw(SimpleNamespace(layout=Layout()), Ctx())
    ops = {a[0] for n, a, _ in calls if n == "operator"}
    assert {"focalgrid.generate_rig", "focalgrid.render_verify"} <= ops
