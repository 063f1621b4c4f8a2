"""Render and Verify as a modal operator (addon/verify_job.py, addon/operators.py
FOCALGRID_OT_render_verify.modal), driven under the bpy module.

- the job step by step, in its modal form (``step(blocking=False)``: Blender's
  render job through ``INVOKE_DEFAULT`` and its handlers, which under the bpy
  module render synchronously; the calibrator in a worker thread): the progress
  grows through the steps and the render's samples, and the result is the one of
  the blocking form;
- cancel after each step puts every setting back exactly (render, image, colour
  management, Cycles, the camera's depth of field, the output path, the objects
  hidden from the render); a render cancelled by Blender does the same;
- the operator's ``modal()`` with timer events and Esc, with a recording window
  manager (a real event loop needs a window, which the bpy module has not).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

pytestmark = pytest.mark.blender

SIZE = (240, 135)
SAMPLES = 4


def _scene_with_rig(bpy, tmp_path):
    from focalgrid.addon.render import Engine, engine_id

    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y = SIZE
    sc.render.resolution_percentage = 100
    # EEVEE's id in this Blender (BLENDER_EEVEE_NEXT in 4.5); the job switches to Cycles
    sc.render.engine = engine_id(Engine.EEVEE)
    sc.view_settings.view_transform = "AgX"
    sc.render.filepath = "//my_renders/frame_"
    p = sc.focalgrid
    p.samples, p.output_dir = SAMPLES, str(tmp_path / "out")
    p.use_dof, p.f_number = True, 5.6
    bpy.ops.focalgrid.generate_rig()
    sc.camera.data.dof.use_dof = False  # the job turns it on (use_dof above)
    return sc


def _state(bpy) -> dict:
    """The settings a Render and Verify may change, read independently of the
    job's own snapshot."""
    sc = bpy.context.scene
    r, c, dof = sc.render, sc.cycles, sc.camera.data.dof
    return {
        "engine": r.engine,
        "filepath": r.filepath,
        "use_file_extension": r.use_file_extension,
        "format": (r.image_settings.file_format, r.image_settings.color_depth),
        "view": (sc.view_settings.view_transform, sc.view_settings.look),
        "cycles": (c.samples, c.device, c.use_denoising, c.seed, c.max_bounces),
        "dof": (dof.use_dof, round(dof.aperture_fstop, 6), dof.focus_distance),
        "hide_render": sorted((o.name, o.hide_render) for o in bpy.data.objects),
    }


def _job(bpy, sc, tmp_path):
    from focalgrid.addon import operators

    op = SimpleNamespace()
    return operators.FOCALGRID_OT_render_verify._job(op, bpy.context)


def test_modal_job_progress_and_result(focalgrid_addon, tmp_path):
    import bpy

    from focalgrid.addon.verify_job import STEPS

    sc = _scene_with_rig(bpy, tmp_path)
    cube = bpy.data.objects["Cube"]
    job = _job(bpy, sc, tmp_path)
    seen, progress, during_render = [], [], []
    on_stats = job._on_stats

    def recording_stats(stats, *args):
        on_stats(stats, *args)
        during_render.append((job.progress, job.message))

    job._on_stats = recording_stats
    while job.step(blocking=False):
        seen.append(job.step_name)
        progress.append(job.progress)
        if job.step_name == "render":
            assert cube.hide_render  # hidden from the render meanwhile
    assert job.state == "done" and job.progress == 1.0
    assert [s for i, s in enumerate(seen) if i == 0 or seen[i - 1] != s] == list(
        STEPS[1:]
    )
    assert progress == sorted(progress) and progress[0] > 0
    # the render's own progress (render_stats: "Sample n/N") came through
    fractions = [v for v, m in during_render if "sample" in m]
    assert fractions and fractions == sorted(fractions)
    assert 0.05 <= fractions[0] < fractions[-1] <= 0.6  # sample 0/N, ..., N/N
    assert during_render[-1][1] == f"rendering: sample {SAMPLES}/{SAMPLES}"
    r = job.result
    assert r["focal_length_px"] > 0 and (tmp_path / "out" / "result.json").is_file()
    assert (
        abs(r["focal_length_px"] - r["true_focal_length_px"])
        < 0.02 * (r["true_focal_length_px"])
    )
    # after the job: the other objects are back, the output path is the user's
    assert not cube.hide_render
    assert sc.render.filepath == "//my_renders/frame_"


