"""Calibrate Photo builds the camera that took the photo (addon/operators.py
FOCALGRID_OT_calibrate_image): a camera named after the photo, sensor fit and width
before the lens, the principal point in the lens shift, the render resolution the
photo's (reported when it changes), the photo as its background image; from any
mode, the unit scale untouched; bad input an ERROR with the scene unchanged.

The proof: a render through a shifted portrait camera, calibrated with its true
principal point, gives a camera that projects the plate's corners where the
rendering camera does, to 0.1 px. The plate's corners lie outside the frame, where
f's error is carried out in proportion to the distance from the principal point:
the frame is 540x960 so that the calibration's own 95 % interval, carried out to
those corners, is inside 0.1 px (at 270x480 it is not: sigma_f is twice as large).
"""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib.camera.camerafile import CameraModel
from focalgrid.calib.camera.writers import format_camera

pytestmark = pytest.mark.blender

#: The proof's camera: portrait, shifted, as small as lets f's interval carried
#: out to the plate's corners stay inside 0.1 px (one 16-sample render, ~5-9 s).
PORTRAIT = (540, 960)
SHIFT = (0.04, -0.03)
LENS_MM = 35.0


@pytest.fixture(scope="module")
def shifted_portrait_render(tmp_path_factory):
    """One render of the rig through a shifted portrait camera: (render path, the
    camera's K, its world matrix, the design)."""
    import bpy

    from focalgrid.addon import scene
    from focalgrid.addon.verify import VerifyParams, run_verification

    out = tmp_path_factory.mktemp("portrait")
    params = VerifyParams(
        lens_mm=LENS_MM,
        resolution=PORTRAIT,
        shift_x=SHIFT[0],
        shift_y=SHIFT[1],
        samples=16,
        out_dir=out,
    )
    result = run_verification(params)
    sc = bpy.context.scene
    bi = scene.scene_intrinsics(sc)
    K = np.array([[bi.fx, 0, bi.cx], [0, bi.fy, bi.cy], [0, 0, 1]])
    from focalgrid.calib.pattern.design import Design

    design = Design.from_json(scene.rig_design_json(sc))
    return {
        "render": result["render"],
        "K": K,
        "matrix_world": [list(r) for r in sc.camera.matrix_world],
        "design": design,
        "result": result,
    }


def _snapshot(bpy) -> dict:
    """Everything Calibrate Photo may change: cameras, objects, images, the scene
    camera, render resolution and aspect, and the unit scale."""
    sc = bpy.context.scene
    r = sc.render
    return {
        "camera": sc.camera.name if sc.camera else None,
        "objects": sorted(o.name for o in bpy.data.objects),
        "cameras": sorted(
            (
                c.name,
                c.lens,
                c.sensor_width,
                c.sensor_fit,
                c.shift_x,
                c.shift_y,
                len(c.background_images),
            )
            for c in bpy.data.cameras
        ),
        "images": sorted(i.name for i in bpy.data.images),
        "render": (
            r.resolution_x,
            r.resolution_y,
            r.resolution_percentage,
            r.pixel_aspect_x,
            r.pixel_aspect_y,
        ),
        "unit_scale": sc.unit_settings.scale_length,
        "has_result": sc.focalgrid.has_result,
    }


def _camera_file(tmp_path, K, size, name="true.json", fmt="json"):
    path = tmp_path / name
    path.write_text(format_camera(CameraModel(K, None, size), fmt))
    return path


