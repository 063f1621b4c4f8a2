"""Operators: thin wrappers that read ``Scene.focalgrid``, call one public function
and report through ``self.report`` (never a traceback for an expected failure)."""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from ..calib.core import FocalgridError
from . import ids

_PKG = __package__.rsplit(".", 1)[0]  # focalgrid, or bl_ext.<repo>.focalgrid

_FORMATS = [
    ("step", "STEP", "Plate and rig solids (STEP)"),
    ("stl", "STL", "Plate and rig meshes (STL)"),
    ("3mf", "3MF", "Plate for multi-colour 3D printing (3MF)"),
    ("svg", "SVG", "1:1 printable pattern and laser-cut sheets (SVG)"),
    ("dxf", "DXF", "Laser-cut sheets (DXF)"),
    ("pdf", "PDF", "1:1 printable pattern tiled on pages (PDF)"),
]


class _Progress:
    """``context.window_manager`` progress, if there is a window manager."""

    def __init__(self, context):
        self.wm = getattr(context, "window_manager", None)
        if self.wm is not None:
            try:
                self.wm.progress_begin(0.0, 1.0)
            except (AttributeError, RuntimeError):
                self.wm = None

    def __call__(self, fraction: float, message: str = "") -> None:
        if self.wm is not None:
            self.wm.progress_update(max(0.0, min(1.0, float(fraction))))

    def end(self) -> None:
        if self.wm is not None:
            self.wm.progress_end()


def _output_dir(path: str) -> Path:
    """An absolute output folder: Blender's ``//`` is relative to the .blend file,
    or to the system temporary folder when the file is not saved."""
    if path.startswith("//") and not bpy.data.filepath:
        import tempfile

        return Path(tempfile.gettempdir()) / (path[2:] or "focalgrid")
    return Path(bpy.path.abspath(path or "//focalgrid/"))


def _current_design(context):
    """The design of the current rig, or one computed from the panel's settings."""
    from ..calib.pattern import Design, design_pattern
    from . import props, scene

    text = scene.rig_design_json(context.scene)
    if text:
        return Design.from_json(text)
    p = context.scene.focalgrid
    return design_pattern(
        scene.design_params_for_scene(context.scene, **props.design_kwargs(p))
    )


def fabrication_status() -> str:
    """Why fabrication export is unavailable ("" when it is available)."""
    try:
        cad = importlib.import_module(".cad", _PKG)
    except ImportError as exc:  # pragma: no cover - cad is part of the package
        return f"the fabrication module cannot be imported: {exc}"
    if not callable(getattr(cad, "fabricate", None)) or (
        importlib.util.find_spec(f"{_PKG}.cad.fabrication") is None
    ):
        return "fabrication export is not part of this build yet"
    if importlib.util.find_spec("build123d") is None:
        return "fabrication needs build123d, which is not installed"
    return ""


class FOCALGRID_OT_generate_rig(bpy.types.Operator):
    """Build the optimal pattern rig (plate, strokes, light box) in front of the
    scene camera and move the camera to the design's pose"""

    bl_idname = ids.OP_GENERATE_RIG
    bl_label = "Generate Rig"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    def execute(self, context):
        from ..calib.pattern import design_pattern
        from . import props, scene
        from .verify_job import restore_struct, snapshot_struct

        p = context.scene.focalgrid
        sc = context.scene
        saved = []
        try:
            scene.ensure_camera(sc)
            saved = [(s, snapshot_struct(s)) for s in (sc.camera.data, sc.render)]
            props.apply_custom_camera(sc, p)
            design = design_pattern(
                scene.design_params_for_scene(sc, **props.design_kwargs(p))
            )
            scene.build_rig(sc, design, light_box=p.light_box)
            scene.set_depth_of_field(sc.camera, design, *props.depth_of_field(p))
        except FocalgridError as exc:
            for struct, values in saved:  # e.g. a stroke too narrow for the process
                restore_struct(struct, values)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        pl = design.plate
        self.report(
            {"INFO"},
            f"focalgrid rig: {design.lines_per_family} lines per family, plate "
            f"{pl.x_max_mm - pl.x_min_mm:.1f} x {pl.y_max_mm - pl.y_min_mm:.1f} mm, "
            f"distance {design.distance_mm:.1f} mm, β = {design.beta_deg:.2f}°",
        )
        return {"FINISHED"}


