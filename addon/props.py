"""The add-on's settings and last result: one PropertyGroup at ``Scene.focalgrid``."""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..calib.estimate import ALPHA_STAR_DEG, BETA_STAR_DEG

#: The add-on's engine names (addon.render.Engine), the same in every Blender;
#: configure_render sets the running Blender's id (EEVEE: BLENDER_EEVEE_NEXT in 4.5).
_ENGINES = [
    ("CYCLES", "Cycles", "Cycles on the CPU (dependable, also headless)"),
    ("BLENDER_EEVEE", "EEVEE", "EEVEE (needs OpenGL)"),
    ("BLENDER_WORKBENCH", "Workbench", "Workbench (needs OpenGL)"),
]

_PROCESSES = [
    ("NONE", "Any", "No fabrication limit on the narrowest stroke"),
    ("FDM", "FDM (3D print)", "A stroke is at least one nozzle width"),
    ("LASER", "Laser", "A stroke is at least the laser's kerf"),
    ("PRINT", "Print", "A stroke is at least two printer dots"),
]

_ADAPT = [
    ("REFUSE", "Refuse", "A stroke too narrow for the process is an error"),
    ("PLATE", "Enlarge Plate", "Enlarge the plate and the distance until it fits"),
    ("STROKES", "Widen Strokes", "Widen the strokes in the image until they fit"),
]

_SIZE_MODES = [
    ("PLATE_WIDTH", "Plate width", "Choose the plate's width; the distance follows"),
    ("DISTANCE", "Distance", "Choose the camera-to-plate distance; the size follows"),
]


