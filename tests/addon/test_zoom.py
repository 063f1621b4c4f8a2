"""*Keyframe Lens from CSV or Video* (addon/zoom.py) under the bpy module: a
per-frame table of a 35 -> 50 mm zoom becomes keyframes on the scene camera's lens
with those values; so does a (synthetic, lossless) video or numbered image sequence
of that zoom, calibrated frame by frame as ``focalgrid calibrate VIDEO --per-frame``
does (the same f's, keys within their intervals' reach of the truth), blocking and
in the modal form; frames without the pattern get no key and are named; bad input
changes nothing."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.calib.video import CSV_HEADER, read_per_frame_csv

pytestmark = pytest.mark.blender

#: 35 -> 50 mm over 8 frames; frames 3 and 6 lost.
LENSES = [35 + 15 * k / 7 for k in range(8)]
LOST = {3, 6}


def _table(tmp_path, scene_fx_per_mm: float):
    rows = [CSV_HEADER]
    for k, lens in enumerate(LENSES):
        if k in LOST:
            rows.append(f"{k},{k / 24:.6f},,,,,")
        else:
            f = lens * scene_fx_per_mm
            rows.append(f"{k},{k / 24:.6f},{f:.6f},1.0,{f - 2:.6f},{f + 2:.6f},30")
    path = tmp_path / "zoom.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _lens_fcurve(cam_data):
    from bpy_extras import anim_utils

    ad = cam_data.animation_data
    if ad is None or ad.action is None:
        return None
    bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    return None if bag is None else bag.fcurves.find("lens")


def _setup(sensor_fit="AUTO", size=(1920, 1080)):
    import bpy

    sc = bpy.context.scene
    cam = sc.camera
    cam.data.sensor_fit = sensor_fit
    cam.data.sensor_width = 36.0
    cam.data.sensor_height = 24.0
    sc.render.resolution_x, sc.render.resolution_y = size
    sc.render.resolution_percentage = 100
    sc.frame_start = 1
    return sc, cam


@pytest.mark.parametrize(
    ("fit", "size"),
    [("AUTO", (1920, 1080)), ("VERTICAL", (1920, 1080)), ("AUTO", (1080, 1920))],
    ids=["auto-land", "vertical", "auto-portrait"],
)
def test_zoom_ramp_becomes_lens_keys(focalgrid_addon, tmp_path, fit, size):
    import bpy

    from focalgrid.addon.scene import scene_intrinsics

    sc, cam = _setup(fit, size)
    cam.data.lens = 1.0
    fx_per_mm = scene_intrinsics(sc).fx  # pixels per mm of lens on this camera
    cam.data.lens = 50.0
    path = _table(tmp_path, fx_per_mm)
    assert bpy.ops.focalgrid.keyframe_lens(filepath=str(path), frame_offset=10) == {
        "FINISHED"
    }
    fc = _lens_fcurve(cam.data)
    assert fc is not None
    keys = {round(p.co.x): p.co.y for p in fc.keyframe_points}
    expect = {1 + 10 + k: lens for k, lens in enumerate(LENSES) if k not in LOST}
    assert sorted(keys) == sorted(expect)
    for frame, lens in expect.items():
        assert keys[frame] == pytest.approx(lens, rel=1e-6)
        sc.frame_set(frame)
        assert cam.data.lens == pytest.approx(lens, rel=1e-6)
        assert scene_intrinsics(sc).fx == pytest.approx(lens * fx_per_mm, rel=1e-6)


@pytest.mark.parametrize(
    "text",
    [
        "frame,f\n0,1000\n",  # wrong header
        CSV_HEADER + "\n0,0.0,1000.0,1,998,1002\n",  # six fields
        CSV_HEADER + "\nx,0.0,1000.0,1,998,1002,30\n",  # frame not an integer
        CSV_HEADER + "\n0,0.0,-5,1,998,1002,30\n",  # not positive
        CSV_HEADER + "\n0,0.0,abc,1,998,1002,30\n",  # not a number
        CSV_HEADER + "\n0,0.0,,,,,\n",  # no frame with f
        "",  # empty
    ],
    ids=["header", "fields", "frame", "negative", "nan", "all-lost", "empty"],
)
def test_bad_table_changes_nothing(focalgrid_addon, tmp_path, text):
    import bpy

    _sc, cam = _setup()
    cam.data.lens = 42.0
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RuntimeError, match="Error"):
        bpy.ops.focalgrid.keyframe_lens(filepath=str(path))
    assert cam.data.animation_data is None or _lens_fcurve(cam.data) is None
    assert cam.data.lens == 42.0


def test_missing_file_changes_nothing(focalgrid_addon, tmp_path):
    import bpy

    _sc, cam = _setup()
    with pytest.raises(RuntimeError, match="no such per-frame table"):
        bpy.ops.focalgrid.keyframe_lens(filepath=str(tmp_path / "none.csv"))
    assert cam.data.animation_data is None


def test_read_per_frame_csv_round_trip(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(CSV_HEADER + "\n0,0.0,1000.5,1,998,1002,30\n1,0.04,,,,,\n")
    assert read_per_frame_csv(path) == [(0, 1000.5), (1, None)]
    path.write_text(CSV_HEADER + "\n0,0,1,1,1,1,1\n0,0,1,1,1,1,1\n")
    with pytest.raises(InputError, match="repeats"):
        read_per_frame_csv(path)


# --- from a video or an image sequence ------------------------------------------
#: the frames: 480x270 (the render's 1920x1080 aspect), sensor 36 mm
VIDEO_SIZE = (480, 270)


def _zoom_frames():
    """The zoom's frames (BGR uint8), a pinhole whose f follows LENSES; LOST
    frames show the plate's border only (no strokes)."""
    from focalgrid.calib.camera.model import Camera
    from focalgrid.calib.pattern.design import DesignParams, design_pattern
    from focalgrid.calib.synth import synthetic as sy

    w, h = VIDEO_SIZE
    design = design_pattern(
        DesignParams(camera=Camera(35 / 36 * w, w, h), stroke_width_px=3.0)
    )
    frames = []
    for k, lens in enumerate(LENSES):
        cam = Camera(lens / 36 * w, w, h)
        img = sy.render_design(
            design, camera=cam, noise=0.01, blur_px=0.5, rng=np.random.default_rng(k)
        ).image
        if k in LOST:
            img = np.full_like(img, int(img.mean()))
        frames.append(np.repeat(img[..., None], 3, axis=2))
    return frames


