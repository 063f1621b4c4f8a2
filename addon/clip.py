"""Blender's motion tracker: a Movie Clip's tracking camera from focalgrid.

- **Calibrate Clip** (``focalgrid.calibrate_clip``) calibrates one frame of a clip
  of the pattern (or a checkerboard), or several for one joint f, with the same
  lens options as *Calibrate Photo*, and sets the clip's tracking camera: sensor
  width, focal length (px and mm), principal point, pixel aspect and distortion
  model (``calib.camera.TrackingCamera``, the conversions measured with Blender's
  own undistortion; ``docs/conventions.md``). Optionally it builds the compositor
  nodes that distort CG renders to match the plate.
- **Import Camera File to Clip** (``focalgrid.import_clip_camera``) sets the
  tracking camera from a camera file (a lens calibrated once).
- **Export Tracking Camera** (``focalgrid.export_clip_camera``) writes the clip's
  tracking camera as a camera file ``--camera-file`` reads.
- **Distortion Nodes** (``focalgrid.clip_distortion_nodes``) builds the
  compositor nodes alone.
- A sidebar panel in the Movie Clip Editor (*Track* tab, beside Blender's Camera
  and Lens panels) shows f ± its interval and holds the buttons.

Everything that can fail runs before the clip or the scene is touched: an error is
one line and leaves the tracking camera as it was.
"""

from __future__ import annotations

import inspect
import os
from dataclasses import replace
from pathlib import Path

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..calib.core import FocalgridError, InputError
from . import ids, operators

#: Calibrate Photo's own options (its file browser and camera), not the clip's.
_PHOTO_ONLY = ("filepath", "filter_image", "filter_folder", "match_camera")
#: Options the clip defines itself (their meaning differs from the photo's).
_CLIP_OWN = ("sensor_width",)

#: Calibrate Photo's lens and target options, the very same definitions.
_PHOTO_OPTIONS = {
    name: prop
    for name, prop in inspect.get_annotations(
        operators.FOCALGRID_OT_calibrate_image, eval_str=True
    ).items()
    if name not in _PHOTO_ONLY + _CLIP_OWN
}

_FORMAT_ITEMS = [
    ("opencv", "OpenCV YAML", "OpenCV FileStorage YAML (camera_matrix, distortion)"),
    ("json", "focalgrid JSON", "focalgrid.camera/1 (also holds the division model)"),
    ("ros", "ROS camera_info", "ROS camera_info YAML (plumb_bob)"),
    ("colmap", "COLMAP", "COLMAP cameras.txt"),
    ("kalibr", "Kalibr", "Kalibr camchain YAML (pinhole, radtan)"),
    ("blender", "Blender camera", "focalgrid.blender-camera/1 (the 3D camera)"),
]

#: Names of the compositor nodes Distortion Nodes builds (and replaces).
NODE_PREFIX = "focalgrid"
#: A measured output shift below this is none (the probe dot's centroid is good
#: to a few thousandths of a pixel; Blender's shifts are 0.5 px or more).
SHIFT_TOL_PX = 0.02


# ---------------------------------------------------------------- the clip
def editor_clip(context):
    """The clip the Movie Clip Editor shows, or None."""
    return getattr(getattr(context, "space_data", None), "clip", None)


def default_clip_name(op, context) -> None:
    """An operator's ``clip`` left empty: the editor's clip's name, if any."""
    clip = editor_clip(context)
    if not op.clip and clip is not None:
        op.clip = clip.name


def find_clip(context, name: str):
    """The clip ``name``; without a name, the Movie Clip Editor's clip, or the
    file's only clip.

    Raises:
        InputError: no such clip, or none to choose.
    """
    if name:
        clip = bpy.data.movieclips.get(name)
        if clip is None:
            have = ", ".join(repr(c.name) for c in bpy.data.movieclips) or "none"
            raise InputError(f"no Movie Clip named {name!r} (the file has: {have})")
        return clip
    clip = editor_clip(context)
    if clip is not None:
        return clip
    if len(bpy.data.movieclips) == 1:
        return bpy.data.movieclips[0]
    raise InputError(
        "name the Movie Clip (clip=NAME): the file has "
        f"{len(bpy.data.movieclips)} clips and no Movie Clip Editor shows one"
    )