def test_builds_the_camera_from_the_photo(
    focalgrid_addon, shifted_portrait_render, tmp_path
):
    """Named after the photo, the photo's resolution (reported), the principal
    point in the shift, the photo behind it, f ± interval in the panel."""
    import bpy

    from focalgrid.addon import panel, scene

    sr = shifted_portrait_render
    sc = bpy.context.scene
    sc.unit_settings.scale_length = 0.01
    unit_scale = sc.unit_settings.scale_length  # a float32: 0.00999...
    sc.render.resolution_x, sc.render.resolution_y = 1920, 1080
    cam_file = _camera_file(tmp_path, sr["K"], PORTRAIT)
    result = bpy.ops.focalgrid.calibrate_image(
        filepath=sr["render"], lens_distortion="CAMERA_FILE", camera_file=str(cam_file)
    )
    assert result == {"FINISHED"}
    obj = sc.camera
    assert obj.name == "focalgrid render"
    cam = obj.data
    assert (sc.render.resolution_x, sc.render.resolution_y) == PORTRAIT
    assert sc.render.resolution_percentage == 100
    assert sc.unit_settings.scale_length == unit_scale  # never touched
    # no sensor width given: 36 mm along the longer side (vertical for portrait)
    assert cam.sensor_fit == "VERTICAL" and cam.sensor_height == pytest.approx(36.0)
    bi = scene.scene_intrinsics(sc)
    assert (bi.cx, bi.cy) == pytest.approx(tuple(sr["K"][:2, 2]), abs=1e-3)
    assert cam.shift_x == pytest.approx(SHIFT[0], abs=1e-5)
    assert cam.shift_y == pytest.approx(SHIFT[1], abs=1e-5)
    # the photo as the camera's background image
    assert cam.show_background_images and len(cam.background_images) == 1
    bg = cam.background_images[0]
    assert bg.image is not None and bg.image.filepath.endswith("render.png")
    assert bg.show_background_image and bg.frame_method == "FIT"
    # f ± its interval in the panel
    p = sc.focalgrid
    assert p.has_result
    lines = panel.result_lines(p)
    half = 0.5 * (p.result_ci_high_px_at - p.result_ci_low_px_at)
    assert half > 0
    assert lines[0] == f"f = {p.result_f_px:.2f} ± {half:.2f} px (95 %)"
    assert p.result_lens_high_mm > p.result_lens_mm > p.result_lens_low_mm > 0
    assert "mm (95 %)" in lines[-1]
    # again: the same camera, the same background slot, no new objects or images
    n_obj, n_img = len(bpy.data.objects), len(bpy.data.images)
    bpy.ops.focalgrid.calibrate_image(
        filepath=sr["render"], lens_distortion="CAMERA_FILE", camera_file=str(cam_file)
    )
    assert (len(bpy.data.objects), len(bpy.data.images)) == (n_obj, n_img)
    assert len(sc.camera.data.background_images) == 1


def test_sensor_width_is_set_before_the_lens(focalgrid_addon, shifted_portrait_render):
    import bpy

    from focalgrid.addon import scene

    sr = shifted_portrait_render
    bpy.ops.focalgrid.calibrate_image(
        filepath=sr["render"], lens_distortion="NONE", sensor_width=23.5
    )
    sc = bpy.context.scene
    cam = sc.camera.data
    assert cam.sensor_fit == "HORIZONTAL" and cam.sensor_width == pytest.approx(23.5)
    f = sc.focalgrid.result_f_px
    assert cam.lens == pytest.approx(f * 23.5 / PORTRAIT[0], rel=1e-6)
    assert scene.scene_intrinsics(sc).fx == pytest.approx(f, rel=1e-6)


def test_works_outside_object_mode(focalgrid_addon, shifted_portrait_render):
    import bpy

    bpy.ops.mesh.primitive_cube_add()
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert bpy.ops.focalgrid.calibrate_image(
            filepath=shifted_portrait_render["render"], lens_distortion="NONE"
        ) == {"FINISHED"}
        assert bpy.context.object.mode == "EDIT"
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.context.scene.camera.name == "focalgrid render"


def test_match_camera_off_changes_no_camera(focalgrid_addon, shifted_portrait_render):
    import bpy

    before = _snapshot(bpy)
    bpy.ops.focalgrid.calibrate_image(
        filepath=shifted_portrait_render["render"],
        lens_distortion="NONE",
        match_camera=False,
    )
    after = _snapshot(bpy)
    assert after.pop("has_result") and not before.pop("has_result")
    assert after == before


def test_unreadable_photo_is_an_error_and_changes_nothing(focalgrid_addon, tmp_path):
    import bpy

    bad = tmp_path / "photo.png"
    bad.write_bytes(b"not an image at all")
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match="is not an image OpenCV can read"):
        bpy.ops.focalgrid.calibrate_image(filepath=str(bad))
    assert _snapshot(bpy) == before