@pytest.mark.parametrize("after", ["prepare", "render", "calibrate"])
def test_cancel_restores_the_scene_exactly(focalgrid_addon, tmp_path, after):
    import bpy

    from focalgrid.addon.verify_job import STEPS, snapshot_struct

    sc = _scene_with_rig(bpy, tmp_path)
    before = _state(bpy)
    structs = [sc.render, sc.render.image_settings, sc.view_settings, sc.cycles]
    full_before = [snapshot_struct(s) for s in structs]
    job = _job(bpy, sc, tmp_path)
    while job.step_name != STEPS[STEPS.index(after) + 1]:
        job.step(blocking=(after != "calibrate"))
        if after == "calibrate" and job.step_name == "calibrate":
            job.step(blocking=False)  # the worker thread is running
            assert job.state == "waiting"
            break
    assert _state(bpy) != before  # the job did change the scene
    job.cancel()
    assert job.state == "cancelled" and not job.step(blocking=False)
    assert _state(bpy) == before
    assert [snapshot_struct(s) for s in structs] == full_before


def test_a_render_cancelled_by_blender_cancels_the_job(focalgrid_addon, tmp_path):
    """Esc in Blender's render job fires render_cancel: the job cancels and puts
    the scene back."""
    import bpy

    sc = _scene_with_rig(bpy, tmp_path)
    before = _state(bpy)
    job = _job(bpy, sc, tmp_path)
    job.step()  # prepare

    def cancelled_render_job():
        """The render job starts, and Esc cancels it before it completes."""
        for fn in list(bpy.app.handlers.render_cancel):
            fn(sc, None)

    job._start_render_job = cancelled_render_job
    job.step(blocking=False)
    assert job.state == "waiting"
    assert not job.step(blocking=False)
    assert job.state == "cancelled"
    assert _state(bpy) == before
    assert job._on_cancel not in bpy.app.handlers.render_cancel


class _WindowManager:
    """Records what the operator does with the window manager."""

    def __init__(self):
        self.progress = []
        self.calls = []

    def progress_update(self, v):
        self.progress.append(v)

    def progress_end(self):
        self.calls.append("progress_end")

    def event_timer_remove(self, timer):
        self.calls.append("timer_removed")


class _Workspace:
    def __init__(self):
        self.status = []

    def status_text_set(self, text):
        self.status.append(text)


def _modal_operator(bpy, job):
    """The operator's modal() bound to a stand-in for its instance (an operator
    instance exists only while Blender runs it)."""
    from focalgrid.addon.operators import FOCALGRID_OT_render_verify as Op

    reports = []
    op = SimpleNamespace(job=job, timer=object())
    op.report = lambda kind, msg: reports.append((set(kind), msg))
    for name in ("_end", "_failed", "_finished"):
        setattr(op, name, getattr(Op, name).__get__(op))
    ctx = SimpleNamespace(
        scene=bpy.context.scene, window_manager=_WindowManager(), workspace=_Workspace()
    )
    return (lambda event: Op.modal(op, ctx, SimpleNamespace(type=event))), ctx, reports


def test_operator_modal_timer_to_finish(focalgrid_addon, tmp_path):
    import bpy

    sc = _scene_with_rig(bpy, tmp_path)
    modal, ctx, reports = _modal_operator(bpy, _job(bpy, sc, tmp_path))
    assert modal("MOUSEMOVE") == {"PASS_THROUGH"}  # the UI keeps its events
    out = None
    for _ in range(1200):
        out = modal("TIMER")
        if out != {"PASS_THROUGH"}:
            break
        time.sleep(0.05)  # the timer's interval: the worker thread calibrates
    assert out == {"FINISHED"}
    wm = ctx.window_manager
    assert wm.progress == sorted(wm.progress) and len(set(wm.progress)) >= 3
    assert wm.calls == ["timer_removed", "progress_end"]
    assert any("Esc to cancel" in (t or "") for t in ctx.workspace.status)
    assert ctx.workspace.status[-1] is None  # the status bar is cleared
    assert sc.focalgrid.has_result and reports[-1][1].startswith("focalgrid: f =")