def clip_source(clip):
    """The clip's files and frame numbering as :class:`~..calib.clip.ClipSource`."""
    from ..calib.clip import ClipSource

    if clip.source not in ("SEQUENCE", "MOVIE"):
        raise InputError(f"the clip {clip.name!r} is neither images nor a movie")
    return ClipSource(
        bpy.path.abspath(clip.filepath, library=clip.library),
        clip.source,
        int(clip.frame_start),
        int(clip.frame_offset),
        int(clip.frame_duration),
        clip.name,
    )


def tracking_camera_of(clip):
    """The clip's tracking camera as plain numbers (:class:`TrackingCamera`)."""
    from ..calib.camera import TRACKING_COEFFICIENTS, TrackingCamera

    cam = clip.tracking.camera
    w, h = (int(v) for v in clip.size)
    if w < 1 or h < 1:
        raise InputError(f"the clip {clip.name!r} has no frames Blender can read")
    names = TRACKING_COEFFICIENTS[cam.distortion_model]
    return TrackingCamera(
        (w, h),
        float(cam.focal_length_pixels),
        tuple(float(v) for v in cam.principal_point_pixels),
        cam.distortion_model,
        {n: float(getattr(cam, n)) for n in names if hasattr(cam, n)},
        sensor_width_mm=float(cam.sensor_width),
        pixel_aspect=float(cam.pixel_aspect),
    )


def _check_rna(cam, values: dict) -> None:
    """Every value inside its RNA property's hard range (Blender would clamp)."""
    props = cam.bl_rna.properties
    for name, value in values.items():
        prop = props[name]
        if prop.type != "FLOAT":
            continue
        for v in value if isinstance(value, tuple) else (value,):
            if not prop.hard_min <= v <= prop.hard_max:
                raise InputError(
                    f"the tracking camera's {name} cannot be {v:g} (Blender holds "
                    f"{prop.hard_min:g} to {prop.hard_max:g})"
                )


def apply_tracking_camera(clip, camera) -> None:
    """Write ``camera`` (:class:`TrackingCamera`) into ``clip.tracking.camera``:
    checked first, then the sensor width before the focal length. The display
    unit (px or mm) is left as the user chose it.

    Raises:
        InputError: another frame size than the clip's, or a value Blender cannot
            hold (nothing is written).
    """
    size = tuple(int(v) for v in clip.size)
    if tuple(camera.image_size) != size:
        raise InputError(
            f"the camera is for {camera.image_size[0]}x{camera.image_size[1]} px "
            f"frames, the clip {clip.name!r} is {size[0]}x{size[1]}"
        )
    cam = clip.tracking.camera
    values = camera.rna_values()
    _check_rna(cam, values)
    for name, value in values.items():
        setattr(cam, name, value)


# ---------------------------------------------------------------- the result
class FocalgridClipResult(bpy.types.PropertyGroup):
    """Calibrate Clip's last result on this clip (``MovieClip.focalgrid``)."""

    has_result: BoolProperty(default=False)
    message: StringProperty(name="Message", default="")
    frames: StringProperty(name="Frames", default="")
    f_px: FloatProperty(name="f (px)", default=0.0)
    std_px: FloatProperty(name="σ (px)", default=0.0)
    ci_low_px: FloatProperty(name="Interval low (px)", default=0.0)
    ci_high_px: FloatProperty(name="Interval high (px)", default=0.0)
    confidence: FloatProperty(name="Confidence", default=0.95)
    f_mm: FloatProperty(name="f (mm)", default=0.0)
    ci_low_mm: FloatProperty(name="Interval low (mm)", default=0.0)
    ci_high_mm: FloatProperty(name="Interval high (mm)", default=0.0)
    sensor_width_mm: FloatProperty(name="Sensor width (mm)", default=0.0)
    distortion_model: StringProperty(name="Distortion model", default="")
    distortion_source: StringProperty(name="Distortion", default="")
    model_error_px: FloatProperty(name="Model fit (px)", default=0.0)
    result_json: StringProperty(name="Result JSON", default="")


