"""``File › Import › focalgrid camera``: a camera file in any format focalgrid writes
(OpenCV YAML, ROS camera_info, COLMAP cameras.txt, Kalibr camchain, focalgrid or
Blender camera JSON; :mod:`..calib.camera_formats`) becomes a Blender camera.

The settings come from :func:`~..calib.camera_formats.blender_settings` (explicit
sensor fit, sensor size, lens, shift, resolution, pixel aspect). The file is read
and the settings made before anything in the scene changes, so a bad file only
reports an ERROR. The camera object is created, or updated when one of that name
exists, with bpy.data (no bpy.ops: it works from any mode), and becomes the scene
camera; the unit scale is not touched.
"""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import StringProperty

from ..calib.core import FocalgridError
from . import ids

#: Files the browser shows by default.
FILTER_GLOB = "*.json;*.yml;*.yaml;*.xml;*.txt"


def camera_name(path: str | Path) -> str:
    """The camera object's name for a camera file: ``focalgrid <file stem>``."""
    return f"focalgrid {Path(path).stem}"


def apply_camera_settings(
    scene: bpy.types.Scene, name: str, settings: dict
) -> tuple[bpy.types.Object, list[str]]:
    """Create or update the camera ``name`` with ``settings`` (as
    :func:`~..calib.camera_formats.blender_settings` returns them) and make it
    the scene camera.

    Returns:
        tuple: the camera object, and what changed in the scene's render
        settings (for the report; empty when nothing did).
    """
    obj = bpy.data.objects.get(name)
    if obj is None or obj.type != "CAMERA":
        data = bpy.data.cameras.new(name)
        obj = bpy.data.objects.new(name, data)
        scene.collection.objects.link(obj)
    cam = obj.data
    cam.type = "PERSP"
    cam.lens_unit = "MILLIMETERS"
    # the fit and the sensor first: the lens means a length on that sensor side
    cam.sensor_fit = settings["sensor_fit"]
    cam.sensor_width = settings["sensor_width_mm"]
    cam.sensor_height = settings["sensor_height_mm"]
    cam.lens = settings["lens_mm"]
    cam.shift_x = settings["shift_x"]
    cam.shift_y = settings["shift_y"]
    r = scene.render
    w, h = settings["resolution"]
    ax, ay = settings["pixel_aspect"]
    before = (r.resolution_x, r.resolution_y, r.resolution_percentage)
    aspect_before = (r.pixel_aspect_x, r.pixel_aspect_y)
    changed = []
    if before != (w, h, 100):
        changed.append(
            f"render resolution {before[0]}x{before[1]} at {before[2]} % -> "
            f"{w}x{h} at 100 %"
        )
    if abs(aspect_before[0] - ax) > 1e-6 or abs(aspect_before[1] - ay) > 1e-6:
        changed.append(
            f"pixel aspect {aspect_before[0]:g}:{aspect_before[1]:g} -> {ax:g}:{ay:g}"
        )
    r.resolution_x, r.resolution_y = w, h
    r.resolution_percentage = 100
    r.pixel_aspect_x, r.pixel_aspect_y = ax, ay
    scene.camera = obj
    return obj, changed


def set_background_photo(obj: bpy.types.Object, path: str | Path) -> bpy.types.Image:
    """Show the photo at ``path`` behind the camera ``obj``: its one background
    image (a camera's background images are drawn only when looking through that
    camera), fitted to the frame, in front of nothing. Running it again for the
    same photo reuses the image and the slot (no duplicates).

    Returns:
        bpy.types.Image: the photo's image data-block.
    """
    image = bpy.data.images.load(str(path), check_existing=True)
    cam = obj.data
    slot = next((b for b in cam.background_images if b.image == image), None)
    if slot is None:
        slot = cam.background_images.new()
        slot.image = image
    slot.source = "IMAGE"
    slot.frame_method = "FIT"
    slot.display_depth = "BACK"
    slot.alpha = 1.0
    slot.show_background_image = True
    cam.show_background_images = True
    return image


class FOCALGRID_OT_import_camera(bpy.types.Operator):
    """Import a camera file (OpenCV, ROS, COLMAP, Kalibr, focalgrid or Blender
    camera JSON) as the scene camera"""

    bl_idname = ids.OP_IMPORT_CAMERA
    bl_label = "Import focalgrid Camera"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    filter_glob: StringProperty(default=FILTER_GLOB, options={"HIDDEN"})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..calib.camera import blender_settings, read_camera

        if not self.filepath:
            self.report({"ERROR"}, "choose a camera file")
            return {"CANCELLED"}
        path = Path(bpy.path.abspath(self.filepath))
        try:
            model = read_camera(path)
            if model.image_size is None:
                raise FocalgridError(
                    f"{path.name} has no image size; the render resolution cannot "
                    "be set from it"
                )
            settings = blender_settings(model)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        obj, changed = apply_camera_settings(context.scene, camera_name(path), settings)
        w, h = settings["resolution"]
        msg = (
            f"focalgrid: camera {obj.name!r}: {settings['lens_mm']:.3f} mm on a "
            f"{settings['sensor_width_mm']:.2f} x {settings['sensor_height_mm']:.2f} "
            f"mm sensor ({settings['sensor_fit'].lower()} fit), shift "
            f"{settings['shift_x']:+.4f}, {settings['shift_y']:+.4f}, {w}x{h} px"
        )
        if changed:
            msg += "; changed the scene's " + "; ".join(changed)
        if settings.get("distortion_model") not in (None, "none") and any(
            settings.get("dist_coeffs") or ()
        ):
            msg += "; the file's lens distortion is not applied (a pinhole camera)"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


def menu_func_import(self, context):
    """``File › Import › focalgrid camera``."""
    self.layout.operator(ids.OP_IMPORT_CAMERA, text="focalgrid camera")


CLASSES = (FOCALGRID_OT_import_camera,)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_func_import)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_func_import)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
