"""The sidebar panel: 3D View → N → focalgrid."""

from __future__ import annotations

import bpy

from . import ids


class _Base:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = ids.PANEL_CATEGORY


class FOCALGRID_PT_main(_Base, bpy.types.Panel):
    """Design inputs and the rig."""

    bl_idname = ids.PANEL_MAIN
    bl_label = "focalgrid"

    def draw(self, context):
        from ..calib.core import FocalgridError
        from . import scene

        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        p = context.scene.focalgrid

        box = layout.box()
        box.label(text="Camera", icon="CAMERA_DATA")
        box.prop(p, "use_scene_camera")
        if p.use_scene_camera:
            try:
                intr = scene.scene_intrinsics(context.scene)
                cam = context.scene.camera.data
                box.label(
                    text=f"{cam.lens:g} mm, sensor {cam.sensor_width:g} mm, "
                    f"{intr.width_px}x{intr.height_px} px"
                )
                box.label(text=f"f = {intr.fx:.2f} px")
            except FocalgridError as exc:
                box.label(text=str(exc), icon="ERROR")
        else:
            col = box.column(align=True)
            col.prop(p, "lens_mm")
            col.prop(p, "sensor_width_mm")
            col.prop(p, "resolution_x")
            col.prop(p, "resolution_y")

        box = layout.box()
        box.label(text="Pattern", icon="MESH_GRID")
        box.prop(p, "lines_per_family")
        box.prop(p, "stroke_width_px")
        box.prop(p, "margin_frac")
        box.prop(p, "size_mode")
        if p.size_mode == "DISTANCE":
            box.prop(p, "distance_mm")
        else:
            box.prop(p, "plate_width_mm")
        box.prop(p, "alpha_deg")
        box.prop(p, "beta_optimal")
        row = box.row()
        row.enabled = not p.beta_optimal
        row.prop(p, "beta_deg")
        box.prop(p, "light_box")
        box.prop(p, "show_reference_square")
        process_box(layout, p)

        layout.operator(ids.OP_GENERATE_RIG, icon="MESH_GRID")
        layout.operator(ids.OP_EXPORT_FABRICATION, icon="EXPORT")


#: The process's own setting of its smallest feature.
_FEATURE_PROP = {"FDM": "nozzle_mm", "LASER": "kerf_mm", "PRINT": "dpi"}


def process_box(layout, p) -> None:
    """How the plate is made: the process, its smallest feature and what to do
    when a stroke is narrower."""
    from ..calib.core import FocalgridError
    from . import props

    box = layout.box()
    box.label(text="Fabrication", icon="MODIFIER")
    box.prop(p, "process")
    if p.process == "NONE":
        return
    box.prop(p, _FEATURE_PROP[p.process])
    box.prop(p, "adapt")
    try:
        limits = props.maker_limits(p)
        box.label(text=f"Min feature {limits.min_feature_mm:.3f} mm")
    except FocalgridError as exc:
        box.label(text=str(exc), icon="ERROR")


class FOCALGRID_PT_render(_Base, bpy.types.Panel):
    """Render settings and render → calibrate → compare."""

    bl_idname = ids.PANEL_RENDER
    bl_label = "Render and Verify"
    bl_parent_id = ids.PANEL_MAIN

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        p = context.scene.focalgrid
        layout.prop(p, "engine")
        layout.prop(p, "samples")
        layout.prop(p, "use_dof")
        col = layout.column()
        col.enabled = p.use_dof
        col.prop(p, "f_number")
        col.prop(p, "focus_mm")
        layout.prop(p, "use_distortion")
        col = layout.column(align=True)
        col.enabled = p.use_distortion
        col.prop(p, "k1")
        col.prop(p, "k2")
        col.prop(p, "lens_supersample")
        layout.prop(p, "use_camera_pipeline")
        col = layout.column(align=True)
        col.enabled = p.use_camera_pipeline
        col.prop(p, "camera_pipeline")
        col.prop(p, "camera_seed")
        layout.prop(p, "output_dir")
        layout.operator(ids.OP_RENDER_VERIFY, icon="RENDER_STILL")
        layout.operator(ids.OP_CALIBRATE_IMAGE, icon="IMAGE_DATA")
        layout.operator(ids.OP_KEYFRAME_LENS, icon="KEYFRAME")


class FOCALGRID_PT_result(_Base, bpy.types.Panel):
    """The last result."""

    bl_idname = ids.PANEL_RESULT
    bl_label = "Last Result"
    bl_parent_id = ids.PANEL_MAIN

    def draw(self, context):
        layout = self.layout
        p = context.scene.focalgrid
        if not p.has_result:
            layout.label(text=p.result_message or "No result yet")
            return
        col = layout.column(align=True)
        col.label(text=f"Source: {p.result_source}")
        if p.result_true_f_px > 0:
            col.label(text=f"True f: {p.result_true_f_px:.2f} px")
        for line in result_lines(p):
            col.label(text=line)
        if p.result_true_f_px > 0:
            ok = p.result_inside
            col.label(
                text="Truth inside the interval"
                if ok
                else "Truth OUTSIDE the interval",
                icon="CHECKMARK" if ok else "ERROR",
            )


def result_lines(p) -> list[str]:
    """The result's f ± its interval (and the lens's) as the panel shows them."""
    lo, hi = p.result_ci_low_px_at, p.result_ci_high_px_at
    if hi <= lo:  # a result stored before the interval at its confidence was kept
        lo, hi = p.result_ci_low_px, p.result_ci_high_px
    level = f"{100 * p.result_confidence:g} %"
    half = 0.5 * (hi - lo)
    lines = [
        f"f = {p.result_f_px:.2f} ± {half:.2f} px ({level})",
        f"{level}: [{lo:.2f}, {hi:.2f}] px, σ {p.result_std_px:.3f} px",
    ]
    if p.result_lens_mm > 0:
        llo, lhi = p.result_lens_low_mm, p.result_lens_high_mm
        if lhi > llo:
            lines.append(
                f"lens {p.result_lens_mm:.3f} ± {0.5 * (lhi - llo):.3f} mm ({level})"
            )
        else:
            lines.append(f"lens {p.result_lens_mm:.3f} mm")
    return lines


CLASSES = (FOCALGRID_PT_main, FOCALGRID_PT_render, FOCALGRID_PT_result)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
