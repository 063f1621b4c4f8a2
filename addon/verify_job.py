"""Render and Verify as a job of small steps: what the modal operator drives from a
timer, and what :func:`.verify.render_and_calibrate` runs in one go.

The steps (:data:`STEPS`)::

    prepare    snapshot the settings the job changes; depth of field, render
               settings, output path; hide the other objects from the render;
               with a lens (k1, k2): the camera and frame of the wide,
               supersampled pinhole render (:mod:`calib.lensrender`)
    render     blocking: bpy.ops.render.render(write_still=True); modal: the
               render job (INVOKE_DEFAULT), finished by the render_complete /
               render_cancel handlers, its progress from render_stats
    calibrate  with a lens, the wide render remapped through it into render.png;
               the calibrator (pure, no bpy; with a lens it estimates k1, k2):
               in a worker thread when modal, so the UI stays responsive
    finish     the comparison, the overlay and result.json

:attr:`VerifyJob.progress` grows from 0 to 1 through the steps. :meth:`VerifyJob.cancel`
at any step puts back every setting the job changed (render, image, colour
management, Cycles and EEVEE settings, the camera's depth of field, the output
path, the objects it hid), so the scene is as it was; the files already written
to the output folder stay. ``tests/addon/test_verify_job.py`` drives this under
the bpy module step by step.
"""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import bpy

from ..calib.core import InputError

#: The job's steps, in order.
STEPS = ("prepare", "render", "calibrate", "finish")
#: progress at the start of each step, and at the end.
_START = {"prepare": 0.0, "render": 0.05, "calibrate": 0.6, "finish": 0.9}
_SAMPLE = re.compile(r"Sample (\d+)/(\d+)")
_SIMPLE = {"BOOLEAN", "INT", "FLOAT", "STRING", "ENUM"}


def snapshot_struct(struct) -> dict:
    """The writable plain properties of an RNA struct (bool, int, float, string,
    enum, and ID pointers) as a dict, for :func:`restore_struct`."""
    out = {}
    for prop in struct.bl_rna.properties:
        if prop.is_readonly or prop.identifier == "rna_type":
            continue
        if prop.type in _SIMPLE or (
            prop.type == "POINTER" and isinstance(prop.fixed_type, bpy.types.ID)
        ):
            value = getattr(struct, prop.identifier)
            if prop.type in _SIMPLE and getattr(prop, "is_array", False):
                value = tuple(value)
            elif prop.type == "ENUM" and prop.is_enum_flag:
                value = set(value)
            out[prop.identifier] = value
    return out


def restore_struct(struct, values: dict) -> None:
    """Set ``values`` (from :func:`snapshot_struct`) back on ``struct``. Two passes:
    a setting that depends on another (an enum's items) takes on the second."""
    for _ in range(2):
        for name, value in values.items():
            try:
                now = getattr(struct, name)
                if isinstance(value, tuple):
                    now = tuple(now)
                if now != value:
                    setattr(struct, name, value)
            except (AttributeError, TypeError, ValueError):
                pass


