"""calib.camera.blender_intrinsics checked against real Cycles renders.

Small emissive discs parallel to the image plane (their images are exact circles,
centred on the projection of the disc centre) are placed at known camera-frame
points; their rendered centroids must match the pixel projection predicted by
``blender_intrinsics`` to a few hundredths of a pixel, across lens shift, sensor
fits, landscape and portrait frames, resolution percentage and pixel aspect.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.blender

#: Disc radius in pixels, and samples per pixel (emission only: cheap).
DISC_RADIUS_PX = 5.0
SAMPLES = 128
TOLERANCE_PX = 0.05


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _centroids(path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    grey = img[..., :3].astype(float).mean(axis=-1) / 65535.0
    lin = _srgb_to_linear(grey)
    mask = (lin > 1e-4).astype(np.uint8)
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    n, labels = cv2.connectedComponents(mask, connectivity=8)
    ys, xs = np.mgrid[0 : lin.shape[0], 0 : lin.shape[1]]
    out = []
    for k in range(1, n):
        w = np.where(labels == k, lin, 0.0)
        s = w.sum()
        out.append([(w * xs).sum() / s, (w * ys).sum() / s])
    return np.array(out).reshape(-1, 2)


def _disc_mesh(bpy, radius_m: float, n: int = 96):
    verts = [
        (
            radius_m * math.cos(2 * math.pi * i / n),
            radius_m * math.sin(2 * math.pi * i / n),
            0,
        )
        for i in range(n)
    ]
    mesh = bpy.data.meshes.new("disc")
    mesh.from_pydata(verts, [], [list(range(n))])
    mesh.update()
    return mesh


CASES = {
    "landscape-auto-shift": dict(res=(320, 240), fit="AUTO", shift=(0.11, -0.07)),
    "portrait-auto-shift": dict(res=(240, 320), fit="AUTO", shift=(-0.08, 0.12)),
    "landscape-vertical": dict(res=(320, 240), fit="VERTICAL", shift=(0.05, 0.04)),
    "portrait-horizontal": dict(res=(240, 320), fit="HORIZONTAL", shift=(0.0, -0.1)),
    "portrait-vertical": dict(res=(200, 300), fit="VERTICAL", shift=(0.1, 0.0)),
    "percentage-50": dict(res=(640, 480), fit="AUTO", shift=(-0.1, 0.06), pct=50),
    "pixel-aspect": dict(
        res=(320, 240), fit="AUTO", shift=(0.05, 0.05), aspect=(1, 1.25)
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_render_matches_blender_intrinsics(case, tmp_path):
    import bpy

    from focalgrid.addon import render, scene
    from focalgrid.calib.camera.model import blender_intrinsics

    c = CASES[case]
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    cam = scene.ensure_camera(sc)
    cam.data.lens = 30.0
    cam.data.sensor_width = 32.0
    cam.data.sensor_height = 21.0
    cam.data.sensor_fit = c["fit"]
    cam.data.shift_x, cam.data.shift_y = c["shift"]
    r = sc.render
    r.resolution_x, r.resolution_y = c["res"]
    r.resolution_percentage = c.get("pct", 100)
    r.pixel_aspect_x, r.pixel_aspect_y = c.get("aspect", (1, 1))

    # A non-trivial camera pose: rotated about two axes and moved.
    ca, sa, cb, sb = math.cos(0.4), math.sin(0.4), math.cos(-0.3), math.sin(-0.3)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Rz = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
    T_world_cam = np.eye(4)
    T_world_cam[:3, :3] = Rz @ Rx @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])
    T_world_cam[:3, 3] = [120.0, -350.0, 210.0]  # mm
    scene.set_camera_pose(cam, T_world_cam)

    intr = blender_intrinsics(
        cam.data.lens,
        cam.data.sensor_width,
        r.resolution_x,
        r.resolution_y,
        sensor_height_mm=cam.data.sensor_height,
        sensor_fit=c["fit"],
        resolution_percentage=r.resolution_percentage,
        pixel_aspect_x=r.pixel_aspect_x,
        pixel_aspect_y=r.pixel_aspect_y,
        shift_x=cam.data.shift_x,
        shift_y=cam.data.shift_y,
    )
    assert scene.scene_intrinsics(sc) == intr  # the add-on reads the same settings
    W, H = intr.width_px, intr.height_px

    # Disc centres spread over the frame, at different depths (camera frame, mm).
    frac = [(0.2, 0.25), (0.8, 0.2), (0.5, 0.5), (0.25, 0.8), (0.78, 0.72), (0.1, 0.55)]
    depths = [900.0, 1300.0, 1000.0, 1600.0, 1150.0, 800.0]
    mat = bpy.data.materials.new("dot")
    if mat.node_tree is None:  # Blender 4.x: node trees are opt-in
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    em = nt.nodes.new("ShaderNodeEmission")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(em.outputs[0], out.inputs[0])
    expected = []
    for (u, v), z in zip(frac, depths, strict=True):
        # A rough back-projection to pick the points; the check is the forward
        # projection below, so an error here only moves the dots.
        x = (u * W - intr.cx) * z / intr.fx
        y = (v * H - intr.cy) * z / intr.fy
        p_cam = np.array([x, y, z])
        expected.append([intr.fx * x / z + intr.cx, intr.fy * y / z + intr.cy])
        mesh = _disc_mesh(bpy, DISC_RADIUS_PX * z / intr.fx * scene.BU_PER_MM)
        mesh.materials.append(mat)
        obj = bpy.data.objects.new("dot", mesh)
        sc.collection.objects.link(obj)
        T = T_world_cam.copy()
        T[:3, 3] = (T_world_cam @ np.append(p_cam, 1.0))[:3]
        obj.matrix_world = scene.matrix_to_blender(T)
    expected = np.array(expected)

    sc.world = None  # black background
    render.configure_render(sc, render.RenderParams(samples=SAMPLES))
    sc.render.image_settings.color_depth = "16"
    sc.cycles.max_bounces = 0
    path = render.render_to_file(sc, tmp_path / f"{case}.png")

    found = _centroids(path)
    assert found.shape == expected.shape, (found, expected)
    # Match each expected dot to its nearest detection.
    d = np.linalg.norm(found[None, :, :] - expected[:, None, :], axis=-1)
    err = d.min(axis=1)
    assert len(set(d.argmin(axis=1))) == len(expected)
    print(case, np.round(err, 4))
    assert err.max() < TOLERANCE_PX, f"{case}: errors {np.round(err, 4)} px"