class FocalgridProperties(bpy.types.PropertyGroup):
    """Design inputs, render settings and the last result (``Scene.focalgrid``)."""

    # --- camera --------------------------------------------------------------
    use_scene_camera: BoolProperty(
        name="Use Scene Camera",
        description=(
            "Take lens, sensor and resolution from the scene camera and render "
            "settings; otherwise apply the values below to them on Generate"
        ),
        default=True,
    )
    lens_mm: FloatProperty(
        name="Lens (mm)", description="Focal length in mm", default=35.0, min=1.0
    )
    sensor_width_mm: FloatProperty(
        name="Sensor Width (mm)",
        description="Sensor width in mm",
        default=36.0,
        min=1.0,
    )
    resolution_x: IntProperty(name="Width (px)", default=1920, min=16)
    resolution_y: IntProperty(name="Height (px)", default=1080, min=16)

    # --- design ----------------------------------------------------------------
    lines_per_family: IntProperty(
        name="Lines per Family",
        description="Strokes in each family (0 = automatic)",
        default=0,
        min=0,
        soft_max=41,
    )
    stroke_width_px: FloatProperty(
        name="Stroke Width (px)",
        description="Width of every stroke in the image, in pixels",
        default=4.0,
        min=0.5,
        soft_max=20.0,
    )
    margin_frac: FloatProperty(
        name="Margin",
        description="Free margin on every side, as a fraction of the shorter side",
        default=0.05,
        min=0.0,
        max=0.4,
        subtype="FACTOR",
    )
    size_mode: EnumProperty(name="Size", items=_SIZE_MODES, default="PLATE_WIDTH")
    plate_width_mm: FloatProperty(
        name="Plate Width (mm)",
        description="Width of the plate, grid plus border",
        default=300.0,
        min=10.0,
    )
    distance_mm: FloatProperty(
        name="Distance (mm)",
        description="Camera centre to the plate along the optical axis",
        default=500.0,
        min=10.0,
    )
    alpha_deg: FloatProperty(
        name="α (deg)",
        description="Angle between the two line families on the plate",
        default=ALPHA_STAR_DEG,
        min=5.0,
        max=175.0,
        precision=4,
    )
    beta_optimal: BoolProperty(
        name="Optimal β",
        description="Incline the plate at the optimum for α (Corollary 1)",
        default=True,
    )
    beta_deg: FloatProperty(
        name="β (deg)",
        description="Angle between the plate normal and the optical axis",
        default=BETA_STAR_DEG,
        min=1.0,
        max=89.0,
        precision=4,
    )
    light_box: BoolProperty(
        name="Light Box",
        description="Build the light box under the plate",
        default=True,
    )
    show_reference_square: BoolProperty(
        name="Reference Square",
        description=(
            "Show the reference square's corner crosses A-D in the plate's border "
            "strips, as the fabricated plate carries them (off: the rig and its "
            "renders without them)"
        ),
        default=False,
    )

    # --- how the plate is made (its smallest feature) ---------------------------
    process: EnumProperty(
        name="Process",
        description="How the pattern is made: the narrowest stroke must be at "
        "least the process's smallest feature",
        items=_PROCESSES,
        default="NONE",
    )
    nozzle_mm: FloatProperty(
        name="Nozzle (mm)",
        description="FDM nozzle width, the smallest FDM feature",
        default=0.4,
        min=0.01,
        precision=2,
    )
    kerf_mm: FloatProperty(
        name="Kerf (mm)",
        description="Laser kerf (engraved line width), the smallest laser feature",
        default=0.15,
        min=0.005,
        precision=3,
    )
    dpi: FloatProperty(
        name="DPI",
        description="Printer resolution; the smallest printed feature is two dots",
        default=300.0,
        min=10.0,
    )
    adapt: EnumProperty(
        name="Too Narrow",
        description="What to do when a stroke is narrower than the process holds",
        items=_ADAPT,
        default="REFUSE",
    )

    # --- the lens's depth of field -------------------------------------------------
    use_dof: BoolProperty(
        name="Depth of Field",
        description="Render through a real lens's depth of field (the camera's "
        "f-stop and focus distance from the design)",
        default=False,
    )
    f_number: FloatProperty(
        name="f-stop",
        description="The lens's f-number",
        default=8.0,
        min=0.5,
        soft_max=64.0,
        precision=1,
    )
    focus_mm: FloatProperty(
        name="Focus (mm)",
        description="Focus distance; 0: the one that balances the blur at the "
        "pattern's near and far edges",
        default=0.0,
        min=0.0,
    )

    # --- the lens's distortion -------------------------------------------------------
    use_distortion: BoolProperty(
        name="Lens Distortion",
        description="Render and Verify through a radial lens (OpenCV's k1, k2): "
        "a wider, supersampled pinhole render remapped through the model; the "
        "calibrator then estimates k1, k2 with f",
        default=False,
    )
    k1: FloatProperty(
        name="k1",
        description="OpenCV's r² coefficient, normalised by the camera's f "
        "(negative: barrel)",
        default=-0.1,
        min=-0.5,
        max=0.5,
        precision=3,
        step=1,
    )
    k2: FloatProperty(
        name="k2",
        description="OpenCV's r⁴ coefficient, normalised by the camera's f",
        default=0.025,
        min=-0.5,
        max=0.5,
        precision=3,
        step=1,
    )
    lens_supersample: IntProperty(
        name="Supersample",
        description="Wide-render pixels per output pixel side (the remap's "
        "interpolation blur falls with it; the render time grows as its square)",
        default=2,
        min=1,
        max=4,
    )

    # --- a colour camera's pipeline ---------------------------------------------
    use_camera_pipeline: BoolProperty(
        name="Camera Pipeline",
        description="Render and Verify through a colour camera's pipeline (lateral "
        "chromatic aberration, vignetting, a Bayer mosaic and OpenCV's demosaic, "
        "noise, sharpening, JPEG): the calibrator then fits green and measures "
        "the other channels on its lines",
        default=False,
    )
    camera_pipeline: StringProperty(
        name="Camera",
        description="A preset (default, phone, ideal) and key=value overrides, "
        "e.g. phone,demosaic=vng,jpeg_quality=85 (docs/colour.md)",
        default="default",
    )
    camera_seed: IntProperty(
        name="Seed",
        description="The camera pipeline's random seed (its noise)",
        default=0,
        min=0,
    )

    # --- render ----------------------------------------------------------------
    engine: EnumProperty(name="Engine", items=_ENGINES, default="CYCLES")
    samples: IntProperty(name="Samples", default=32, min=1, soft_max=1024)
    output_dir: StringProperty(
        name="Output",
        description="Folder for the render, overlay and result JSON",
        default="//focalgrid/",
        subtype="DIR_PATH",
    )

    # --- last result -------------------------------------------------------------
    has_result: BoolProperty(default=False, options={"SKIP_SAVE"})
    result_source: StringProperty(name="Source", default="")
    result_message: StringProperty(name="Message", default="")
    result_true_f_px: FloatProperty(name="True f (px)", default=0.0)
    result_f_px: FloatProperty(name="Recovered f (px)", default=0.0)
    result_std_px: FloatProperty(name="σ (px)", default=0.0)
    result_ci_low_px: FloatProperty(name="95 % low (px)", default=0.0)
    result_ci_high_px: FloatProperty(name="95 % high (px)", default=0.0)
    result_inside: BoolProperty(name="Truth inside", default=False)
    result_lens_mm: FloatProperty(name="Recovered lens (mm)", default=0.0)
    result_confidence: FloatProperty(name="Confidence", default=0.95)
    result_ci_low_px_at: FloatProperty(name="Interval low (px)", default=0.0)
    result_ci_high_px_at: FloatProperty(name="Interval high (px)", default=0.0)
    result_lens_low_mm: FloatProperty(name="Lens interval low (mm)", default=0.0)
    result_lens_high_mm: FloatProperty(name="Lens interval high (mm)", default=0.0)
    result_json: StringProperty(name="Result JSON", default="")