class VerifyJob:
    """One render → calibrate → compare, in steps.

    Args:
        scene (bpy.types.Scene): the scene with the rig and its camera.
        design (calib.design.Design): the rig's design.
        out_dir (str | Path): output folder (created).
        render_params (render.RenderParams | None): engine, samples, seed.
            Defaults to Cycles, 32 samples.
        confidence (float): interval confidence. Defaults to 0.95.
        isolate (bool): hide the other objects from the render meanwhile.
            Defaults to True.
        depth_of_field (tuple | None): (f-number or None, focus mm or None) for
            :func:`.scene.set_depth_of_field`; None leaves the camera's.
        lens (calib.lensrender.LensModel | None): render through this radial
            lens (a wide pinhole render remapped through k1, k2; the camera and
            frame are put back right after the render) and estimate k1, k2 with
            the focal length. Defaults to None (a pinhole).
        restore_settings (bool): put the render settings back when the job
            finishes, too (a cancel always does). Defaults to False: they stay, as
            the panel documents.
        camera (calib.synth.CameraPipeline | None): put the render through a
            colour camera's pipeline (seeded by ``camera_seed``) before it is
            calibrated (:func:`.verify_steps.apply_camera_to_render`). Defaults
            to None (the render as it is).
        camera_seed (int): the pipeline's random seed. Defaults to 0.
    """

    def __init__(
        self,
        scene,
        design,
        out_dir: str | Path,
        *,
        render_params=None,
        confidence: float = 0.95,
        isolate: bool = True,
        depth_of_field: tuple | None = None,
        lens=None,
        restore_settings: bool = False,
        camera=None,
        camera_seed: int = 0,
    ) -> None:
        from . import render as rnd

        self.scene = scene
        self.design = design
        self.out = Path(out_dir).resolve()
        self.params = render_params or rnd.RenderParams()
        self.confidence = float(confidence)
        self.isolate = isolate
        self.depth_of_field = depth_of_field
        self.lens = lens
        self.camera = camera
        self.camera_seed = int(camera_seed)
        self._lens_saved: list[tuple[object, dict]] = []
        self.restore_settings = restore_settings
        self.step_index = 0
        self.progress = 0.0
        self.message = "waiting to start"
        self.state = "pending"  # running, waiting, done, cancelled, failed
        self.result: dict | None = None
        self.error: str | None = None
        self._saved: list[tuple[object, dict]] = []
        self._hidden: list = []
        self._render_path = self.out / "render.png"
        self._render_done: str | None = None  # "complete" / "cancel"
        self._handlers: list[tuple[list, object]] = []
        self._worker: threading.Thread | None = None
        self._cal = None
        self._cal_error: BaseException | None = None
        self._t0 = 0.0

    # --------------------------------------------------------------- public
    @property
    def finished(self) -> bool:
        """Done, cancelled or failed."""
        return self.state in ("done", "cancelled", "failed")

    @property
    def step_name(self) -> str:
        """The step the job is at (``"done"`` after the last)."""
        return STEPS[self.step_index] if self.step_index < len(STEPS) else "done"

    def step(self, *, blocking: bool = True) -> bool:
        """Advance the job by one step (or, for a step that is waiting on the
        render job or the worker thread, look whether it is done).

        Args:
            blocking (bool): render and calibrate in this call (True), or start the
                render job / the worker thread and return at once (False; the
                modal operator's form).

        Returns:
            bool: True while the job is not finished.

        Raises:
            FocalgridError: a step failed (the job is then ``failed`` and the
                objects it hid and the output path are back).
        """
        if self.finished:
            return False
        try:
            getattr(self, "_" + self.step_name)(blocking)
        except BaseException as exc:
            self.state = "failed"
            self.error = str(exc)
            self._remove_handlers()
            self._undo(everything=False)
            raise
        return not self.finished

    def run(self, progress=None) -> dict:
        """All steps, blocking; ``progress(fraction, message)`` after each.

        Returns:
            dict: the result (see :func:`.verify.render_and_calibrate`).
        """
        while self.step(blocking=True):
            if progress is not None:
                progress(self.progress, self.message)
        if progress is not None:
            progress(self.progress, self.message)
        return self.result

    def cancel(self) -> None:
        """Stop and put the scene back as it was before :meth:`step` first ran."""
        if self.finished:
            return
        self._remove_handlers()
        self._undo(everything=True)
        self.state = "cancelled"
        self.message = "cancelled; the scene is as it was"

    # ---------------------------------------------------------------- steps
    def _advance(self, message: str) -> None:
        self.step_index += 1
        name = self.step_name
        self.progress = _START.get(name, 1.0)
        self.message = message
        if name == "done":
            self.state = "done"

    def _prepare(self, blocking: bool) -> None:
        from . import render as rnd
        from . import scene as rig
        from .verify_steps import result_header

        self.state = "running"
        sc = self.scene
        cam = rig.scene_camera(sc)
        truth = rig.scene_intrinsics(sc, cam).camera()  # square pixels, or an error
        src = self._lens_frame(truth)  # a lens that folds over: an error now
        structs = [
            sc.render,
            sc.render.image_settings,
            sc.view_settings,
            cam.data.dof,
            getattr(sc, "cycles", None),
            getattr(sc, "eevee", None),
        ]
        self._saved = [(s, snapshot_struct(s)) for s in structs if s is not None]
        self.out.mkdir(parents=True, exist_ok=True)
        if self.depth_of_field is not None:
            rig.set_depth_of_field(cam, self.design, *self.depth_of_field)
        rnd.configure_render(sc, self.params)
        keep = {cam.name}
        coll = rig.rig_collection(sc)
        if coll is not None:
            keep |= {o.name for o in coll.all_objects}
        if self.isolate:
            for obj in sc.objects:
                if obj.name not in keep and not obj.hide_render:
                    obj.hide_render = True
                    self._hidden.append(obj)
        sc.render.filepath = str(self._render_path)
        sc.render.use_file_extension = False
        design_path = self.design.save(self.out / "design.json")
        self.result = result_header(
            sc, self.design, self._render_path, self.params, self.confidence
        )
        self.result["design"] = str(design_path)
        if self.camera is not None:
            self.result["camera_pipeline"] = {
                "pipeline": self.camera.to_dict(),
                "label": self.camera.label(),
                "seed": self.camera_seed,
            }
        if self.lens is not None:
            self._render_path = self.out / "render_pinhole_wide.png"
            sc.render.filepath = str(self._render_path)
            self.result["lens_distortion"] = self._wide_camera(cam, src)
        self._advance("rendering")

    def _lens_frame(self, truth):
        """The wide render of :func:`calib.lensrender.source_frame` for the
        camera ``truth`` (None without a lens)."""
        from ..calib.synth import source_frame

        if self.lens is None:
            return None
        size = (truth.width_px, truth.height_px)
        return source_frame(
            size, truth.focal_length_px, truth.principal_point_px, self.lens
        )

    def _wide_camera(self, cam, src) -> dict:
        """Turn the camera and frame into the wide, supersampled pinhole ``src``
        (same axis, same lens in mm, no shift); :meth:`_put_camera_back` undoes
        it. Returns the lens's entry of the result."""
        r = self.scene.render
        keep = ("resolution_x", "resolution_y", "resolution_percentage")
        self._lens_saved = [
            (cam.data, snapshot_struct(cam.data)),
            (r, {k: getattr(r, k) for k in keep}),
        ]
        cam.data.sensor_fit = "HORIZONTAL"
        cam.data.sensor_width = cam.data.lens * src.width_px / src.focal_length_px
        cam.data.shift_x = cam.data.shift_y = 0.0
        r.resolution_x, r.resolution_y = src.width_px, src.height_px
        r.resolution_percentage = 100
        return {
            **self.lens.to_dict(),
            "estimate": "k1k2",
            "source": src.to_dict(),
            "wide_render": str(self._render_path),
        }

    def _put_camera_back(self) -> None:
        for struct, values in self._lens_saved:
            try:
                restore_struct(struct, values)
            except ReferenceError:  # removed meanwhile
                pass
        self._lens_saved = []

    def _render(self, blocking: bool) -> None:
        if blocking:
            self._t0 = time.perf_counter()
            bpy.ops.render.render(write_still=True, scene=self.scene.name)
            self._render_done = "complete"
        elif self.state != "waiting":
            self._t0 = time.perf_counter()
            self._add_handler(bpy.app.handlers.render_complete, self._on_complete)
            self._add_handler(bpy.app.handlers.render_cancel, self._on_cancel)
            self._add_handler(bpy.app.handlers.render_stats, self._on_stats)
            self.state = "waiting"
            self._start_render_job()
            return
        if self._render_done is None:
            return  # the render job is still running
        self._remove_handlers()
        if self._render_done == "cancel":
            self.cancel()
            return
        self.state = "running"
        self.result["render_seconds"] = round(time.perf_counter() - self._t0, 3)
        self._unhide()
        self._put_camera_back()
        self.scene.render.filepath, self.scene.render.use_file_extension = (
            self._original("render", "filepath", "use_file_extension")
        )
        if not self._render_path.is_file():
            raise InputError(f"the render did not write {self._render_path}")
        self._advance(
            "calibrating" if self.lens is None else "through the lens, calibrating"
        )

    def _calibrate(self, blocking: bool) -> None:
        from .verify_steps import lens_and_calibrate

        if blocking:
            self._t0 = time.perf_counter()
            self._cal = lens_and_calibrate(self.result)
        elif self._worker is None:
            self._t0 = time.perf_counter()

            def work():
                try:
                    self._cal = lens_and_calibrate(self.result)
                except BaseException as exc:  # handed to the main thread
                    self._cal_error = exc

            self.state = "waiting"
            self._worker = threading.Thread(target=work, daemon=True)
            self._worker.start()
            return
        elif self._worker.is_alive():
            return
        if self._cal_error is not None:
            raise self._cal_error
        self.state = "running"
        self.result["calibrate_seconds"] = round(time.perf_counter() - self._t0, 3)
        self._advance("writing the overlay")

    def _finish(self, blocking: bool) -> None:
        from .verify_steps import finish_result

        finish_result(self.result, self._cal, self.scene, self.out)
        if self.restore_settings:
            self._undo(everything=True)
        self._saved = []
        self._advance("done")

    # -------------------------------------------------------------- helpers
    def _original(self, which: str, *names: str) -> tuple:
        struct = {"render": self.scene.render}[which]
        for s, values in self._saved:
            if s == struct:
                return tuple(values[n] for n in names)
        return tuple(getattr(struct, n) for n in names)

    def _unhide(self) -> None:
        for obj in self._hidden:
            try:
                obj.hide_render = False
            except ReferenceError:  # removed meanwhile
                pass
        self._hidden = []

    def _undo(self, *, everything: bool) -> None:
        self._unhide()
        self._put_camera_back()
        if everything:
            for struct, values in self._saved:
                restore_struct(struct, values)
        elif self._saved:
            r = self.scene.render
            r.filepath, r.use_file_extension = self._original(
                "render", "filepath", "use_file_extension"
            )

    def _start_render_job(self) -> None:
        """Blender's render job (a window shows it, Esc cancels it); under the bpy
        module it renders before it returns. Its handlers say when it is over."""
        bpy.ops.render.render("INVOKE_DEFAULT", write_still=True)

    def _add_handler(self, handlers: list, fn) -> None:
        handlers.append(fn)
        self._handlers.append((handlers, fn))

    def _remove_handlers(self) -> None:
        for handlers, fn in self._handlers:
            if fn in handlers:
                handlers.remove(fn)
        self._handlers = []

    def _on_complete(self, *args) -> None:
        self._render_done = "complete"

    def _on_cancel(self, *args) -> None:
        self._render_done = "cancel"

    def _on_stats(self, stats, *args) -> None:
        m = _SAMPLE.search(str(stats))
        if m and int(m.group(2)) > 0:
            frac = int(m.group(1)) / int(m.group(2))
            lo, hi = _START["render"], _START["calibrate"]
            self.progress = lo + (hi - lo) * min(1.0, frac)
            self.message = f"rendering: sample {m.group(1)}/{m.group(2)}"
