"""addon/scene.py in bpy, through the add-on: registration, generate_rig (objects,
dimensions, camera pose, regeneration without leftovers), error reporting, export
and a render of the rig (the panel is tests/addon/test_panel.py)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.blender

TOL_MM = 0.01


def _world_verts_mm(obj) -> np.ndarray:
    from focalgrid.addon.scene import BU_PER_MM

    M = np.array(obj.matrix_world)
    v = np.array([tuple(x.co) for x in obj.data.vertices], dtype=float)
    return (v @ M[:3, :3].T + M[:3, 3]) / BU_PER_MM


def _to_world(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    pts = np.asarray(pts, dtype=float)
    return pts @ T[:3, :3].T + T[:3, 3]


def _match(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance from a point of ``a`` to its nearest point of ``b`` and
    back (a symmetric Hausdorff distance of two point sets)."""
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _setup_camera(bpy, *, lens=35.0, res=(640, 360), shift=(0.0, 0.0)):
    sc = bpy.context.scene
    cam = sc.camera
    cam.data.lens = lens
    cam.data.sensor_width = 36.0
    cam.data.shift_x, cam.data.shift_y = shift
    sc.render.resolution_x, sc.render.resolution_y = res
    sc.render.resolution_percentage = 100
    return sc, cam


def _design(bpy):
    from focalgrid.addon import scene
    from focalgrid.calib.pattern.design import Design

    return Design.from_json(scene.rig_design_json(bpy.context.scene))


def test_register_and_unregister():
    import bpy

    import focalgrid.addon

    focalgrid.addon.register()
    try:
        assert hasattr(bpy.context.scene, "focalgrid")
        for name in ("generate_rig", "render_verify", "export_fabrication"):
            assert hasattr(bpy.ops.focalgrid, name)
        assert hasattr(bpy.types, "FOCALGRID_PT_main")
    finally:
        focalgrid.addon.unregister()
    assert not hasattr(bpy.types.Scene, "focalgrid")
    assert not hasattr(bpy.types, "FOCALGRID_PT_main")