class FOCALGRID_OT_render_verify(bpy.types.Operator):
    """Render the rig from the scene camera, recover the focal length from the
    render and compare it with the camera's true focal length (Esc cancels)"""

    bl_idname = ids.OP_RENDER_VERIFY
    bl_label = "Render and Verify"
    bl_options = {"REGISTER"}  # noqa: RUF012

    #: seconds between two looks at the job (modal form)
    TIMER_STEP = 0.1

    @classmethod
    def poll(cls, context):
        from . import scene

        if context.scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        if scene.rig_collection(context.scene) is None:
            cls.poll_message_set("Generate the rig first")
            return False
        return True

    def _job(self, context):
        """The :class:`.verify_job.VerifyJob` for the panel's settings."""
        from ..calib.pattern import Design
        from . import props, render, scene
        from .verify_job import VerifyJob

        p = context.scene.focalgrid
        return VerifyJob(
            context.scene,
            Design.from_json(scene.rig_design_json(context.scene)),
            _output_dir(p.output_dir),
            render_params=render.RenderParams(
                engine=render.Engine(p.engine), samples=p.samples, seed=0
            ),
            depth_of_field=props.depth_of_field(p),
            lens=props.lens_model(p),
        )

    def _failed(self, context, message: str):
        p = context.scene.focalgrid
        p.has_result = False
        p.result_message = message
        self.report({"ERROR"}, message)
        return {"CANCELLED"}

    def _finished(self, context, result: dict):
        from . import props

        props.store_result(
            context.scene.focalgrid, result, source=os.path.basename(result["render"])
        )
        self.report(
            {"INFO"} if result["inside"] else {"WARNING"},
            "focalgrid: " + result["message"],
        )
        return {"FINISHED"}

    def execute(self, context):
        """Blocking (scripts, background mode, tests)."""
        progress = _Progress(context)
        try:
            result = self._job(context).run(progress=progress)
        except FocalgridError as exc:
            return self._failed(context, str(exc))
        finally:
            progress.end()
        return self._finished(context, result)

    def invoke(self, context, event):
        """Modal: the job's steps from a timer, Blender's render job for the render,
        the calibrator in a worker thread; a progress bar and a status text."""
        if context.window is None or bpy.app.background:
            return self.execute(context)
        try:
            self.job = self._job(context)
        except FocalgridError as exc:
            return self._failed(context, str(exc))
        wm = context.window_manager
        self.timer = wm.event_timer_add(self.TIMER_STEP, window=context.window)
        wm.progress_begin(0.0, 1.0)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context) -> None:
        wm = context.window_manager
        wm.event_timer_remove(self.timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        job = self.job
        if event.type == "ESC":
            if job.step_name == "render" and job.state == "waiting":
                # Blender's render job cancels on Esc; its render_cancel handler
                # then cancels the job (and the scene is put back)
                return {"PASS_THROUGH"}
            job.cancel()
            self._end(context)
            self.report({"WARNING"}, "focalgrid: Render and Verify " + job.message)
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            job.step(blocking=False)
        except FocalgridError as exc:
            self._end(context)
            return self._failed(context, str(exc))
        except Exception as exc:  # not expected: still end the timer and the bar
            self._end(context)
            return self._failed(context, f"{type(exc).__name__}: {exc}")
        if job.state == "cancelled":  # the render job was cancelled
            self._end(context)
            self.report({"WARNING"}, "focalgrid: Render and Verify " + job.message)
            return {"CANCELLED"}
        context.window_manager.progress_update(job.progress)
        context.workspace.status_text_set(
            f"focalgrid: {job.message} ({100 * job.progress:.0f} %), Esc to cancel"
        )
        if job.state == "done":
            self._end(context)
            return self._finished(context, job.result)
        return {"PASS_THROUGH"}


class FOCALGRID_OT_export_fabrication(bpy.types.Operator):
    """Write the fabrication files (plate, printable pattern, light box) of the
    current design into a folder"""

    bl_idname = ids.OP_EXPORT_FABRICATION
    bl_label = "Export Fabrication Files"
    bl_options = {"REGISTER"}  # noqa: RUF012

    directory: StringProperty(name="Folder", subtype="DIR_PATH")
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    overwrite: BoolProperty(
        name="Overwrite", description="Replace files that already exist", default=False
    )
    formats: EnumProperty(
        name="Formats",
        items=_FORMATS,
        options={"ENUM_FLAG"},
        default={f[0] for f in _FORMATS},
    )

    @classmethod
    def poll(cls, context):
        why = fabrication_status()
        if why:
            cls.poll_message_set(why)
            return False
        if context.scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        return True

    @classmethod
    def description(cls, context, properties):
        why = fabrication_status()
        doc = cls.__doc__.replace("\n", " ")
        return f"{doc}. Unavailable: {why}" if why else doc

    def invoke(self, context, event):
        if not self.directory:
            self.directory = str(_output_dir(context.scene.focalgrid.output_dir))
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..cad import FabricationOptions, fabricate

        if not self.directory:
            self.report({"ERROR"}, "choose a folder for the fabrication files")
            return {"CANCELLED"}
        if not self.formats:
            self.report({"ERROR"}, "choose at least one format")
            return {"CANCELLED"}
        out = Path(bpy.path.abspath(self.directory))
        progress = _Progress(context)
        try:
            design = _current_design(context)
            options = FabricationOptions(
                formats=sorted(self.formats), overwrite=self.overwrite
            )
            files = fabricate(design, out, options, progress=progress)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except ImportError as exc:
            self.report({"ERROR"}, f"fabrication is not available: {exc}")
            return {"CANCELLED"}
        finally:
            progress.end()
        self.report({"INFO"}, f"focalgrid: wrote {len(files)} files to {out}")
        return {"FINISHED"}


class FOCALGRID_OT_calibrate_image(bpy.types.Operator):
    """Recover the focal length from a photo of the pattern (principal point at the
    image centre, or a camera file's) and build the camera that took it: a camera
    named after the photo, with the photo as its background image"""

    bl_idname = ids.OP_CALIBRATE_IMAGE
    bl_label = "Calibrate Photo"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    filepath: StringProperty(name="Photo", subtype="FILE_PATH")
    filter_image: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    match_camera: BoolProperty(
        name="Match Camera",
        description=(
            "Create or update the camera 'focalgrid <photo>' (sensor fit and width, "
            "lens, principal point as lens shift), make it the scene camera, set the "
            "render resolution to the photo's and show the photo behind it in "
            "camera view"
        ),
        default=True,
    )
    sensor_width: FloatProperty(
        name="Sensor Width (mm)",
        description=(
            "The camera's sensor width across the photo's x axis; 0: unknown (a "
            "36 mm full-frame sensor along the photo's longer side, the lens then "
            "being the full-frame equivalent)"
        ),
        default=0.0,
        min=0.0,
        soft_max=60.0,
    )
    lens_distortion: EnumProperty(
        name="Lens Distortion",
        items=[
            (
                "ESTIMATE",
                "Estimate k1",
                "Estimate radial distortion from the straightness of the strokes "
                "(plumb-line); its uncertainty widens the interval",
            ),
            ("ESTIMATE_K1K2", "Estimate k1, k2", "Estimate k1 and k2 from the strokes"),
            (
                "ESTIMATE_DIVISION",
                "Estimate (division model)",
                "Estimate the one-parameter division model from the strokes (fits "
                "strong barrel distortion better than k1 alone)",
            ),
            ("GIVEN", "Given", "Known OpenCV coefficients (below)"),
            (
                "CAMERA_FILE",
                "Camera File",
                "A previous calibration (below; e.g. from `focalgrid lens`): its "
                "principal point and distortion; its covariance widens the interval",
            ),
            ("NONE", "None (pinhole)", "Treat the camera as a pinhole"),
        ],
        default="ESTIMATE",
    )
    camera_file: StringProperty(
        name="Camera File",
        description=(
            "OpenCV YAML/XML/JSON camera matrix and distortion (with a covariance "
            "when written by `focalgrid lens`)"
        ),
        subtype="FILE_PATH",
        default="",
    )
    checkerboard: StringProperty(
        name="Checkerboard",
        description=(
            "A checkerboard photo: its inner corners COLSxROWS (e.g. 9x6), or "
            "'auto' to find the size; every corner is used. Empty: the stroke grid"
        ),
        default="",
    )
    distortion_coefficients: StringProperty(
        name="Coefficients",
        description=(
            "OpenCV's k1,k2,p1,p2,k3 about the principal point; append @F for the "
            "focal length (px) they were calibrated with"
        ),
        default="",
    )
    as_built_readings: StringProperty(
        name="As Built X,Y,D1,D2",
        description=(
            "The print's reference square as measured, in mm, on the printed face "
            "as the camera sees it: X = AB along the plate's x, Y = AD up the "
            "plate, D1 = AC (lower-left to upper-right), D2 = BD (lower-right to "
            "upper-left); type every decimal read. For a checkerboard: its "
            "inner-corner rectangle. Empty: not measured (the process's default "
            "tolerance)"
        ),
        default="",
    )
    as_built_nominal: StringProperty(
        name="Nominal Side (mm)",
        description=(
            "The reference square's nominal side N (or NX,NY for a rectangle), in mm"
        ),
        default="",
    )
    as_built_sigma: FloatProperty(
        name="Reading Sigma (mm)",
        description=(
            "One reading's standard deviation, the rule's accuracy (0.2 mm: a "
            "steel rule; 0.05 mm: a caliper); the typed resolution is added"
        ),
        default=0.2,
        min=0.0,
        soft_max=1.0,
    )
    pattern_process: EnumProperty(
        name="Made By",
        description=(
            "How the pattern was made: its default tolerance when nothing is "
            "measured (an assumption; measure the reference square to replace it)"
        ),
        items=[
            ("PRINT", "Print", "Printed on paper or film"),
            ("FDM", "FDM", "3D printed"),
            ("LASER", "Laser", "Laser engraved or cut"),
            (
                "EXACT",
                "Exact",
                "A target whose geometry is trusted (a render, glass or a metrology "
                "target): no pattern part in the interval",
            ),
        ],
        default="PRINT",
    )

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def _pattern(self):
        """The pattern as made: the readings (with the nominal side), exact, or
        the process's default tolerance (the command line's --as-built,
        --as-built-sigma and --process)."""
        from ..calib import PatternOptions
        from ..calib.core import InputError

        readings = self.as_built_readings.strip()
        if readings:
            nominal = self.as_built_nominal.strip()
            if not nominal:
                raise InputError(
                    "the reference square's readings need its nominal side (mm)"
                )
            return PatternOptions.from_readings(
                f"{readings}@{nominal}", float(self.as_built_sigma)
            )
        if self.pattern_process == "EXACT":
            return PatternOptions.exact()
        return PatternOptions.process_default(self.pattern_process.lower())

    def _photo_setup(self):
        """The photo's set-up from the lens options (the CLI's min-tilt rule)."""
        from ..calib.camera import Distortion, DistortionModel
        from ..calib.photo import DistortionSetup, PhotoSetup

        mode = self.lens_distortion
        if mode == "NONE":
            return PhotoSetup()
        if mode == "GIVEN":
            return PhotoSetup(
                DistortionSetup.GIVEN,
                coefficients=Distortion.parse(self.distortion_coefficients),
            )
        if mode == "CAMERA_FILE":
            return PhotoSetup(
                DistortionSetup.CAMERA_FILE,
                camera_file=bpy.path.abspath(self.camera_file),
            )
        model = {
            "ESTIMATE_K1K2": DistortionModel.K1K2,
            "ESTIMATE_DIVISION": DistortionModel.DIVISION,
        }.get(mode, DistortionModel.K1)
        # a photo whose lines do not determine the distortion is a pinhole
        return PhotoSetup(
            DistortionSetup.ESTIMATED, model=model, distortion_required=False
        )

    def _target(self) -> dict:
        """``calibrate_photo``'s target options from the Checkerboard field."""
        text = self.checkerboard.strip().lower()
        if not text:
            return {}
        if text == "auto":
            return {"target": "checkerboard"}
        return {"target": "checkerboard", "board": text}

    def execute(self, context):
        from ..calib.photo import calibrate_photo
        from . import camera_import, props

        p = context.scene.focalgrid
        path = bpy.path.abspath(self.filepath)
        if not self.filepath or not os.path.isfile(path):
            self.report({"ERROR"}, f"no such photo: {self.filepath!r}")
            return {"CANCELLED"}
        progress = _Progress(context)
        # everything that can fail runs before the scene is touched
        try:
            progress(0.1, "calibrating")
            photo = calibrate_photo(
                path,
                self._photo_setup(),
                alpha_deg=p.alpha_deg,
                pattern=self._pattern(),
                **self._target(),
            )
            settings = photo_camera_settings(photo, self.sensor_width or None)
        except FocalgridError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            progress.end()
        result = photo.to_dict()
        result["lens_mm_recovered"] = settings["lens_mm"]
        if "lens_interval_mm" in settings:
            result["lens_interval_mm"] = settings["lens_interval_mm"]
        msg = "focalgrid: " + result["message"]
        if self.match_camera:
            name = camera_import.camera_name(path)
            obj, changed = camera_import.apply_camera_settings(
                context.scene, name, settings
            )
            camera_import.set_background_photo(obj, path)
            c = obj.data
            vertical = c.sensor_fit == "VERTICAL"
            msg += (
                f"; camera {obj.name!r}: {c.lens:.3f} mm on a "
                f"{c.sensor_height if vertical else c.sensor_width:.2f} mm sensor "
                f"{'height' if vertical else 'width'}, shift {c.shift_x:+.4f}, "
                f"{c.shift_y:+.4f}"
            )
            if changed:
                msg += "; changed the scene's " + "; ".join(changed)
        props.store_result(p, result, source=os.path.basename(path))
        if photo.calibration.distortion is not None and self.match_camera:
            msg += "; Blender's camera is a pinhole: the lens distortion is not applied"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


def photo_camera_settings(photo, sensor_width_mm: float | None) -> dict:
    """The Blender camera settings of a :func:`~..calib.photo.calibrate_photo`
    result (f, the principal point it is conditional on, the photo's size, f's
    interval), by :func:`~..calib.camera.blender_settings`.

    Args:
        photo (PhotoCalibration): ``calibrate_photo``'s result.
        sensor_width_mm (float | None): the sensor across the photo's x axis;
            None: 36 mm along the longer side.
    """
    import numpy as np

    from ..calib.camera import CameraModel, blender_settings

    f = photo.focal_length_px
    cx, cy = photo.principal_point_px
    model = CameraModel(
        np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]]),
        image_size=(photo.width_px, photo.height_px),
        interval_px=photo.ci_px,
        confidence=photo.confidence,
        sensor_width_mm=sensor_width_mm,
        source="focalgrid Calibrate Photo",
    )
    return blender_settings(model)


CLASSES = (
    FOCALGRID_OT_generate_rig,
    FOCALGRID_OT_render_verify,
    FOCALGRID_OT_export_fabrication,
    FOCALGRID_OT_calibrate_image,
)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
