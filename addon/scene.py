"""Building the rig from a Design, and the Blender camera <-> design camera link.

Blender's 1 unit = 1 m; the design is in mm. The conversion happens here and only
here (:data:`BU_PER_MM`, :func:`matrix_to_blender`, :func:`matrix_from_blender`).

Frames (``docs/conventions.md``): the world frame is Blender's (x right, y forward,
z up), in mm in the design. The design's camera frame is OpenCV's (x right, y down,
z forward); a Blender camera looks along its local -Z with +Y up, so the two differ
by a rotation of 180 degrees about x (:data:`CV_FROM_BLENDER_CAMERA`).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

import bpy
import numpy as np
from mathutils import Matrix

from ..calib.camera import BlenderIntrinsics, SensorFit, blender_intrinsics
from ..calib.core import InputError
from . import ids

#: Blender units (metres) per millimetre: the add-on's one unit conversion.
BU_PER_MM = 1e-3

#: Maps Blender camera-local coordinates to the design's camera frame (and back:
#: it is its own inverse).
CV_FROM_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])

#: Height of the strokes above the plate's top face (mm). The strokes lie in a
#: plane parallel to the plate, so this offset leaves the vanishing points (and the
#: focal length) unchanged.
STROKE_OFFSET_MM = 0.02

#: Default look of the rig (linear RGB).
PLATE_EMISSION_STRENGTH = 0.9
WORLD_GREY = 0.05
LIGHT_BOX_GREY = 0.02


# --- units and frames -------------------------------------------------------------


def matrix_to_blender(T_mm: np.ndarray) -> Matrix:
    """A 4x4 rigid transform in mm as a Blender matrix (translation in metres)."""
    T = np.array(T_mm, dtype=float).reshape(4, 4).copy()
    T[:3, 3] *= BU_PER_MM
    return Matrix(T.tolist())


def matrix_from_blender(M: Matrix) -> np.ndarray:
    """Inverse of :func:`matrix_to_blender`: ndarray (4, 4), translation in mm."""
    T = np.array(M, dtype=float).reshape(4, 4)
    T[:3, 3] /= BU_PER_MM
    return T


def set_camera_pose(camera_obj: bpy.types.Object, T_world_cam: np.ndarray) -> None:
    """Put a Blender camera at the design pose ``T_world_cam`` (camera -> world, mm,
    OpenCV camera frame). Clears the object's parent so the pose is in world space."""
    camera_obj.parent = None
    camera_obj.matrix_world = matrix_to_blender(
        np.asarray(T_world_cam, dtype=float) @ CV_FROM_BLENDER_CAMERA
    )


def set_depth_of_field(
    camera_obj: bpy.types.Object, design: Any, f_number: float | None, focus_mm=None
) -> dict | None:
    """Give the camera the depth of field of a real lens at ``f_number``, focused at
    ``focus_mm`` (default: the distance that balances the blur at the pattern's near
    and far edges, :func:`calib.optics.balanced_focus_mm`), or turn it off
    (``f_number`` None).

    Cycles' camera is a pinhole with an aperture at its centre of projection: a
    point at depth d blurs by A f |d − s| / (s d). A real (thin) lens focused at s
    has its sensor at s f / (s − f) and blurs by A f |d − s| / ((s − f) d), larger
    by s / (s − f) at every depth. So Cycles gets the f-stop N (s − f) / s, which
    renders exactly the blur of the real lens at f/N (measured on renders by
    ``scripts/bench_dof.py``). Cycles renders no diffraction.

    Returns:
        dict | None: the design's optics block (:class:`calib.optics.OpticsReport`)
        for that set-up, plus ``cycles_fstop``, or None when depth of field is off.
    """
    from ..calib.pattern import OpticsParams, optics_report

    dof = camera_obj.data.dof
    if f_number is None:
        dof.use_dof = False
        return None
    report = optics_report(
        design, OpticsParams(f_number=float(f_number), focus_distance_mm=focus_mm)
    )
    s, f = report.focus_distance_mm, report.focal_length_mm
    dof.use_dof = True
    dof.focus_object = None
    dof.focus_distance = s * BU_PER_MM
    dof.aperture_fstop = report.f_number * (s - f) / s
    return {**report.to_dict(), "cycles_fstop": dof.aperture_fstop}


