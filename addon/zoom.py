"""*Keyframe Lens from CSV*: a zoom lens drives the scene camera.

A ``--per-frame`` table (``focalgrid calibrate VIDEO --per-frame OUT.csv``, header
``frame,time_s,focal_length_px,std_px,lo_px,hi_px,n_lines``) becomes keyframes on
the scene camera's ``lens``. Each row's f in pixels is converted to mm with the
camera's sensor width, height and fit and the scene's render resolution
(:func:`~..calib.camera.lens_mm_from_focal_px`, the one place this conversion
lives). A row with empty values is a frame without the pattern: it gets no key.
Row ``frame`` k is keyed at scene frame ``frame_start + k + frame_offset``.

The whole table is read and converted before the scene changes, so a bad file only
reports an ERROR.
"""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import IntProperty, StringProperty

from ..calib.errors import FocalgridError, InputError
from . import ids


def lens_keys(
    scene: bpy.types.Scene,
    camera: bpy.types.Object,
    rows: list[tuple[int, float | None]],
    frame_offset: int = 0,
) -> list[tuple[int, float]]:
    """(scene frame, lens mm) for each row with a focal length.

    Raises:
        InputError: non-square pixels (f in pixels is then two numbers), or no
            row with a focal length.
    """
    from ..calib.camera import SensorFit, lens_mm_from_focal_px

    r = scene.render
    if abs(r.pixel_aspect_x - r.pixel_aspect_y) > 1e-9:
        raise InputError(
            f"the render's pixel aspect is {r.pixel_aspect_x:g}:{r.pixel_aspect_y:g};"
            " a per-frame f in pixels needs square pixels"
        )
    data = camera.data
    keys = [
        (
            scene.frame_start + frame + frame_offset,
            lens_mm_from_focal_px(
                f,
                data.sensor_width,
                r.resolution_x,
                r.resolution_y,
                sensor_height_mm=data.sensor_height,
                sensor_fit=SensorFit(data.sensor_fit),
                resolution_percentage=r.resolution_percentage,
            ),
        )
        for frame, f in rows
        if f is not None
    ]
    if not keys:
        raise InputError("the table has no frame with a focal length")
    return keys


class FOCALGRID_OT_keyframe_lens(bpy.types.Operator):
    """Keyframe the scene camera's lens from a per-frame CSV (focalgrid calibrate
    VIDEO --per-frame OUT.csv); frames without the pattern get no key"""

    bl_idname = ids.OP_KEYFRAME_LENS
    bl_label = "Keyframe Lens from CSV"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.csv", options={"HIDDEN"})
    frame_offset: IntProperty(
        name="Frame Offset",
        description="CSV frame k is keyed at scene frame start + k + this offset",
        default=0,
    )

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..calib.video import read_per_frame_csv

        scene = context.scene
        if not self.filepath:
            self.report({"ERROR"}, "choose a per-frame CSV")
            return {"CANCELLED"}
        cam = scene.camera
        if cam is None or cam.type != "CAMERA" or cam.data.type != "PERSP":
            self.report({"ERROR"}, "the scene needs a perspective camera")
            return {"CANCELLED"}
        path = Path(bpy.path.abspath(self.filepath))
        try:
            rows = read_per_frame_csv(path)
            keys = lens_keys(scene, cam, rows, self.frame_offset)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        data = cam.data
        data.lens_unit = "MILLIMETERS"
        for frame, lens in keys:
            data.lens = lens
            data.keyframe_insert("lens", frame=frame)
        lost = len(rows) - len(keys)
        lo, hi = min(k[1] for k in keys), max(k[1] for k in keys)
        self.report(
            {"INFO"},
            f"focalgrid: {len(keys)} lens keys on {cam.name!r} ({lo:.2f}-{hi:.2f} mm, "
            f"scene frames {keys[0][0]}-{keys[-1][0]})"
            + (f"; {lost} frame(s) without the pattern, not keyed" if lost else ""),
        )
        return {"FINISHED"}


CLASSES = (FOCALGRID_OT_keyframe_lens,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