def test_generate_rig_geometry_and_camera_pose(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids, scene
    from focalgrid.calib.camera.model import blender_intrinsics

    sc, cam = _setup_camera(bpy, lens=35.0, res=(640, 360), shift=(0.04, -0.03))
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    design = _design(bpy)

    # The design is for the scene camera, principal point from the lens shift.
    intr = blender_intrinsics(35.0, 36.0, 640, 360, shift_x=0.04, shift_y=-0.03)
    assert design.camera.focal_length_px == pytest.approx(intr.fx, rel=1e-12)
    assert design.camera.principal_point_px == pytest.approx((intr.cx, intr.cy))

    coll = bpy.data.collections[ids.RIG_COLLECTION]
    assert coll.name in sc.collection.children
    names = {o.name for o in coll.objects}
    assert names == {ids.OBJ_PLATE, ids.OBJ_STROKES, ids.OBJ_LIGHT_BOX}
    T_wp = np.asarray(design.T_world_plate)

    # Plate: the box x_min..x_max, y_min..y_max, -thickness..0 in plate mm.
    p = design.plate
    corners = np.array(
        [
            [x, y, z]
            for x in (p.x_min_mm, p.x_max_mm)
            for y in (p.y_min_mm, p.y_max_mm)
            for z in (-p.thickness_mm, 0.0)
        ]
    )
    plate = bpy.data.objects[ids.OBJ_PLATE]
    assert _match(_world_verts_mm(plate), _to_world(T_wp, corners)) < TOL_MM
    assert len(plate.data.polygons) == 6

    # Strokes: real polygons, one per stroke, at the design's quads.
    quads = [q for fam in design.stroke_polygons() for q in fam]
    strokes = bpy.data.objects[ids.OBJ_STROKES]
    assert len(strokes.data.polygons) == len(quads) == 2 * design.lines_per_family
    M = np.array(strokes.matrix_world)
    for poly, q in zip(strokes.data.polygons, quads, strict=True):
        v = np.array([tuple(strokes.data.vertices[i].co) for i in poly.vertices])
        got = (v @ M[:3, :3].T + M[:3, 3]) / scene.BU_PER_MM
        want = _to_world(T_wp, np.c_[q, np.full(4, scene.STROKE_OFFSET_MM)])
        assert _match(got, want) < TOL_MM
    # The strokes face the camera: their normals are the plate normal.
    n_world = T_wp[:3, 2]
    for poly in strokes.data.polygons:
        n = M[:3, :3] @ np.array(poly.normal)
        assert np.dot(n, n_world) == pytest.approx(1.0, abs=1e-5)

    # Light box: a wedge with the design's width, depth and heights.
    lb = design.light_box
    box = _world_verts_mm(bpy.data.objects[ids.OBJ_LIGHT_BOX])
    assert box[:, 0].min() == pytest.approx(-lb.width_mm / 2, abs=TOL_MM)
    assert box[:, 0].max() == pytest.approx(lb.width_mm / 2, abs=TOL_MM)
    assert box[:, 1].min() == pytest.approx(0.0, abs=TOL_MM)
    assert box[:, 1].max() == pytest.approx(lb.depth_mm, abs=TOL_MM)
    front = box[np.abs(box[:, 1]) < TOL_MM]
    back = box[np.abs(box[:, 1] - lb.depth_mm) < TOL_MM]
    assert front[:, 2].max() == pytest.approx(lb.front_height_mm, abs=TOL_MM)
    assert back[:, 2].max() == pytest.approx(lb.back_height_mm, abs=TOL_MM)

    # Camera at the design pose: T_world_cam, and the plate in the camera frame.
    T_wc = scene.camera_pose(cam)
    assert np.allclose(T_wc[:3, 3], design.T_world_cam[:3, 3], atol=TOL_MM)
    assert np.allclose(T_wc[:3, :3], design.T_world_cam[:3, :3], atol=1e-6)
    T_cp = np.linalg.inv(T_wc) @ scene.matrix_from_blender(plate.matrix_world)
    assert np.allclose(T_cp[:3, 3], design.T_cam_plate[:3, 3], atol=TOL_MM)
    # Blender's camera looks along its local -Z: the plate origin is straight ahead.
    look = -np.array(cam.matrix_world)[:3, 2]
    to_plate = T_wp[:3, 3] - T_wc[:3, 3]
    assert np.dot(look, to_plate / np.linalg.norm(to_plate)) == pytest.approx(1.0)


def test_light_box_top_face_is_the_plate_underside(focalgrid_addon):
    """Design consistency seen through the rig: the light box's sloping top face
    lies in the plane of the plate's underside (world mm)."""
    import bpy

    from focalgrid.addon import ids

    _setup_camera(bpy)
    bpy.ops.focalgrid.generate_rig()
    design = _design(bpy)
    T = np.asarray(design.T_world_plate)
    normal, origin = T[:3, 2], T[:3, 3] - design.plate.thickness_mm * T[:3, 2]
    box = _world_verts_mm(bpy.data.objects[ids.OBJ_LIGHT_BOX])
    top = box[box[:, 2] > 1e-6]
    dist = (top - origin) @ normal
    assert np.abs(dist).max() < 0.05, dist


def test_generate_again_leaves_nothing_behind(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids

    _setup_camera(bpy)
    sc = bpy.context.scene
    bpy.ops.focalgrid.generate_rig()

    def census():
        return {
            k: sorted(b.name for b in getattr(bpy.data, k))
            for k in ("objects", "meshes", "materials", "worlds", "collections")
        }

    first = census()
    n_strokes = len(bpy.data.objects[ids.OBJ_STROKES].data.polygons)
    bpy.ops.focalgrid.generate_rig()
    assert census() == first
    # A different design replaces the old one (fewer lines, no light box).
    sc.focalgrid.lines_per_family = 5
    sc.focalgrid.light_box = False
    bpy.ops.focalgrid.generate_rig()
    after = census()
    assert ids.OBJ_LIGHT_BOX not in after["objects"]
    assert ids.MAT_LIGHT_BOX not in after["materials"]
    assert len(bpy.data.objects[ids.OBJ_STROKES].data.polygons) == 10 != n_strokes
    assert not any(name.endswith(".001") for names in after.values() for name in names)
    assert (
        len([c for c in bpy.data.collections if c.name.startswith(ids.RIG_COLLECTION)])
        == 1
    )
    assert "UNDO" in bpy.types.FOCALGRID_OT_generate_rig.bl_options


def test_generate_with_panel_camera_settings(focalgrid_addon):
    import bpy

    sc = bpy.context.scene
    p = sc.focalgrid
    p.use_scene_camera = False
    p.lens_mm, p.sensor_width_mm = 50.0, 24.0
    p.resolution_x, p.resolution_y = 800, 600
    p.size_mode = "DISTANCE"
    p.distance_mm = 700.0
    bpy.ops.focalgrid.generate_rig()
    assert sc.camera.data.lens == pytest.approx(50.0)
    assert (sc.render.resolution_x, sc.render.resolution_y) == (800, 600)
    design = _design(bpy)
    assert design.camera.focal_length_px == pytest.approx(50.0 / 24.0 * 800)
    assert design.distance_mm == pytest.approx(700.0)


def test_generate_reports_errors_without_traceback(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids

    bpy.context.scene.camera.data.type = "ORTHO"
    with pytest.raises(RuntimeError, match="perspective camera"):
        bpy.ops.focalgrid.generate_rig()  # an ERROR report raises in scripts
    assert ids.RIG_COLLECTION not in bpy.data.collections
    assert not bpy.ops.focalgrid.render_verify.poll()


def test_export_fabrication(focalgrid_addon, tmp_path):
    import bpy

    from focalgrid.addon import operators

    _setup_camera(bpy)
    bpy.ops.focalgrid.generate_rig()
    why = operators.fabrication_status()
    if why:
        # Not built yet: greyed out, with the reason.
        assert not bpy.ops.focalgrid.export_fabrication.poll()
        return
    out = tmp_path / "fab"
    assert bpy.ops.focalgrid.export_fabrication(
        directory=str(out), formats={"svg"}
    ) == {"FINISHED"}
    files = sorted(out.rglob("*.svg"))
    assert files and all(f.stat().st_size > 0 for f in files)
    with pytest.raises(RuntimeError):
        bpy.ops.focalgrid.export_fabrication(directory=str(out), formats={"svg"})
    assert bpy.ops.focalgrid.export_fabrication(
        directory=str(out), formats={"svg"}, overwrite=True
    ) == {"FINISHED"}


def test_render_shows_the_design(focalgrid_addon, tmp_path):
    """The rendered rig matches the design's own projection of its strokes: dark
    inside every projected stroke, bright on the plate away from the strokes (this
    checks the camera pose, the units and the stroke geometry end to end)."""
    import bpy
    import cv2

    from focalgrid.addon import render, scene

    sc, cam = _setup_camera(bpy, lens=30.0, res=(480, 270), shift=(0.03, 0.02))
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    sc.focalgrid.stroke_width_px = 5.0
    bpy.ops.focalgrid.generate_rig()
    design = _design(bpy)
    render.configure_render(sc, render.RenderParams(samples=8))
    img = cv2.imread(str(render.render_to_file(sc, tmp_path / "rig.png")), 0)
    assert img.shape == (270, 480)

    scale = 16  # fillPoly's fixed-point sub-pixel bits: 4
    pred = np.zeros(img.shape, np.uint8)
    for q in (q for fam in design.stroke_polygons() for q in fam):
        px = design.to_image(np.asarray(q))
        cv2.fillPoly(pred, [np.round(px * scale).astype(np.int32)], 1, shift=4)
    plate = np.zeros(img.shape, np.uint8)
    corners = design.to_image(design.plate.corners()[:, :2])
    cv2.fillPoly(plate, [np.round(corners * scale).astype(np.int32)], 1, shift=4)
    k = np.ones((3, 3), np.uint8)
    inside = cv2.erode(pred, k).astype(bool)  # > ~0.5 px inside a stroke
    core = cv2.erode(pred, k, iterations=2).astype(bool)  # > ~1.5 px inside
    away = cv2.erode(plate, k, iterations=2).astype(bool) & ~cv2.dilate(
        pred, k, iterations=2
    ).astype(bool)
    assert core.sum() > 500 and away.sum() > 20000
    assert np.mean(img[core] < 40) > 0.999, np.percentile(img[core], [50, 99])
    assert np.mean(img[inside] < 128) > 0.995, np.percentile(img[inside], [50, 99])
    assert np.mean(img[away] > 200) > 0.99, np.percentile(img[away], [1, 50])
    # The plate's near-white level is below saturation (Standard view transform).
    assert 200 < np.median(img[away]) < 250
    assert scene.camera_pose(cam) == pytest.approx(design.T_world_cam, abs=1e-3)


def test_non_square_pixels_and_blank_photo_are_reported(focalgrid_addon, tmp_path):
    import bpy
    import cv2

    sc = bpy.context.scene
    sc.render.pixel_aspect_y = 2.0
    with pytest.raises(RuntimeError, match="square pixels"):
        bpy.ops.focalgrid.generate_rig()
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((240, 320), 200, np.uint8))
    lens = sc.camera.data.lens
    with pytest.raises(RuntimeError, match=r"."):
        bpy.ops.focalgrid.calibrate_image(filepath=str(blank))
    assert sc.camera.data.lens == lens and not sc.focalgrid.has_result