def store_clip_result(clip, result, frames: list[int]) -> None:
    """Copy a :class:`~..calib.clip.ClipCalibration` into ``clip.focalgrid``."""
    import json

    r = clip.focalgrid
    r.has_result = True
    r.message = result.message
    r.frames = ", ".join(map(str, frames))
    r.f_px, r.std_px = result.focal_length_px, result.std_px
    r.ci_low_px, r.ci_high_px = result.ci_px
    r.confidence = result.confidence
    r.f_mm = result.focal_length_mm
    r.ci_low_mm, r.ci_high_mm = result.ci_mm
    r.sensor_width_mm = result.camera.sensor_width_mm
    r.distortion_model = result.camera.distortion_model
    r.distortion_source = result.distortion_source
    r.model_error_px = result.camera.model_error_px
    r.result_json = json.dumps(result.to_dict())


def result_lines(r) -> list[str]:
    """The clip's result as the panel shows it."""
    level = f"{100 * r.confidence:g} %"
    lines = [
        f"f = {r.f_px:.2f} ± {0.5 * (r.ci_high_px - r.ci_low_px):.2f} px ({level})",
        f"{r.f_mm:.3f} ± {0.5 * (r.ci_high_mm - r.ci_low_mm):.3f} mm "
        f"on {r.sensor_width_mm:g} mm",
        f"{level}: [{r.ci_low_px:.2f}, {r.ci_high_px:.2f}] px, σ {r.std_px:.3f}",
        f"{r.distortion_model}: {r.distortion_source}",
    ]
    if r.model_error_px > 0:
        lines.append(f"division model fitted to {r.model_error_px:.3f} px")
    lines.append(f"frame{'s' if ',' in r.frames else ''} {r.frames}")
    return lines


# ---------------------------------------------------------------- compositor
def _compositor(scene):
    """(tree, output node) of the scene's compositor, made if missing: Blender
    5.x a node group (``scene.compositing_node_group``) with a Group Output,
    4.x ``scene.node_tree`` with a Composite node."""
    if bpy.app.version >= (5, 0, 0):
        tree = scene.compositing_node_group
        if tree is None:
            tree = bpy.data.node_groups.new("Compositor", "CompositorNodeTree")
            scene.compositing_node_group = tree
        if not any(s.in_out == "OUTPUT" for s in tree.interface.items_tree):
            tree.interface.new_socket(
                "Image", in_out="OUTPUT", socket_type="NodeSocketColor"
            )
        kind = "NodeGroupOutput"
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        kind = "CompositorNodeComposite"
    out = next((n for n in tree.nodes if n.bl_idname == kind), None)
    if out is None:
        out = tree.nodes.new(kind)
    return tree, out


def movie_distortion(tree, clip, *, undistort: bool, name: str):
    """A Movie Distortion node of ``clip`` (4.x: an enum property; 5.x: a menu
    socket)."""
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.name = node.label = name
    node.clip = clip
    if hasattr(node, "distortion_type"):
        node.distortion_type = "UNDISTORT" if undistort else "DISTORT"
    else:
        node.inputs["Type"].default_value = "Undistort" if undistort else "Distort"
    return node


def _new_tree(scene):
    """A fresh compositor for the probe scene: (tree, output node)."""
    if bpy.app.version >= (5, 0, 0):
        tree = bpy.data.node_groups.new(f"{NODE_PREFIX} probe", "CompositorNodeTree")
        tree.interface.new_socket(
            "Image", in_out="OUTPUT", socket_type="NodeSocketColor"
        )
        scene.compositing_node_group = tree
        return tree, tree.nodes.new("NodeGroupOutput")
    scene.use_nodes = True
    scene.node_tree.nodes.clear()  # 4.x starts it with a Render Layers node
    return scene.node_tree, scene.node_tree.nodes.new("CompositorNodeComposite")