@pytest.fixture(scope="module")
def zoom_inputs(tmp_path_factory):
    """The zoom as a lossless video (FFV1 in AVI) and as a PNG sequence."""
    import cv2

    folder = tmp_path_factory.mktemp("zoom")
    frames = _zoom_frames()
    video = folder / "zoom.avi"
    writer = cv2.VideoWriter(
        str(video), cv2.VideoWriter_fourcc(*"FFV1"), 24, VIDEO_SIZE
    )
    assert writer.isOpened()
    for img in frames:
        writer.write(img)
    writer.release()
    seq = folder / "seq"
    seq.mkdir()
    for k, img in enumerate(frames):
        cv2.imwrite(str(seq / f"frame_{k + 1:04d}.png"), img)
    (seq / "notes.png").write_bytes(b"not numbered: not a frame")
    return {"video": video, "sequence": seq / "frame_0003.png"}


def _lens_keys(cam_data) -> dict[int, float]:
    fc = _lens_fcurve(cam_data)
    return {} if fc is None else {round(p.co.x): p.co.y for p in fc.keyframe_points}


def _cli_table(tmp_path, video, *extra) -> list:
    """``focalgrid calibrate VIDEO --per-frame`` (the command line's defaults)."""
    from focalgrid.cli import main

    out = tmp_path / "cli.csv"
    assert main(["calibrate", str(video), "--per-frame", str(out), *extra]) == 0
    return read_per_frame_csv(out)


@pytest.mark.parametrize(
    ("kind", "distortion"),
    [("video", "ESTIMATE"), ("sequence", "NONE")],
    ids=["video-estimate-k1", "sequence-pinhole"],
)
def test_video_becomes_lens_keys_as_the_command_line_measures(
    focalgrid_addon, zoom_inputs, tmp_path, capfd, kind, distortion
):
    import bpy

    from focalgrid.calib.video import calibrate_frames, read_video

    _sc, cam = _setup()
    cam.data.lens = 50.0
    assert bpy.ops.focalgrid.keyframe_lens(
        filepath=str(zoom_inputs[kind]), frame_offset=10, lens_distortion=distortion
    ) == {"FINISHED"}
    keys = _lens_keys(cam.data)
    expect = [k for k in range(len(LENSES)) if k not in LOST]
    assert sorted(keys) == [1 + 10 + k for k in expect]
    # the same f's as the command line: its --per-frame table, keyed from the CSV
    # (a pinhole is tracked from frame to frame: --stream, the operator's default)
    extra = [] if distortion == "ESTIMATE" else ["--no-estimate-distortion", "--stream"]
    video = zoom_inputs["video"]  # the same frames
    table = _cli_table(tmp_path, video, *extra)
    assert [f for f, v in table if v is None] == sorted(LOST)
    mm_per_px = 36.0 / VIDEO_SIZE[0]
    for frame, f in table:
        if f is not None:
            assert keys[1 + 10 + frame] == pytest.approx(f * mm_per_px, rel=1e-6)
    # and the truth, within four of each frame's sigma (one in ~10^4 per frame)
    from focalgrid.calib import CalibrationOptions

    res = calibrate_frames(read_video(video), CalibrationOptions())
    for r in res:
        if r.calibration is not None:
            err = r.calibration.focal_length_px * mm_per_px - LENSES[r.frame]
            assert abs(err) < 4 * r.calibration.std_px * mm_per_px, (r.frame, err)
    # the frames without the pattern are named in the report
    out = capfd.readouterr()
    assert "2 frame(s) without the pattern, not keyed: 3, 6" in out.out + out.err