def camera_pose(camera_obj: bpy.types.Object) -> np.ndarray:
    """The pose of a Blender camera as ``T_world_cam`` (ndarray (4, 4), mm, OpenCV
    camera frame), scale removed."""
    loc, rot, _scale = camera_obj.matrix_world.decompose()
    M = Matrix.Translation(loc) @ rot.to_matrix().to_4x4()
    return matrix_from_blender(M) @ CV_FROM_BLENDER_CAMERA


def scene_camera(scene: bpy.types.Scene) -> bpy.types.Object:
    """The scene's camera object (perspective), or raise :class:`InputError`."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise InputError("the scene has no camera: add one and make it active")
    if cam.data.type != "PERSP":
        raise InputError(
            f"camera {cam.name!r} is {cam.data.type.lower()}; focalgrid needs a "
            "perspective camera"
        )
    return cam


def scene_intrinsics(
    scene: bpy.types.Scene, camera_obj: bpy.types.Object | None = None
) -> BlenderIntrinsics:
    """Pixel intrinsics of ``camera_obj`` (default: the scene camera) rendered with
    ``scene``'s render settings (resolution, percentage, pixel aspect, lens shift).
    """
    cam = camera_obj if camera_obj is not None else scene_camera(scene)
    data = cam.data
    if data.lens_unit == "FOV" and data.type != "PERSP":
        raise InputError("focalgrid needs a perspective camera")
    r = scene.render
    return blender_intrinsics(
        data.lens,
        data.sensor_width,
        r.resolution_x,
        r.resolution_y,
        sensor_height_mm=data.sensor_height,
        sensor_fit=SensorFit(data.sensor_fit),
        resolution_percentage=r.resolution_percentage,
        pixel_aspect_x=r.pixel_aspect_x,
        pixel_aspect_y=r.pixel_aspect_y,
        shift_x=data.shift_x,
        shift_y=data.shift_y,
    )


def ensure_camera(scene: bpy.types.Scene) -> bpy.types.Object:
    """The scene camera, creating (and activating) one if the scene has none."""
    if scene.camera is not None and scene.camera.type == "CAMERA":
        return scene.camera
    data = bpy.data.cameras.new("Camera")
    obj = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


# --- the rig ----------------------------------------------------------------------


def _tag(idblock: bpy.types.ID) -> bpy.types.ID:
    idblock[ids.TAG] = True
    return idblock


def _tagged(collection) -> list:
    return [b for b in collection if b.get(ids.TAG)]


def remove_rig(scene: bpy.types.Scene | None = None) -> int:
    """Delete every data-block the rig builder made (objects, meshes, materials,
    world, collection).

    Args:
        scene: unused, kept for symmetry with :func:`build_rig`.

    Returns:
        int: the number of data-blocks removed.
    """
    n = 0
    for data in (
        bpy.data.objects,
        bpy.data.meshes,
        bpy.data.materials,
        bpy.data.worlds,
        bpy.data.collections,
    ):
        for block in _tagged(data):
            data.remove(block, do_unlink=True)
            n += 1
    return n


def _new_material(name: str):
    """A tagged material with an empty node tree and its output node."""
    mat = _tag(bpy.data.materials.new(name))
    if mat.node_tree is None:  # Blender < 5: node trees are opt-in
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    return mat, nt, nt.nodes.new("ShaderNodeOutputMaterial")


def _material_emission(name: str, strength: float) -> bpy.types.Material:
    mat, nt, out = _new_material(name)
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    em.inputs["Strength"].default_value = float(strength)
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    mat.diffuse_color = (1.0, 1.0, 1.0, 1.0)
    return mat


def _material_diffuse(name: str, grey: float) -> bpy.types.Material:
    mat, nt, out = _new_material(name)
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (grey, grey, grey, 1.0)
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    mat.diffuse_color = (grey, grey, grey, 1.0)
    return mat


def _world(grey: float) -> bpy.types.World:
    world = _tag(bpy.data.worlds.new(ids.WORLD))
    if world.node_tree is None:
        world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (grey, grey, grey, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    world.color = (grey, grey, grey)
    return world


def _mesh_object(
    name: str,
    verts_mm: np.ndarray,
    faces: list[list[int]],
    material: bpy.types.Material,
    collection: bpy.types.Collection,
    T_world_local: np.ndarray | None = None,
) -> bpy.types.Object:
    mesh = _tag(bpy.data.meshes.new(name))
    mesh.from_pydata((np.asarray(verts_mm, float) * BU_PER_MM).tolist(), [], faces)
    mesh.validate()
    mesh.update()
    mesh.materials.append(material)
    obj = _tag(bpy.data.objects.new(name, mesh))
    collection.objects.link(obj)
    if T_world_local is not None:
        obj.matrix_world = matrix_to_blender(T_world_local)
    return obj


def _box(x0, x1, y0, y1, z0, z1) -> tuple[np.ndarray, list[list[int]]]:
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ],
        dtype=float,
    )
    f = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ]
    return v, f


def _prism_x(profile_yz: list[tuple[float, float]], x0: float, x1: float):
    """Extrude a convex (y, z) polygon (counter-clockwise seen from +x) along x."""
    n = len(profile_yz)
    v = [[x0, y, z] for y, z in profile_yz] + [[x1, y, z] for y, z in profile_yz]
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    for i in range(n):
        j = (i + 1) % n
        faces.append([i, j, n + j, n + i])
    return np.array(v, dtype=float), faces


def _design_dict(design: Any) -> dict:
    return json.loads(design.to_json())


def stroke_quads_mm(design: Any) -> list[np.ndarray]:
    """All stroke quadrilaterals of ``design`` (both families), each ndarray (4, 2)
    in plate mm, counter-clockwise seen from the camera side (+z of the plate)."""
    quads = []
    for family in design.stroke_polygons():
        for q in family:
            q = np.asarray(q, dtype=float).reshape(4, 2)
            x, y = q[:, 0], q[:, 1]
            area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
            quads.append(q if area2 > 0 else q[::-1].copy())
    return quads


#: Pieces along each stroke of a bowed print, and the plate's top grid then.
BOW_PIECES = 24
BOW_GRID = (48, 32)


def _flat_quads_mesh(quads: list[np.ndarray]):
    """Vertices (plate mm, just above the plate) and faces of flat quads."""
    verts, faces = [], []
    for q in quads:
        k = len(verts)
        verts.extend([x, y, STROKE_OFFSET_MM] for x, y in q)
        faces.append([k, k + 1, k + 2, k + 3])
    return np.array(verts, dtype=float).reshape(-1, 3), faces


def _printed_quads_mesh(design: Any, quads: list[np.ndarray], error, pieces: int):
    """Vertices and faces of quads moved by a print error
    (:func:`calib.pattern.print_points`): each split into ``pieces`` along its
    long edges, so that a bow bends it; just above the (bowed) plate."""
    from ..calib.pattern import print_points

    verts, faces = [], []
    u = np.linspace(0.0, 1.0, pieces + 1)[:, None]
    for q in quads:
        # q: p0-, p1-, p1+, p0+ (stroke order; any convex quad keeps its shape)
        left = q[0] + u * (q[1] - q[0])
        right = q[3] + u * (q[2] - q[3])
        pts = print_points(design.plate, error, np.vstack([left, right]))
        pts[:, 2] += STROKE_OFFSET_MM
        k = len(verts)
        verts.extend(pts.tolist())
        n = pieces + 1
        faces += [[k + i, k + i + 1, k + n + i + 1, k + n + i] for i in range(pieces)]
    return np.array(verts, dtype=float).reshape(-1, 3), faces


def _bowed_plate(design: Any, error):
    """The plate's mesh with its top face bowed like the print (a grid), its
    bottom flat at -thickness and planar sides."""
    from ..calib.pattern import print_points

    pl = design.plate
    nx, ny = BOW_GRID
    xs = np.linspace(pl.x_min_mm, pl.x_max_mm, nx + 1)
    ys = np.linspace(pl.y_min_mm, pl.y_max_mm, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    flat = np.stack([gx, gy], -1).reshape(-1, 2)
    z = print_points(pl, replace(error, scale_x=1.0, scale_y=1.0, skew_deg=0.0), flat)
    top = np.column_stack([flat, z[:, 2]])
    t = pl.thickness_mm
    idx = np.arange(len(top)).reshape(nx + 1, ny + 1)
    faces = [
        [idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]]
        for i in range(nx)
        for j in range(ny)
    ]
    b = len(top)
    bottom = [
        [pl.x_min_mm, pl.y_min_mm, -t],
        [pl.x_max_mm, pl.y_min_mm, -t],
        [pl.x_max_mm, pl.y_max_mm, -t],
        [pl.x_min_mm, pl.y_max_mm, -t],
    ]
    faces.append([b + 3, b + 2, b + 1, b])  # bottom, facing -z
    faces.append([b, b + 1, *idx[::-1, 0].tolist()])  # near side, -y
    faces.append([b + 1, b + 2, *idx[-1, ::-1].tolist()])  # right side, +x
    faces.append([b + 2, b + 3, *idx[:, -1].tolist()])  # far side, +y
    faces.append([b + 3, b, *idx[0, :].tolist()])  # left side, -x
    return np.vstack([top, bottom]), [[int(i) for i in f] for f in faces]


def _plate_mesh(design: Any, error) -> tuple[np.ndarray, list]:
    p = design.plate
    if error is not None and error.has_bow:
        return _bowed_plate(design, error)
    return _box(p.x_min_mm, p.x_max_mm, p.y_min_mm, p.y_max_mm, -p.thickness_mm, 0)


def _marks_mesh(design: Any, quads: list[np.ndarray], error):
    if error is None or error.is_exact:
        return _flat_quads_mesh(quads)
    return _printed_quads_mesh(design, quads, error, BOW_PIECES if error.has_bow else 1)


def reference_square_quads_mm(design: Any) -> list[np.ndarray]:
    """The reference square's marks (crosses and letters), each ndarray (4, 2) in
    plate mm, counter-clockwise seen from the camera side."""
    quads = []
    for q in design.reference_square.polygons():
        q = np.asarray(q, dtype=float).reshape(4, 2)
        x, y = q[:, 0], q[:, 1]
        area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
        quads.append(q if area2 > 0 else q[::-1].copy())
    return quads


def build_rig(
    scene: bpy.types.Scene,
    design: Any,
    *,
    light_box: bool = True,
    move_camera: bool = True,
    set_world: bool = True,
    emission_strength: float = PLATE_EMISSION_STRENGTH,
    reference_square: bool = False,
    print_error: Any = None,
) -> bpy.types.Collection:
    """Build (or rebuild) the rig for ``design`` in its own collection.

    Any earlier rig is removed first, so running this again leaves no duplicate
    objects, meshes or materials. The plate is an emissive box (top face at plate
    z = 0, body down to -thickness), the strokes are black polygons just above it,
    the light box is a dark wedge under the plate, and the scene camera is moved
    to the design's pose.

    Args:
        scene: the scene to build in.
        design (calib.design.Design): the pattern design (lengths in mm).
        light_box (bool): add the light box. Defaults to True.
        move_camera (bool): move the scene camera to ``design.T_world_cam``.
            Defaults to True.
        set_world (bool): give the scene a dark grey world background.
            Defaults to True.
        emission_strength (float): plate emission strength (1 = white at the
            'Standard' view transform). Defaults to 0.9.
        reference_square (bool): add the reference square's crosses and letters
            (black, like the strokes) in the plate's border strips. Defaults to
            False: the rig and its renders are those without it.
        print_error (calib.pattern.PrintError | None): render a mis-made print:
            the strokes (and the square) moved by it, each split into
            :data:`BOW_PIECES` along its length when it bows, and the plate's
            top bowed with them. Defaults to None (the design exactly).

    Returns:
        bpy.types.Collection: the rig collection (holds the design JSON in its
        ``focalgrid_design`` custom property, and a print error in
        ``focalgrid_print_error``).
    """
    d = _design_dict(design)
    remove_rig(scene)

    coll = _tag(bpy.data.collections.new(ids.RIG_COLLECTION))
    scene.collection.children.link(coll)
    coll[ids.DESIGN_PROP] = design.to_json()
    if print_error is not None and not print_error.is_exact:
        coll[ids.PRINT_ERROR_PROP] = json.dumps(print_error.to_dict())

    T_world_plate = np.array(d["T_world_plate"], dtype=float)
    p = d["plate"]
    v, f = _plate_mesh(design, print_error)
    _mesh_object(
        ids.OBJ_PLATE,
        v,
        f,
        _material_emission(ids.MAT_PLATE, emission_strength),
        coll,
        T_world_plate,
    )

    strokes_material = _material_diffuse(ids.MAT_STROKES, 0.0)
    v, f = _marks_mesh(design, stroke_quads_mm(design), print_error)
    _mesh_object(ids.OBJ_STROKES, v, f, strokes_material, coll, T_world_plate)
    if reference_square and design.reference_square is not None:
        v, f = _marks_mesh(design, reference_square_quads_mm(design), print_error)
        _mesh_object(
            ids.OBJ_REFERENCE_SQUARE, v, f, strokes_material, coll, T_world_plate
        )

    if light_box:
        lb = d["light_box"]
        w = float(lb["width_mm"])
        depth = float(lb["depth_mm"])
        fh, bh = float(lb["front_height_mm"]), float(lb["back_height_mm"])
        profile = [(0.0, 0.0), (depth, 0.0)]
        if bh > 1e-9:
            profile.append((depth, bh))
        if fh > 1e-9:
            profile.append((0.0, fh))
        v, f = _prism_x(profile, -w / 2, w / 2)
        _mesh_object(
            ids.OBJ_LIGHT_BOX,
            v,
            f,
            _material_diffuse(ids.MAT_LIGHT_BOX, LIGHT_BOX_GREY),
            coll,
            np.eye(4),
        )

    if set_world:
        scene.world = _world(WORLD_GREY)

    if move_camera:
        cam = ensure_camera(scene)
        set_camera_pose(cam, np.array(d["T_world_cam"], dtype=float))
        dist_bu = float(d["distance_mm"]) * BU_PER_MM
        extent_bu = BU_PER_MM * math.hypot(
            p["x_max_mm"] - p["x_min_mm"], p["y_max_mm"] - p["y_min_mm"]
        )
        cam.data.clip_start = min(cam.data.clip_start, 0.05 * dist_bu)
        cam.data.clip_end = max(cam.data.clip_end, 4.0 * (dist_bu + extent_bu))
    return coll


def rig_collection(scene: bpy.types.Scene | None = None) -> bpy.types.Collection | None:
    """The rig collection, if a rig has been built."""
    for coll in _tagged(bpy.data.collections):
        return coll
    return None


def rig_design_json(scene: bpy.types.Scene | None = None) -> str | None:
    """The design JSON stored with the current rig, if any."""
    coll = rig_collection(scene)
    return None if coll is None else coll.get(ids.DESIGN_PROP)


def design_params_for_scene(
    scene: bpy.types.Scene,
    *,
    alpha_deg: float | None = None,
    beta_deg: float | None = None,
    lines_per_family: int | None = None,
    stroke_width_px: float = 4.0,
    margin_frac: float = 0.05,
    distance_mm: float | None = None,
    plate_width_mm: float | None = None,
    limits=None,
    adapt=None,
):
    """Design parameters for the scene camera (its lens, sensor, shift and the
    render resolution): a :class:`calib.design.DesignParams`.

    Args:
        scene: the scene whose camera is to be calibrated.
        alpha_deg (float | None): angle between the families. Defaults to α*.
        beta_deg (float | None): plate inclination. Defaults to the optimum for α.
        lines_per_family (int | None): N. Defaults to automatic.
        stroke_width_px (float): stroke width in the image. Defaults to 4.
        margin_frac (float): frame margin. Defaults to 0.05.
        distance_mm (float | None): camera-to-plate distance (or give
            ``plate_width_mm``).
        plate_width_mm (float | None): plate width. Defaults to the design's.
        limits (calib.design.MakerLimits | None): the process the plate is made
            with (its smallest feature). Defaults to None (no check).
        adapt (calib.design.Adapt | str | None): what to enlarge when a stroke is
            too narrow for ``limits``. Defaults to None (refuse).
    """
    from ..calib.estimate import ALPHA_STAR_DEG
    from ..calib.pattern import Adapt, DesignParams

    cam = scene_camera(scene)
    intr = scene_intrinsics(scene, cam)
    return DesignParams(
        camera=intr.camera(),
        alpha_deg=ALPHA_STAR_DEG if alpha_deg is None else float(alpha_deg),
        beta_deg=beta_deg,
        lines_per_family=lines_per_family,
        stroke_width_px=stroke_width_px,
        margin_frac=margin_frac,
        distance_mm=distance_mm,
        plate_width_mm=plate_width_mm,
        lens_mm=float(cam.data.lens),
        sensor_width_mm=float(cam.data.sensor_width),
        limits=limits,
        adapt=None if adapt is None else Adapt(str(adapt).lower()),
    )