def measure_output_shift(clip, *, undistort: bool) -> tuple[float, float]:
    """How far Blender's compositor moves the whole output of a Movie Distortion
    node of ``clip`` on a frame of the clip's size (OpenCV's pixels, y down).

    Blender 4.5's node makes a larger canvas that the output crops centred (a
    shift of several pixels, lens-dependent); 5.x keeps the frame but can move it
    by half a pixel. A dot at the principal point, which every distortion model
    leaves in place, is composited in a scene of its own (Cycles, one sample: the
    scene is empty) and found; the user's scene is not touched.

    Raises:
        InputError: the principal point is outside the frame.
    """
    import tempfile

    import numpy as np

    from ..calib.clip import probe_image, probe_shift
    from ..calib.core import read_image

    camera = tracking_camera_of(clip)
    w, h = camera.image_size
    point = camera.principal_point_opencv
    dot = probe_image((w, h), point)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = dot[::-1, :, None]  # Blender's rows start at the bottom
    image = bpy.data.images.new(f"{NODE_PREFIX} probe", w, h, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(rgba.ravel())
    probe = bpy.data.scenes.new(f"{NODE_PREFIX} probe")
    cam = bpy.data.objects.new(f"{NODE_PREFIX} probe", bpy.data.cameras.new("probe"))
    probe.collection.objects.link(cam)
    probe.camera = cam
    tree = None
    try:
        tree, out = _new_tree(probe)
        src = tree.nodes.new("CompositorNodeImage")
        src.image = image
        node = movie_distortion(tree, clip, undistort=undistort, name="probe")
        tree.links.new(src.outputs["Image"], node.inputs["Image"])
        tree.links.new(node.outputs["Image"], out.inputs[0])
        r = probe.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100
        r.engine = "CYCLES"
        probe.cycles.samples = 1
        probe.cycles.device = "CPU"
        r.use_compositing = True
        if hasattr(r, "compositor_device"):  # no GPU context headless
            r.compositor_device = "CPU"
        r.image_settings.file_format = "PNG"
        r.image_settings.color_mode = "BW"
        r.image_settings.color_depth = "16"
        probe.view_settings.view_transform = "Raw"
        with tempfile.TemporaryDirectory() as tmp:
            r.filepath = str(Path(tmp) / "probe.png")
            r.use_file_extension = False
            # the probe scene by name: a context override of the scene is not
            # what 4.5's render operator renders
            bpy.ops.render.render(write_still=True, scene=probe.name)
            out_img = read_image(r.filepath).astype(np.float64) / 65535.0
    finally:
        bpy.data.scenes.remove(probe)
        data = cam.data
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(data)
        bpy.data.images.remove(image)
        if tree is not None and bpy.app.version >= (5, 0, 0):
            bpy.data.node_groups.remove(tree)
    return probe_shift(out_img, point)


def _translate(tree, shift: tuple[float, float], name: str):
    """A Translate node that moves an image back by ``shift`` (OpenCV's pixels:
    Blender's y is up)."""
    node = tree.nodes.new("CompositorNodeTranslate")
    node.name = node.label = name
    node.inputs["X"].default_value = -shift[0]
    node.inputs["Y"].default_value = shift[1]
    if hasattr(node, "interpolation"):
        node.interpolation = "BILINEAR"
    elif "Interpolation" in node.inputs:
        node.inputs["Interpolation"].default_value = "Bilinear"
    return node


def _through(tree, source, node, shift, name: str):
    """Link ``source`` into ``node`` and return the output to use: ``node``'s, or
    a Translate's that takes Blender's shift back off."""
    tree.links.new(source, node.inputs["Image"])
    if max(abs(v) for v in shift) < SHIFT_TOL_PX:
        return node.outputs["Image"], None
    fix = _translate(tree, shift, name)
    tree.links.new(node.outputs["Image"], fix.inputs["Image"])
    return fix.outputs["Image"], fix


def build_distortion_nodes(scene, clip) -> str:
    """The compositor nodes of the VFX plate: the render (Render Layers) distorted
    by the clip's lens (Movie Distortion, Distort) over the plate (Movie Clip),
    to the compositor's output; and the plate undistorted (Movie Distortion,
    Undistort) to a Viewer, to check the lens. Blender's own shift of each
    Movie Distortion output (:func:`measure_output_shift`) is taken off by a
    Translate node where it is not zero. The render resolution is set to the
    clip's (100 %): the shift and the lens are for that size. Earlier focalgrid
    nodes are replaced; other nodes are kept.

    Returns:
        str: what was built, for the report.

    Raises:
        InputError: the shift cannot be measured (nothing is built).
    """
    shifts = {
        "distort": measure_output_shift(clip, undistort=False),
        "undistort": measure_output_shift(clip, undistort=True),
    }
    tree, out = _compositor(scene)
    for node in [n for n in tree.nodes if n.name.startswith(NODE_PREFIX)]:
        tree.nodes.remove(node)
    plate = tree.nodes.new("CompositorNodeMovieClip")
    plate.name = plate.label = f"{NODE_PREFIX} plate"
    plate.clip = clip
    render = tree.nodes.new("CompositorNodeRLayers")
    render.name = render.label = f"{NODE_PREFIX} render"
    render.scene = scene
    distort = movie_distortion(
        tree, clip, undistort=False, name=f"{NODE_PREFIX} distort render"
    )
    over = tree.nodes.new("CompositorNodeAlphaOver")
    over.name = over.label = f"{NODE_PREFIX} render over plate"
    undistort = movie_distortion(
        tree, clip, undistort=True, name=f"{NODE_PREFIX} undistort plate"
    )
    viewer = tree.nodes.new("CompositorNodeViewer")
    viewer.name = viewer.label = f"{NODE_PREFIX} undistorted plate"
    background, foreground = [s for s in over.inputs if s.type == "RGBA"][:2]
    cg, fix_cg = _through(
        tree, render.outputs["Image"], distort, shifts["distort"],
        f"{NODE_PREFIX} distort shift",
    )  # fmt: skip
    tree.links.new(plate.outputs["Image"], background)
    tree.links.new(cg, foreground)
    tree.links.new(over.outputs["Image"], out.inputs[0])
    flat, fix_plate = _through(
        tree, plate.outputs["Image"], undistort, shifts["undistort"],
        f"{NODE_PREFIX} undistort shift",
    )  # fmt: skip
    tree.links.new(flat, viewer.inputs["Image"])
    nodes = (plate, render, distort, fix_cg, over, undistort, fix_plate, viewer)
    for k, node in enumerate(nodes):
        if node is not None:
            node.location = (-800 + 200 * (k % 5), 300 - 250 * (k // 5))
    r = scene.render
    changed = (r.resolution_x, r.resolution_y, r.resolution_percentage) != (
        *clip.size,
        100,
    )
    r.resolution_x, r.resolution_y = clip.size
    r.resolution_percentage = 100
    scene.render.use_compositing = True
    msg = (
        f"compositor: the render distorted by {clip.name!r}'s lens over its plate "
        f"(to {out.name!r}), the plate undistorted to the Viewer"
    )
    moved = [
        f"{k} {v[0]:+.2f}, {v[1]:+.2f} px"
        for k, v in shifts.items()
        if max(map(abs, v)) >= 1e-3
    ]
    if moved:
        msg += "; Blender's output shift taken off (" + "; ".join(moved) + ")"
    if changed:
        msg += f"; render resolution set to the clip's {clip.size[0]}x{clip.size[1]}"
    return msg


# ---------------------------------------------------------------- operators
class FOCALGRID_OT_calibrate_clip(bpy.types.Operator):
    """Recover the focal length from frames of a clip of the pattern (or a
    checkerboard) and set the clip's tracking camera: sensor width, focal length,
    principal point and lens distortion for Blender's camera solver"""

    bl_idname = ids.OP_CALIBRATE_CLIP
    bl_label = "Calibrate Clip"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    clip: StringProperty(
        name="Clip",
        description="The Movie Clip (empty: the Clip Editor's, or the only one)",
        default="",
    )
    frame: IntProperty(
        name="Frame",
        description="The scene frame to calibrate, as the Clip Editor shows it",
        default=1,
    )
    frames: StringProperty(
        name="Frames",
        description=(
            "Several frames for one joint focal length, e.g. '1,40,80' or "
            "'1-5' (overrides Frame); frames without the pattern are left out"
        ),
        default="",
    )
    sensor_width: FloatProperty(
        name="Sensor Width (mm)",
        description=(
            "The camera's sensor width across the frame's x axis; 0: keep the "
            "clip's (Blender's Camera panel: its presets)"
        ),
        default=0.0,
        min=0.0,
        soft_max=60.0,
    )
    principal_point: StringProperty(
        name="Principal Point",
        description=(
            "OpenCV's 'cx,cy' in pixels (pixel centres, y down), or a calibration "
            "file; empty: the camera file's, else the frame centre"
        ),
        default="",
    )
    build_nodes: BoolProperty(
        name="Distortion Nodes",
        description=(
            "Also build the compositor nodes that distort the render to match "
            "the plate (and undistort the plate to a Viewer)"
        ),
        default=False,
    )

    def invoke(self, context, event):
        default_clip_name(self, context)
        self.frame = context.scene.frame_current
        return context.window_manager.invoke_props_dialog(self)

    def _setup(self):
        """Calibrate Photo's lens set-up (its own helper), with the principal
        point."""
        setup = operators.FOCALGRID_OT_calibrate_image._photo_setup(self)
        if self.principal_point.strip():
            setup = replace(setup, principal_point=self.principal_point.strip())
        return setup

    def execute(self, context):
        from ..calib.clip import calibrate_clip, parse_frames

        progress = operators._Progress(context)
        # everything that can fail runs before the clip or the scene is touched
        try:
            clip = find_clip(context, self.clip)
            frames = parse_frames(self.frames) if self.frames.strip() else [self.frame]
            sensor = self.sensor_width or float(clip.tracking.camera.sensor_width)
            result = calibrate_clip(
                clip_source(clip),
                frames,
                self._setup(),
                alpha_deg=context.scene.focalgrid.alpha_deg,
                sensor_width_mm=sensor or 36.0,
                pattern=operators.FOCALGRID_OT_calibrate_image._pattern(self),
                progress=progress,
                **operators.FOCALGRID_OT_calibrate_image._target(self),
            )
            apply_tracking_camera(clip, result.camera)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            progress.end()
        store_clip_result(clip, result, frames)
        msg = f"focalgrid: {clip.name}: {result.message}"
        level = {"INFO"}
        if self.build_nodes:
            try:
                msg += "; " + build_distortion_nodes(context.scene, clip)
            except FocalgridError as exc:  # the tracking camera is set, whole
                msg += f"; the distortion nodes were not built: {exc}"
                level = {"WARNING"}
        self.report(level, msg)
        return {"FINISHED"}


for _name, _prop in _PHOTO_OPTIONS.items():
    FOCALGRID_OT_calibrate_clip.__annotations__.setdefault(_name, _prop)


class FOCALGRID_OT_import_clip_camera(bpy.types.Operator):
    """Set a clip's tracking camera from a camera file (any format --export
    writes, e.g. from `focalgrid lens`): focal length, principal point and lens
    distortion"""

    bl_idname = ids.OP_IMPORT_CLIP_CAMERA
    bl_label = "Camera File to Clip"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    filepath: StringProperty(name="Camera File", subtype="FILE_PATH")
    clip: StringProperty(name="Clip", default="")
    sensor_width: FloatProperty(
        name="Sensor Width (mm)",
        description="0: the file's sensor width, else the clip's",
        default=0.0,
        min=0.0,
        soft_max=60.0,
    )

    def invoke(self, context, event):
        default_clip_name(self, context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..calib.camera import TrackingCamera, read_camera

        try:
            clip = find_clip(context, self.clip)
            path = bpy.path.abspath(self.filepath)
            if not self.filepath or not os.path.isfile(path):
                raise InputError(f"no such camera file: {self.filepath!r}")
            model = read_camera(path)
            if model.image_size is None:
                raise InputError(f"{Path(path).name} does not say its image size")
            sensor = (
                self.sensor_width
                or model.sensor_width_mm
                or float(clip.tracking.camera.sensor_width)
                or 36.0
            )
            camera = TrackingCamera.from_model(model, sensor_width_mm=sensor)
            apply_tracking_camera(clip, camera)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        msg = (
            f"focalgrid: {clip.name}: tracking camera from {Path(path).name}: "
            f"f = {camera.focal_length_px:.2f} px, {camera.distortion_model}"
        )
        if camera.model_error_px > 0:
            msg += f" (division model fitted to {camera.model_error_px:.3f} px)"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


class FOCALGRID_OT_export_clip_camera(bpy.types.Operator):
    """Write a clip's tracking camera as a camera file (`--camera-file` reads it):
    focal length, principal point, distortion and the clip's size"""

    bl_idname = ids.OP_EXPORT_CLIP_CAMERA
    bl_label = "Export Tracking Camera"
    bl_options = {"REGISTER"}  # noqa: RUF012

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    clip: StringProperty(name="Clip", default="")
    format: EnumProperty(name="Format", items=_FORMAT_ITEMS, default="opencv")
    overwrite: BoolProperty(
        name="Overwrite", description="Replace a file that exists", default=True
    )

    def invoke(self, context, event):
        default_clip_name(self, context)
        if not self.filepath:
            self.filepath = "//camera.yml"
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..calib.camera import write_tracking_camera
        from ..calib.core import write_texts_atomic

        try:
            clip = find_clip(context, self.clip)
            if not self.filepath:
                raise InputError("choose a file for the camera")
            path = Path(bpy.path.abspath(self.filepath))
            if path.is_dir():
                raise InputError(f"{path} is a folder")
            if path.exists() and not self.overwrite:
                raise InputError(f"{path} exists (tick Overwrite to replace it)")
            camera = tracking_camera_of(clip)
            text = write_tracking_camera(camera, self.format)
            error = camera.export_error_px()
            try:
                write_texts_atomic([(path, text)])
            except OSError as exc:
                raise InputError(f"cannot write {path}: {exc}") from exc
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        msg = f"focalgrid: {clip.name}'s tracking camera written to {path}"
        if error > 0:
            msg += f" (division model fitted to {error:.3f} px)"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


class FOCALGRID_OT_clip_distortion_nodes(bpy.types.Operator):
    """Build the compositor nodes that distort the render with the clip's lens over
    the plate, and undistort the plate to a Viewer"""

    bl_idname = ids.OP_CLIP_DISTORTION_NODES
    bl_label = "Distortion Nodes"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    clip: StringProperty(name="Clip", default="")

    def execute(self, context):
        try:
            clip = find_clip(context, self.clip)
            built = build_distortion_nodes(context.scene, clip)
        except FocalgridError as exc:  # raised before any node is built
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, "focalgrid: " + built)
        return {"FINISHED"}


# ---------------------------------------------------------------- the panel
class FOCALGRID_PT_clip(bpy.types.Panel):
    """Movie Clip Editor › sidebar › Track: focalgrid's calibration of the clip."""

    bl_idname = ids.PANEL_CLIP
    bl_label = "focalgrid"
    bl_space_type = "CLIP_EDITOR"
    bl_region_type = "UI"
    bl_category = "Track"

    @classmethod
    def poll(cls, context):
        return getattr(context.space_data, "clip", None) is not None

    def draw(self, context):
        layout = self.layout
        clip = context.space_data.clip
        r = clip.focalgrid
        col = layout.column(align=True)
        if r.has_result:
            for line in result_lines(r):
                col.label(text=line)
        else:
            col.label(text=r.message or "Not calibrated yet")
        layout.operator(ids.OP_CALIBRATE_CLIP, icon="CAMERA_DATA").clip = clip.name
        layout.operator(ids.OP_IMPORT_CLIP_CAMERA, icon="IMPORT").clip = clip.name
        layout.operator(ids.OP_EXPORT_CLIP_CAMERA, icon="EXPORT").clip = clip.name
        layout.operator(ids.OP_CLIP_DISTORTION_NODES, icon="NODETREE").clip = clip.name


CLASSES = (
    FocalgridClipResult,
    FOCALGRID_OT_calibrate_clip,
    FOCALGRID_OT_import_clip_camera,
    FOCALGRID_OT_export_clip_camera,
    FOCALGRID_OT_clip_distortion_nodes,
    FOCALGRID_PT_clip,
)
_register, _unregister = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    """Register the classes and attach the result as ``MovieClip.focalgrid``."""
    _register()
    bpy.types.MovieClip.focalgrid = PointerProperty(type=FocalgridClipResult)


def unregister() -> None:
    """Remove ``MovieClip.focalgrid`` and unregister the classes."""
    del bpy.types.MovieClip.focalgrid
    _unregister()
