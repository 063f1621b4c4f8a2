"""The rig and the pattern as made: the reference square only when asked (the
default rig is the one without it), and a mis-made print (its strokes moved by
calib.pattern.print_points, its plate bowed with them)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _setup_camera(bpy):
    sc = bpy.context.scene
    cam = sc.camera
    cam.data.lens, cam.data.sensor_width = 35.0, 36.0
    sc.render.resolution_x, sc.render.resolution_y = 640, 360
    sc.render.resolution_percentage = 100
    return sc, cam


def _design(bpy):
    from focalgrid.addon import scene
    from focalgrid.calib.pattern.design import Design

    return Design.from_json(scene.rig_design_json(bpy.context.scene))


def _world_verts_mm(obj) -> np.ndarray:
    from focalgrid.addon.scene import BU_PER_MM

    M = np.array(obj.matrix_world)
    v = np.array([tuple(x.co) for x in obj.data.vertices], dtype=float)
    return (v @ M[:3, :3].T + M[:3, 3]) / BU_PER_MM


def _census(bpy):
    return {
        k: sorted(b.name for b in getattr(bpy.data, k))
        for k in ("objects", "meshes", "materials", "worlds", "collections")
    }


def _local_mm(obj) -> np.ndarray:
    from focalgrid.addon.scene import BU_PER_MM

    return np.array([tuple(v.co) for v in obj.data.vertices], dtype=float) / BU_PER_MM


def test_the_default_rig_has_no_square(focalgrid_addon):
    """Off by default, and the default rig is exactly the objects, materials and
    meshes the rig had before the square existed: the plate box, the strokes'
    quads just above it and the light box."""
    import bpy

    from focalgrid.addon import ids, scene

    _setup_camera(bpy)
    sc = bpy.context.scene
    assert sc.focalgrid.show_reference_square is False
    assert bpy.ops.focalgrid.generate_rig() == {"FINISHED"}
    design = _design(bpy)
    c = _census(bpy)
    assert [n for n in c["objects"] if n.startswith("focalgrid")] == sorted(
        [ids.OBJ_PLATE, ids.OBJ_STROKES, ids.OBJ_LIGHT_BOX]
    )
    assert [n for n in c["materials"] if n.startswith("focalgrid")] == sorted(
        [ids.MAT_PLATE, ids.MAT_STROKES, ids.MAT_LIGHT_BOX]
    )
    strokes = bpy.data.objects[ids.OBJ_STROKES]
    quads = scene.stroke_quads_mm(design)
    want = np.array([[x, y, scene.STROKE_OFFSET_MM] for q in quads for x, y in q])
    assert _local_mm(strokes) == pytest.approx(want, abs=1e-4)  # float32 in m
    assert [list(p.vertices) for p in strokes.data.polygons] == [
        [4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3] for k in range(len(quads))
    ]
    plate = bpy.data.objects[ids.OBJ_PLATE]
    assert len(plate.data.vertices) == 8 and len(plate.data.polygons) == 6
    coll = scene.rig_collection(sc)
    assert ids.PRINT_ERROR_PROP not in coll
    # an exact print is the design: the same data
    verts = _local_mm(strokes)
    scene.build_rig(sc, design, print_error=scene_exact())
    assert _local_mm(bpy.data.objects[ids.OBJ_STROKES]) == pytest.approx(verts, abs=0)


def scene_exact():
    from focalgrid.calib.pattern import PrintError

    return PrintError()


def test_the_square_when_asked(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids

    _setup_camera(bpy)
    sc = bpy.context.scene
    sc.focalgrid.show_reference_square = True
    bpy.ops.focalgrid.generate_rig()
    design = _design(bpy)
    obj = bpy.data.objects[ids.OBJ_REFERENCE_SQUARE]
    assert obj.data.materials[0].name == ids.MAT_STROKES  # black, like the strokes
    T = np.asarray(design.T_world_plate)
    marks = design.reference_square.polygons()
    got = (_world_verts_mm(obj) - T[:3, 3]) @ T[:3, :3]  # back to plate mm
    want = np.vstack(marks)
    assert len(got) == len(want)
    # each mark's corners, in any order of a quad's vertices
    for k, m in enumerate(marks):
        q = got[4 * k : 4 * k + 4, :2]
        d = np.linalg.norm(q[:, None] - m[None], axis=-1).min(axis=1)
        assert d.max() < 1e-3
    # turned off again: gone, nothing left behind
    sc.focalgrid.show_reference_square = False
    bpy.ops.focalgrid.generate_rig()
    assert ids.OBJ_REFERENCE_SQUARE not in bpy.data.objects


def test_a_misprinted_rig(focalgrid_addon):
    import bpy

    from focalgrid.addon import ids, scene
    from focalgrid.calib.pattern import PrintError, print_points

    _setup_camera(bpy)
    sc = bpy.context.scene
    bpy.ops.focalgrid.generate_rig()
    design = _design(bpy)
    err = PrintError(scale_x=1.01, skew_deg=0.5, bow_x_mm=0.8, bow_y_mm=-0.3)
    coll = scene.build_rig(sc, design, print_error=err, reference_square=True)
    assert PrintError.from_dict(json.loads(coll[ids.PRINT_ERROR_PROP])) == err
    strokes = _local_mm(bpy.data.objects[ids.OBJ_STROKES])
    n = scene.BOW_PIECES + 1
    quads = scene.stroke_quads_mm(design)
    assert len(strokes) == 2 * n * len(quads)
    # a stroke's first long edge, moved by the print, just above the bowed plate
    q = quads[0]
    u = np.linspace(0.0, 1.0, n)[:, None]
    want = print_points(design.plate, err, q[0] + u * (q[1] - q[0]))
    want[:, 2] += scene.STROKE_OFFSET_MM
    assert strokes[:n] == pytest.approx(want, abs=1e-4)
    # the plate's top bows with it: the centre line at bow_x + bow_y, the
    # corners at 0
    plate = _local_mm(bpy.data.objects[ids.OBJ_PLATE])
    top = plate[plate[:, 2] > -design.plate.thickness_mm / 2]
    pl = design.plate
    xc, yc = (pl.x_min_mm + pl.x_max_mm) / 2, (pl.y_min_mm + pl.y_max_mm) / 2
    centre = top[np.argmin(np.hypot(top[:, 0] - xc, top[:, 1] - yc))]
    assert centre[2] == pytest.approx(0.5, abs=0.01)
    corner = top[np.argmin(np.hypot(top[:, 0] - pl.x_min_mm, top[:, 1] - pl.y_min_mm))]
    assert corner[2] == pytest.approx(0.0, abs=1e-6)
    assert bpy.data.objects[ids.OBJ_PLATE].data.validate() is False  # valid mesh