def _unchanged(cam) -> bool:
    return cam.data.animation_data is None and cam.data.lens == 42.0


def _bad_input(tmp_path, zoom_inputs, case: str) -> tuple[str, dict]:
    """(file, operator settings) of one bad input."""
    import shutil

    if case == "missing":
        return str(tmp_path / "none.mp4"), {}
    if case == "garbage":
        (tmp_path / "garbage.mp4").write_bytes(b"not a video at all" * 100)
        return str(tmp_path / "garbage.mp4"), {}
    seq = zoom_inputs["sequence"]
    if case == "unnumbered":
        return str(seq.parent / "notes.png"), {}
    if case == "one-image":
        shutil.copy(seq, tmp_path / "frame_0001.png")
        return str(tmp_path / "frame_0001.png"), {}
    if case == "no-match":
        return str(seq.parent / "frame_%04d.jpg"), {}
    if case == "blank":
        import cv2

        path = tmp_path / "blank.avi"
        writer = cv2.VideoWriter(
            str(path), cv2.VideoWriter_fourcc(*"FFV1"), 24, VIDEO_SIZE
        )
        for _ in range(3):
            writer.write(np.full((*VIDEO_SIZE[::-1], 3), 128, np.uint8))
        writer.release()
        return str(path), {}
    if case == "camera-file":
        from focalgrid.calib.camera.camerafile import CameraModel
        from focalgrid.calib.camera.writers import format_camera

        path = tmp_path / "other.yml"
        K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
        path.write_text(format_camera(CameraModel(K, None, (640, 480)), "opencv"))
        return str(zoom_inputs["video"]), {
            "lens_distortion": "CAMERA_FILE",
            "camera_file": str(path),
        }
    raise AssertionError(case)


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing", "no such video"),
        ("garbage", "cannot read the video"),
        ("unnumbered", "one frame of a numbered image sequence"),
        ("one-image", "is one image, not a numbered image sequence"),
        ("no-match", "no file matches"),
        ("blank", "the pattern was found in none of the 3 frames"),
        ("camera-file", "camera file is for 640x480"),
    ],
)
def test_bad_video_input_changes_nothing(
    focalgrid_addon, zoom_inputs, tmp_path, case, message
):
    import bpy

    _sc, cam = _setup()
    cam.data.lens = 42.0
    path, settings = _bad_input(tmp_path, zoom_inputs, case)
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.focalgrid.keyframe_lens(filepath=path, **settings)
    assert _unchanged(cam)


def test_video_of_another_aspect_than_the_render_changes_nothing(
    focalgrid_addon, zoom_inputs
):
    import bpy

    _sc, cam = _setup(size=(1080, 1920))
    cam.data.lens = 42.0
    with pytest.raises(RuntimeError, match="480x270 px and the render 1080x1920"):
        bpy.ops.focalgrid.keyframe_lens(filepath=str(zoom_inputs["video"]))
    assert _unchanged(cam)


# --- the modal form (a worker thread, a timer), with stand-ins for the window ----
class _WindowManager:
    def __init__(self):
        self.calls, self.progress = [], []

    def event_timer_add(self, step, window=None):
        self.calls.append("timer_added")
        return object()

    def event_timer_remove(self, timer):
        self.calls.append("timer_removed")

    def modal_handler_add(self, op):
        self.calls.append("modal_handler")

    def progress_begin(self, lo, hi):
        self.calls.append("progress_begin")

    def progress_update(self, value):
        self.progress.append(value)

    def progress_end(self):
        self.calls.append("progress_end")


