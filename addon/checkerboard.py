"""The checkerboard rig of the verification study's OpenCV baseline, in Blender.

The board's geometry and its OpenCV calibration are pure numpy/OpenCV and live in
:mod:`study.checkerboard` (re-exported here); only :func:`build_checkerboard` needs
``bpy`` (imported there).
"""

from __future__ import annotations

import numpy as np

from ..calib.camera import Camera
from ..study.checkerboard import (  # noqa: F401  (re-exported)
    WORLD_FROM_CAM,
    BoardGeometry,
    CheckerboardParams,
    board_geometry,
    object_points,
    opencv_calibrate,
    square_polygons,
)

# --- Blender -------------------------------------------------------------------


def build_checkerboard(
    scene, camera: Camera, params: CheckerboardParams
) -> BoardGeometry:
    """Build the checkerboard rig in ``scene`` and move the scene camera to it.

    The previous rig (focalgrid's or this one) is removed first
    (:func:`addon.scene.remove_rig`: the data-blocks made here carry the same tag).
    The camera's intrinsics are left as they are (set them first).

    Args:
        scene (bpy.types.Scene): the scene (its camera is moved).
        camera (Camera): the scene camera's pixel intrinsics.
        params (CheckerboardParams): the board.

    Returns:
        BoardGeometry: where the board is.
    """
    import bpy

    from . import ids
    from . import scene as rig

    geo = board_geometry(camera, params)
    rig.remove_rig(scene)

    def tag(block):
        block[ids.TAG] = True
        return block

    coll = tag(bpy.data.collections.new(ids.RIG_COLLECTION))
    scene.collection.children.link(coll)

    def material(name: str, emission: float | None, grey: float):
        mat = tag(bpy.data.materials.new(name))
        if mat.node_tree is None:  # Blender < 5: node trees are opt-in
            mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        if emission is not None:
            node = nt.nodes.new("ShaderNodeEmission")
            node.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
            node.inputs["Strength"].default_value = float(emission)
            nt.links.new(node.outputs["Emission"], out.inputs["Surface"])
        else:
            node = nt.nodes.new("ShaderNodeBsdfDiffuse")
            node.inputs["Color"].default_value = (grey, grey, grey, 1.0)
            nt.links.new(node.outputs["BSDF"], out.inputs["Surface"])
        return mat

    def mesh_object(name, verts_mm, faces, mat, T_world_local):
        mesh = tag(bpy.data.meshes.new(name))
        mesh.from_pydata((np.asarray(verts_mm) * rig.BU_PER_MM).tolist(), [], faces)
        mesh.validate()
        mesh.update()
        mesh.materials.append(mat)
        obj = tag(bpy.data.objects.new(name, mesh))
        coll.objects.link(obj)
        obj.matrix_world = rig.matrix_to_blender(T_world_local)
        return obj

    T_world_board = WORLD_FROM_CAM @ geo.T_cam_board
    o = geo.outer_mm
    thick = 3.0
    verts = [[x, y, 0.0] for x, y in o] + [[x, y, -thick] for x, y in o]
    faces = [[0, 1, 2, 3], [7, 6, 5, 4], [0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3]]
    faces.append([3, 7, 4, 0])
    mesh_object(
        "focalgrid_checkerboard_plate",
        verts,
        faces,
        material("focalgrid_checkerboard_white", rig.PLATE_EMISSION_STRENGTH, 1.0),
        T_world_board,
    )
    verts, faces = [], []
    for q in square_polygons(params, geo.square_mm):
        k = len(verts)
        verts.extend([x, y, rig.STROKE_OFFSET_MM] for x, y in q)
        faces.append([k, k + 1, k + 2, k + 3])
    mesh_object(
        "focalgrid_checkerboard_squares",
        verts,
        faces,
        material("focalgrid_checkerboard_black", None, 0.0),
        T_world_board,
    )
    world = tag(bpy.data.worlds.new(ids.WORLD))
    if world.node_tree is None:
        world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    g = rig.WORLD_GREY
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (g, g, g, 1.0)
    nt.links.new(
        bg.outputs["Background"],
        nt.nodes.new("ShaderNodeOutputWorld").inputs["Surface"],
    )
    world.color = (rig.WORLD_GREY,) * 3
    scene.world = world

    cam = rig.ensure_camera(scene)
    rig.set_camera_pose(cam, WORLD_FROM_CAM)
    d_bu = geo.distance_mm * rig.BU_PER_MM
    cam.data.clip_start = min(cam.data.clip_start, 0.05 * d_bu)
    cam.data.clip_end = max(cam.data.clip_end, 10.0 * d_bu)
    return geo