def test_operator_modal_esc_cancels_and_restores(focalgrid_addon, tmp_path):
    import bpy

    sc = _scene_with_rig(bpy, tmp_path)
    before = _state(bpy)
    modal, ctx, reports = _modal_operator(bpy, _job(bpy, sc, tmp_path))
    assert modal("TIMER") == {"PASS_THROUGH"}  # prepared
    assert _state(bpy) != before
    assert modal("ESC") == {"CANCELLED"}
    assert _state(bpy) == before
    assert ctx.window_manager.calls == ["timer_removed", "progress_end"]
    assert "cancelled" in reports[-1][1] and not sc.focalgrid.has_result


def test_invoke_without_a_window_runs_blocking(focalgrid_addon, tmp_path):
    """Under the bpy module (background) INVOKE_DEFAULT has no window to be modal
    in: it runs the job to the end, as execute does."""
    import bpy

    sc = _scene_with_rig(bpy, tmp_path)
    assert bpy.ops.focalgrid.render_verify("INVOKE_DEFAULT") == {"FINISHED"}
    assert sc.focalgrid.has_result


def test_operator_modal_failure_ends_the_timer_and_reports(focalgrid_addon, tmp_path):
    import bpy

    sc = _scene_with_rig(bpy, tmp_path)
    job = _job(bpy, sc, tmp_path)

    def broken(blocking):
        raise RuntimeError("disk full")

    job._prepare = broken
    modal, ctx, reports = _modal_operator(bpy, job)
    assert modal("TIMER") == {"CANCELLED"}
    assert ctx.window_manager.calls == ["timer_removed", "progress_end"]
    assert reports[-1] == ({"ERROR"}, "RuntimeError: disk full")
    assert job.state == "failed" and not sc.focalgrid.has_result


def test_a_lens_job_renders_wide_and_puts_the_camera_back(focalgrid_addon, tmp_path):
    """Through a lens: the render step sees the wide pinhole camera and frame,
    the camera and frame are the scene's again right after the render; a cancel
    after prepare puts them back exactly too."""
    import bpy

    from focalgrid.addon.verify_job import snapshot_struct

    sc = _scene_with_rig(bpy, tmp_path)
    size = (480, 270)  # the plumb line needs a few more pixels than SIZE
    sc.render.resolution_x, sc.render.resolution_y = size
    bpy.ops.focalgrid.generate_rig()
    sc.camera.data.dof.use_dof = False
    p = sc.focalgrid
    p.use_distortion, p.k1, p.k2 = True, -0.2, 0.05
    cam_before = snapshot_struct(sc.camera.data)
    frame = (sc.render.resolution_x, sc.render.resolution_y)
    job = _job(bpy, sc, tmp_path)
    job.step(blocking=False)  # prepare
    wide = job.result["lens_distortion"]["source"]["resolution"]
    assert (sc.render.resolution_x, sc.render.resolution_y) == tuple(wide)
    assert wide[0] > 2 * size[0] and sc.camera.data.sensor_fit == "HORIZONTAL"
    job.cancel()
    assert snapshot_struct(sc.camera.data) == cam_before
    assert (sc.render.resolution_x, sc.render.resolution_y) == frame

    job = _job(bpy, sc, tmp_path)
    while job.step(blocking=False):
        if job.step_name == "calibrate":
            assert snapshot_struct(sc.camera.data) == cam_before
            assert (sc.render.resolution_x, sc.render.resolution_y) == frame
    r = job.result
    assert job.state == "done" and r["lens_distortion"]["k1_estimated"] < 0
    import cv2

    assert cv2.imread(r["render"]).shape[:2] == size[::-1]