def store_result(props: FocalgridProperties, result: dict, *, source: str) -> None:
    """Copy a verification or calibration result dict into ``props``.

    Args:
        props: ``scene.focalgrid``.
        result (dict): as returned by :func:`.verify.render_and_calibrate` or
            :func:`..calib.photo.calibrate_photo`.
        source (str): what was calibrated (file name), shown in the panel.
    """
    import json

    props.has_result = True
    props.result_source = source
    props.result_message = str(result.get("message", ""))
    props.result_true_f_px = float(result.get("true_focal_length_px") or 0.0)
    props.result_f_px = float(result.get("focal_length_px") or 0.0)
    props.result_std_px = float(result.get("std_px") or 0.0)
    lo, hi = result.get("ci95_px") or (0.0, 0.0)
    props.result_ci_low_px, props.result_ci_high_px = float(lo), float(hi)
    props.result_inside = bool(result.get("inside", False))
    props.result_lens_mm = float(result.get("lens_mm_recovered") or 0.0)
    # f's interval at the result's own confidence (ci_px), and the lens's
    props.result_confidence = float(result.get("confidence") or 0.95)
    lo, hi = result.get("ci_px") or result.get("ci95_px") or (0.0, 0.0)
    props.result_ci_low_px_at, props.result_ci_high_px_at = float(lo), float(hi)
    lo, hi = result.get("lens_interval_mm") or (0.0, 0.0)
    props.result_lens_low_mm, props.result_lens_high_mm = float(lo), float(hi)
    props.result_json = json.dumps(result)


def maker_limits(props: FocalgridProperties):
    """The :class:`calib.design.MakerLimits` of the panel's process (None: any)."""
    from ..calib.pattern import MakerLimits

    if props.process == "NONE":
        return None
    return MakerLimits(
        props.process.lower(),
        nozzle_mm=props.nozzle_mm,
        kerf_mm=props.kerf_mm,
        dpi=props.dpi,
    )


def lens_model(props: FocalgridProperties):
    """The :class:`calib.lensrender.LensModel` of the panel (None: a pinhole)."""
    from ..calib.synth import LensModel

    if not props.use_distortion:
        return None
    return LensModel(props.k1, props.k2, supersample=props.lens_supersample)


def camera_model(props: FocalgridProperties):
    """The :class:`calib.synth.CameraPipeline` of the panel (None: off).

    Raises:
        InputError: a bad camera text.
    """
    from ..calib.synth import parse_camera

    if not props.use_camera_pipeline:
        return None
    return parse_camera(props.camera_pipeline)


def design_kwargs(props: FocalgridProperties) -> dict:
    """Keyword arguments of :func:`.scene.design_params_for_scene` from ``props``."""
    by_distance = props.size_mode == "DISTANCE"
    limits = maker_limits(props)
    return {
        "limits": limits,
        "adapt": None if limits is None or props.adapt == "REFUSE" else props.adapt,
        "alpha_deg": props.alpha_deg,
        "beta_deg": None if props.beta_optimal else props.beta_deg,
        "lines_per_family": props.lines_per_family or None,
        "stroke_width_px": props.stroke_width_px,
        "margin_frac": props.margin_frac,
        "distance_mm": props.distance_mm if by_distance else None,
        "plate_width_mm": None if by_distance else props.plate_width_mm,
    }


def depth_of_field(p) -> tuple[float | None, float | None]:
    """(f-number or None when off, focus in mm or None for the balanced one)."""
    if not p.use_dof:
        return None, None
    return float(p.f_number), (float(p.focus_mm) or None)


def apply_custom_camera(scene: bpy.types.Scene, props: FocalgridProperties) -> None:
    """Unless ``props.use_scene_camera``, write the panel's lens, sensor width and
    resolution into the scene camera and render settings (100 %)."""
    if props.use_scene_camera or scene.camera is None:
        return
    cam = scene.camera.data
    cam.lens_unit = "MILLIMETERS"
    cam.lens = props.lens_mm
    cam.sensor_width = props.sensor_width_mm
    cam.sensor_fit = "AUTO"
    r = scene.render
    r.resolution_x, r.resolution_y = props.resolution_x, props.resolution_y
    r.resolution_percentage = 100


CLASSES = (FocalgridProperties,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    """Register the PropertyGroup and attach it as ``Scene.focalgrid``."""
    _register_classes()
    bpy.types.Scene.focalgrid = PointerProperty(type=FocalgridProperties)


def unregister() -> None:
    """Remove ``Scene.focalgrid`` and unregister the PropertyGroup."""
    del bpy.types.Scene.focalgrid
    _unregister_classes()
