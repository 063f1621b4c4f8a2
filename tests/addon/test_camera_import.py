"""``File › Import › focalgrid camera`` (addon/camera_import.py) under the bpy module:
every export format becomes a Blender camera whose pixel intrinsics are the file's,
landscape and portrait, with lens shift; a bad file is an ERROR that leaves the
scene as it was."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib.camera.camerafile import CameraModel
from focalgrid.calib.camera.writers import FORMATS, format_camera

pytestmark = pytest.mark.blender

NAMES = {
    "opencv": "cam.yml",
    "ros": "cam_info.yaml",
    "colmap": "cameras.txt",
    "kalibr": "camchain.yaml",
    "json": "cam.json",
    "blender": "cam_blender.json",
}


def _model(size, sensor=None) -> CameraModel:
    w, h = size
    f = 1234.5
    K = np.array([[f, 0, (w - 1) / 2 + 37.25], [0, f, (h - 1) / 2 - 21.5], [0, 0, 1]])
    return CameraModel(
        K, np.array([-0.05, 0.01, 0, 0, 0]), size, sensor_width_mm=sensor
    )


def _frame_corners(K, size) -> np.ndarray:
    """The frame's corners back-projected to z = 1 with K, then re-projected: the
    rays through the four corner pixels."""
    w, h = size
    px = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    return np.c_[(px - K[:2, 2]) / np.diag(K)[:2], np.ones(4)]


@pytest.mark.parametrize("size", [(1920, 1080), (1080, 1920)], ids=["land", "portrait"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_import_every_format(focalgrid_addon, tmp_path, fmt, size):
    import bpy

    from focalgrid.addon.scene import scene_intrinsics

    model = _model(size)
    path = tmp_path / NAMES[fmt]
    path.write_text(format_camera(model, fmt))
    sc = bpy.context.scene
    unit_scale = sc.unit_settings.scale_length
    assert bpy.ops.focalgrid.import_camera(filepath=str(path)) == {"FINISHED"}
    obj = sc.camera
    assert obj.name == f"focalgrid {path.stem}"
    bi = scene_intrinsics(sc)
    K = np.array([[bi.fx, 0, bi.cx], [0, bi.fy, bi.cy], [0, 0, 1]])
    assert (bi.width_px, bi.height_px) == size
    # Blender keeps lens, sensor and shift as 32-bit floats
    assert np.allclose(K, model.K, rtol=2e-7, atol=1e-3)
    rays = _frame_corners(model.K, size)
    proj = rays[:, :2] * np.diag(K)[:2] + K[:2, 2]
    ref = rays[:, :2] * np.diag(model.K)[:2] + model.K[:2, 2]
    assert np.abs(proj - ref).max() < 0.01
    assert sc.unit_settings.scale_length == unit_scale
    # importing again updates the same camera, no second one
    n = len(bpy.data.objects)
    assert bpy.ops.focalgrid.import_camera(filepath=str(path)) == {"FINISHED"}
    assert len(bpy.data.objects) == n


def test_sensor_width_from_the_file(focalgrid_addon, tmp_path):
    import bpy

    path = tmp_path / "aps_c.json"
    path.write_text(format_camera(_model((6000, 4000), sensor=23.5), "blender"))
    bpy.ops.focalgrid.import_camera(filepath=str(path))
    cam = bpy.context.scene.camera.data
    assert cam.sensor_fit == "HORIZONTAL"
    assert cam.sensor_width == pytest.approx(23.5)
    assert cam.lens == pytest.approx(1234.5 * 23.5 / 6000, rel=1e-6)


def test_works_outside_object_mode(focalgrid_addon, tmp_path):
    import bpy

    path = tmp_path / "cameras.txt"
    path.write_text(format_camera(_model((640, 480)), "colmap"))
    bpy.ops.mesh.primitive_cube_add()
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert bpy.ops.focalgrid.import_camera(filepath=str(path)) == {"FINISHED"}
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ("focal length about 600 px\n", "notes.txt"),
        ('{"camera_matrix": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}', "nosize.json"),
        ("1 FISHEYE 640 480 500 320 240 0.1\n", "cameras.txt"),
    ],
)
def test_bad_file_is_an_error_and_changes_nothing(
    focalgrid_addon, tmp_path, text, name
):
    import bpy

    path = tmp_path / name
    path.write_text(text)
    sc = bpy.context.scene
    before = (
        sc.camera.name if sc.camera else None,
        sc.render.resolution_x,
        sc.render.resolution_y,
        len(bpy.data.objects),
        len(bpy.data.cameras),
    )
    with pytest.raises(RuntimeError):
        bpy.ops.focalgrid.import_camera(filepath=str(path))
    after = (
        sc.camera.name if sc.camera else None,
        sc.render.resolution_x,
        sc.render.resolution_y,
        len(bpy.data.objects),
        len(bpy.data.cameras),
    )
    assert after == before


def test_menu_entry(focalgrid_addon):
    import bpy

    from focalgrid.addon import camera_import

    funcs = bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
    assert camera_import.menu_func_import in funcs


@pytest.mark.parametrize("fmt", FORMATS)
def test_an_imported_camera_sees_what_the_original_saw(focalgrid_addon, tmp_path, fmt):
    """A shifted portrait Blender camera -> its K -> a file -> the imported camera
    at the same pose: Blender's own projection (world_to_camera_view) of points in
    view agrees to 0.01 px."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from focalgrid.addon.scene import scene_intrinsics

    sc = bpy.context.scene
    w, h = 1080, 1920
    sc.render.resolution_x, sc.render.resolution_y = w, h
    sc.render.resolution_percentage = 100
    a = sc.camera
    a.data.lens, a.data.sensor_width, a.data.sensor_fit = 42.0, 36.0, "AUTO"
    a.data.shift_x, a.data.shift_y = 0.07, -0.04
    bi = scene_intrinsics(sc, a)
    K = np.array([[bi.fx, 0, bi.cx], [0, bi.fy, bi.cy], [0, 0, 1]])
    path = tmp_path / NAMES[fmt]
    path.write_text(format_camera(CameraModel(K, None, (w, h)), fmt))
    assert bpy.ops.focalgrid.import_camera(filepath=str(path)) == {"FINISHED"}
    b = sc.camera
    assert b is not a
    b.matrix_world = a.matrix_world.copy()
    bpy.context.view_layer.update()
    rng = np.random.default_rng(3)
    # points in front of the camera (its -z), spread over the frame
    pts = [
        a.matrix_world @ Vector((x * z * 0.3, y * z * 0.5, -z))
        for x, y, z in zip(
            rng.uniform(-1, 1, 20),
            rng.uniform(-1, 1, 20),
            rng.uniform(2, 9, 20),
            strict=True,
        )
    ]

    def px(cam):
        out = []
        for p in pts:
            v = world_to_camera_view(sc, cam, p)
            out.append((v.x * w, (1 - v.y) * h))
        return np.array(out)

    assert np.abs(px(a) - px(b)).max() < 0.01