def _modal_run(bpy, path, gate_frames):
    """The operator's modal form on a stand-in instance (an operator instance
    exists only while Blender runs it): its job started, each frame let through
    by ``gate_frames`` (a threading.Semaphore-like gate)."""
    from focalgrid.addon.zoom import FOCALGRID_OT_keyframe_lens as Op
    from focalgrid.addon.zoom import FrameJob
    from focalgrid.calib.photo import PhotoSetup

    reports = []
    op = SimpleNamespace(frame_offset=0, TIMER_STEP=Op.TIMER_STEP)
    op.report = lambda kind, msg: reports.append((set(kind), msg))
    for name in ("_error", "_finish", "_apply", "_start_modal"):
        setattr(op, name, getattr(Op, name).__get__(op))
    ctx = SimpleNamespace(
        scene=bpy.context.scene,
        window_manager=_WindowManager(),
        workspace=SimpleNamespace(status=[]),
        window=object(),
    )
    ctx.workspace.status_text_set = ctx.workspace.status.append
    job = FrameJob(path, PhotoSetup(), bpy.context.scene.focalgrid.alpha_deg)
    frames = job.frames

    def gated():
        for item in frames:
            gate_frames()
            yield item

    job.frames = gated()
    assert op._start_modal(ctx, job) == {"RUNNING_MODAL"}
    return (lambda event: Op.modal(op, ctx, SimpleNamespace(type=event))), ctx, reports


def _until_done(modal, seconds: float = 30.0) -> set:
    """Timer events (every 0.05 s) until the operator ends; what it returned."""
    out = {"PASS_THROUGH"}
    for _ in range(int(seconds / 0.05)):
        out = modal("TIMER")
        if out != {"PASS_THROUGH"}:
            break
        time.sleep(0.05)
    return out


def test_modal_progress_then_keys(focalgrid_addon, zoom_inputs):
    import threading

    import bpy

    _sc, cam = _setup()
    cam.data.lens = 42.0
    gate = threading.Event()
    modal, ctx, reports = _modal_run(bpy, zoom_inputs["video"], gate.wait)
    wm = ctx.window_manager
    assert wm.calls == ["timer_added", "progress_begin", "modal_handler"]
    assert wm.progress == []
    assert modal("MOUSEMOVE") == {"PASS_THROUGH"}  # the UI keeps its events
    assert modal("TIMER") == {"PASS_THROUGH"}  # waiting at the first frame
    assert ctx.workspace.status[-1].endswith(
        "frame 0/8, 0 without the pattern, Esc to cancel"
    )
    assert _unchanged(cam)  # nothing keyed while it runs
    gate.set()
    assert _until_done(modal) == {"FINISHED"}
    assert wm.calls[-2:] == ["timer_removed", "progress_end"]
    assert wm.progress == sorted(wm.progress) and wm.progress[0] == 0.0
    assert ctx.workspace.status[-1] is None  # the status bar cleared
    assert sorted(_lens_keys(cam.data)) == [1 + k for k in range(8) if k not in LOST]
    assert reports[-1][0] == {"INFO"} and "not keyed: 3, 6" in reports[-1][1]


def test_modal_esc_cancels_and_changes_nothing(focalgrid_addon, zoom_inputs):
    import threading

    import bpy

    _sc, cam = _setup()
    cam.data.lens = 42.0
    passes = threading.Semaphore(2)  # two frames, then the worker waits
    modal, ctx, reports = _modal_run(bpy, zoom_inputs["video"], passes.acquire)
    threading.Timer(0.5, lambda: [passes.release() for _ in range(8)]).start()
    assert modal("ESC") == {"CANCELLED"}  # waits for the frame in hand, then stops
    assert ctx.window_manager.calls[-2:] == ["timer_removed", "progress_end"]
    assert reports[-1][0] == {"WARNING"} and "cancelled at frame" in reports[-1][1]
    assert _unchanged(cam)


def test_modal_failure_in_the_worker_is_an_error(focalgrid_addon, zoom_inputs):
    import bpy

    def broken():
        raise InputError("the disk went away")

    _sc, cam = _setup()
    cam.data.lens = 42.0
    modal, ctx, reports = _modal_run(bpy, zoom_inputs["video"], broken)
    assert _until_done(modal) == {"CANCELLED"}
    assert reports[-1] == ({"ERROR"}, "the disk went away")
    assert ctx.window_manager.calls[-2:] == ["timer_removed", "progress_end"]
    assert _unchanged(cam)