@pytest.mark.parametrize("fmt", ["json", "opencv", "colmap"])
def test_camera_file_for_another_size_is_an_error_and_changes_nothing(
    focalgrid_addon, shifted_portrait_render, tmp_path, fmt
):
    import bpy

    sr = shifted_portrait_render
    K = sr["K"].copy()
    other = (PORTRAIT[1], PORTRAIT[0])
    name = {"json": "other.json", "opencv": "other.yml", "colmap": "cameras.txt"}
    path = _camera_file(tmp_path, K, other, name=name[fmt], fmt=fmt)
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match=f"camera file is for {other[0]}x{other[1]}"):
        bpy.ops.focalgrid.calibrate_image(
            filepath=sr["render"], lens_distortion="CAMERA_FILE", camera_file=str(path)
        )
    assert _snapshot(bpy) == before


def test_the_matched_camera_sees_the_plate_where_the_renderer_did(
    focalgrid_addon, shifted_portrait_render, tmp_path
):
    """The proof: the plate's corners projected through the rendering camera and
    through the camera Calibrate Photo built from the render (its true principal
    point from a camera file, the camera placed at the rendering pose) agree to
    0.1 px, by Blender's own projection (world_to_camera_view). Not by luck: the
    calibration's 95 % interval of f, carried out to those corners, is itself
    inside 0.1 px, and the difference is f's error carried out to each corner."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Matrix, Vector

    from focalgrid.addon import scene

    sr = shifted_portrait_render
    sc = bpy.context.scene
    w, h = PORTRAIT
    # the rendering camera again, at its pose, with its settings
    truth = bpy.data.objects.new("truth", bpy.data.cameras.new("truth"))
    sc.collection.objects.link(truth)
    truth.data.lens, truth.data.sensor_width = LENS_MM, 36.0
    truth.data.sensor_fit = "AUTO"
    truth.data.shift_x, truth.data.shift_y = SHIFT
    truth.matrix_world = Matrix(sr["matrix_world"])
    cam_file = _camera_file(tmp_path, sr["K"], PORTRAIT, name="true.yml", fmt="opencv")
    # a render: its print is the design (Made By: Exact), as verify's
    assert bpy.ops.focalgrid.calibrate_image(
        filepath=sr["render"],
        lens_distortion="CAMERA_FILE",
        camera_file=str(cam_file),
        pattern_process="EXACT",
    ) == {"FINISHED"}
    matched = sc.camera
    assert matched is not truth
    matched.matrix_world = truth.matrix_world.copy()
    bpy.context.view_layer.update()

    d = sr["design"]
    T_wp = np.asarray(d.T_world_plate)

    def world(pts_plate_mm):
        h4 = np.c_[
            pts_plate_mm, np.zeros(len(pts_plate_mm)), np.ones(len(pts_plate_mm))
        ]
        return (T_wp @ h4.T).T[:, :3]

    def px(cam, pts_world_mm):
        out = []
        for p in pts_world_mm:
            v = world_to_camera_view(sc, cam, Vector(p * scene.BU_PER_MM))
            out.append((v.x * w - 0.5, (1 - v.y) * h - 0.5))  # pixel centres
        return np.array(out)

    def project(K, pts_world_mm):
        c = np.linalg.inv(np.asarray(d.T_world_cam)) @ np.c_[pts_world_mm, [1] * 4].T
        q = K @ c[:3]
        return (q[:2] / q[2]).T

    f_hat = sc.focalgrid.result_f_px
    K_hat = sr["K"].copy()
    K_hat[0, 0] = K_hat[1, 1] = f_hat
    # the grid's corners (the trapezoid the strokes fill, inside the frame) and the
    # plate's (outside the frame in this portrait design)
    grid, plate = world(np.asarray(d.region_mm)), world(d.plate.corners())
    for pts in (grid, plate):
        a, b = px(truth, pts), px(matched, pts)
        # Blender's projection is calib.camera's, for the truth and for the match
        assert np.abs(a - project(sr["K"], pts)).max() < 1e-3
        assert np.abs(b - project(K_hat, pts)).max() < 1e-3
    a, b = px(truth, grid), px(matched, grid)
    assert np.all((a > -0.5) & (a < np.array([w, h]) - 0.5))
    f_err = f_hat - sr["K"][0, 0]
    assert np.abs(a - b).max() < 0.1
    # the plate's corners, off the frame: the literal claim
    a, b = px(truth, plate), px(matched, plate)
    assert not np.all((a > -0.5) & (a < np.array([w, h]) - 0.5))
    diff = np.linalg.norm(a - b, axis=1)
    msg = f"plate corners differ by {diff.max():.3f} px (f off {f_err:+.3f} px)"
    assert diff.max() < 0.1, msg
    # it is f's error carried out to each corner (same pose and principal point)
    r = np.linalg.norm(a - sr["K"][:2, 2], axis=1)
    assert diff == pytest.approx(abs(f_err) * r / sr["K"][0, 0], abs=2e-3)
    # and what the calibration promises there: its interval's half-width, carried
    # out to the farthest corner, is inside 0.1 px
    p = sc.focalgrid
    half = 0.5 * (p.result_ci_high_px_at - p.result_ci_low_px_at)
    assert half * r.max() / sr["K"][0, 0] < 0.1, half


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ("focal length about 1200 px\n", "notes.txt"),
        ("1 FISHEYE 540 960 1000 270 480 0.1\n", "cameras.txt"),
    ],
)
def test_camera_file_in_no_known_format_is_an_error_and_changes_nothing(
    focalgrid_addon, shifted_portrait_render, tmp_path, text, name
):
    import bpy

    path = tmp_path / name
    path.write_text(text)
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError):
        bpy.ops.focalgrid.calibrate_image(
            filepath=shifted_portrait_render["render"],
            lens_distortion="CAMERA_FILE",
            camera_file=str(path),
        )
    assert _snapshot(bpy) == before


def test_the_pattern_as_made_reaches_the_interval(
    focalgrid_addon, shifted_portrait_render, tmp_path
):
    """The four readings (and the nominal side, sigma), Exact and the process's
    default reach the calibration as the command line's --as-built,
    --as-built-sigma and --process do: the same f and sigma as calibrate_photo
    with the same PatternOptions, the source in the panel's result; readings
    without the nominal side, or inconsistent ones, an ERROR with the scene
    unchanged."""
    import bpy

    from focalgrid.calib import PatternOptions
    from focalgrid.calib.photo import PhotoSetup, calibrate_photo

    sr = shifted_portrait_render
    alpha = bpy.context.scene.focalgrid.alpha_deg
    cases = [
        (
            {
                "as_built_readings": "185.2,184.9,261.8,261.7",
                "as_built_nominal": "185",
                "as_built_sigma": 0.05,
            },
            PatternOptions.from_readings("185.2,184.9,261.8,261.7@185", 0.05),
        ),
        ({"pattern_process": "EXACT"}, PatternOptions.exact()),
        ({"pattern_process": "FDM"}, PatternOptions.process_default("fdm")),
        ({}, PatternOptions.process_default("print")),
    ]
    for props, pattern in cases:
        assert bpy.ops.focalgrid.calibrate_image(
            filepath=sr["render"], lens_distortion="NONE", **props
        ) == {"FINISHED"}
        p = bpy.context.scene.focalgrid
        ref = calibrate_photo(
            sr["render"], PhotoSetup(), alpha_deg=alpha, pattern=pattern
        )
        # (the panel's numbers are Blender's float32)
        assert p.result_f_px == pytest.approx(ref.focal_length_px, rel=1e-6)
        half = 0.5 * (p.result_ci_high_px_at - p.result_ci_low_px_at)
        lo, hi = ref.ci_px
        assert half == pytest.approx(0.5 * (hi - lo), abs=2e-4)
        assert (ref.calibration.std_pattern_px > 0) == (pattern.source != "exact")
    for props, match in (
        ({"as_built_readings": "185.2,184.9,261.8,261.7"}, "nominal side"),
        (
            {
                "as_built_readings": "185.2,184.9,263.8,261.7",
                "as_built_nominal": "185",
                "as_built_sigma": 0.05,
            },
            "inconsistent",
        ),
    ):
        before = _snapshot(bpy)
        with pytest.raises(RuntimeError, match=match):
            bpy.ops.focalgrid.calibrate_image(
                filepath=sr["render"], lens_distortion="NONE", **props
            )
        assert _snapshot(bpy) == before
