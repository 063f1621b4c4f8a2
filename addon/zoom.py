"""*Keyframe Lens*: a zoom lens drives the scene camera, from a per-frame CSV or
from a video directly.

- A ``--per-frame`` table (``focalgrid calibrate VIDEO --per-frame OUT.csv``,
  header ``frame,time_s,focal_length_px,std_px,lo_px,hi_px,n_lines``): each row's f.
- A video (.mp4, .mov, .avi, ...) or a numbered image sequence (one of its frames,
  e.g. ``frame_0001.png``, or a pattern ``frame_%04d.png`` / ``frame_*.png``): each
  frame calibrated here, as ``focalgrid calibrate VIDEO --per-frame`` does
  (:func:`~..calib.video.calibrate_frames`; principal point at the frame centre or
  a camera file's; the lens distortion as chosen). Blocking in scripts and in
  background mode; from the UI a worker thread calibrates while a timer shows the
  progress (Esc cancels, the scene unchanged).

Each f in pixels is converted to mm with the camera's sensor width, height and fit
(:func:`~..calib.camera.lens_mm_from_focal_px`, the one place this conversion
lives): a table's with the scene's render resolution, a video's with its own frame
size (the render must have the video's aspect). A frame without the pattern gets no
key (the report names it). Frame k (from 0) is keyed at scene frame
``frame_start + k + frame_offset``.

Everything is read, calibrated and converted before the scene changes, so bad
input only reports an ERROR.
"""

from __future__ import annotations

import re
import threading
from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..calib.core import FocalgridError, InputError
from . import ids

#: Image endings taken as the frames of a numbered sequence.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".bmp")
#: Frames named in the "frames ... not keyed" report (the rest counted).
LOST_LISTED = 10


def lens_keys(
    scene: bpy.types.Scene,
    camera: bpy.types.Object,
    rows: list[tuple[int, float | None]],
    frame_offset: int = 0,
    *,
    frame_size: tuple[int, int] | None = None,
) -> list[tuple[int, float]]:
    """(scene frame, lens mm) for each row with a focal length.

    Args:
        scene (bpy.types.Scene): its render settings and ``frame_start``.
        camera (bpy.types.Object): the camera whose sensor the lens is for.
        rows (list[tuple[int, float | None]]): (frame from 0, f px or None).
        frame_offset (int): added to every scene frame. Defaults to 0.
        frame_size (tuple[int, int] | None): (W, H) of the frames f was measured
            in; None: the render's resolution. Defaults to None.

    Raises:
        InputError: non-square pixels (f in pixels is then two numbers), frames
            of another aspect than the render's, or no row with a focal length.
    """
    from ..calib.camera import SensorFit, lens_mm_from_focal_px

    r = scene.render
    if abs(r.pixel_aspect_x - r.pixel_aspect_y) > 1e-9:
        raise InputError(
            f"the render's pixel aspect is {r.pixel_aspect_x:g}:{r.pixel_aspect_y:g};"
            " a per-frame f in pixels needs square pixels"
        )
    size, percentage = (r.resolution_x, r.resolution_y), r.resolution_percentage
    if frame_size is not None:
        _check_aspect(frame_size, size)
        size, percentage = frame_size, 100
    data = camera.data
    keys = [
        (
            scene.frame_start + frame + frame_offset,
            lens_mm_from_focal_px(
                f,
                data.sensor_width,
                size[0],
                size[1],
                sensor_height_mm=data.sensor_height,
                sensor_fit=SensorFit(data.sensor_fit),
                resolution_percentage=percentage,
            ),
        )
        for frame, f in rows
        if f is not None
    ]
    if not keys:
        raise InputError("the table has no frame with a focal length")
    return keys


def _check_aspect(frame_size: tuple[int, int], render: tuple[int, int]) -> None:
    """The frames and the render show the same field: one aspect, to a pixel."""
    (w, h), (rw, rh) = frame_size, render
    if abs(w * rh / h - rw) > 1.0:
        raise InputError(
            f"the frames are {w}x{h} px and the render {rw}x{rh}: set the render "
            "resolution to the frames' aspect first"
        )


# --------------------------------------------------------------- frames in
def sequence_paths(path: Path) -> list[Path]:
    """The frames of a numbered image sequence, in order: those matching a pattern
    (``frame_%04d.png``, ``frame_*.png``), or the files numbered like ``path``
    (same folder, same text before and after the digits).

    Raises:
        InputError: nothing matches, or ``path`` is not one of two or more
            numbered images.
    """
    name = path.name
    pattern = re.sub(r"%0?\d*d", "*", name)
    if pattern != name or any(c in name for c in "*?["):
        hits = sorted(p for p in path.parent.glob(pattern) if p.is_file())
        if not hits:
            raise InputError(f"no file matches {name!r} in {path.parent}")
        return hits
    m = re.fullmatch(r"(.*?)(\d+)", path.stem)
    if path.suffix.lower() not in IMAGE_SUFFIXES or m is None:
        raise InputError(
            f"{name}: choose a per-frame CSV, a video or one frame of a numbered "
            "image sequence (frame_0001.png)"
        )
    same = re.compile(re.escape(m.group(1)) + r"(\d+)" + re.escape(path.suffix))
    numbered = [(same.fullmatch(p.name), p) for p in path.parent.iterdir()]
    hits = sorted((int(n.group(1)), p) for n, p in numbered if n and p.is_file())
    if len(hits) < 2:
        raise InputError(f"{name} is one image, not a numbered image sequence")
    return [p for _, p in hits]


def open_frames(path: Path) -> tuple[object, int | None, tuple[int, int]]:
    """A video's or an image sequence's frames for
    :func:`~..calib.video.calibrate_frames`: (frames, count or None, (W, H)).

    Raises:
        InputError: an unreadable video or first image.
    """
    import cv2

    from ..calib.video import is_video, read_video, video_frame_count

    if is_video(path):
        if not path.is_file():
            raise InputError(f"no such video: {path}")
        cap = cv2.VideoCapture(str(path))
        try:
            ok = cap.isOpened()
            w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        finally:
            cap.release()
        if not ok or w <= 0 or h <= 0:
            raise InputError(f"cannot read the video {path} (OpenCV VideoCapture)")
        return read_video(path), video_frame_count(path), (w, h)
    paths = sequence_paths(path)
    first = cv2.imread(str(paths[0]), cv2.IMREAD_UNCHANGED)
    if first is None:
        raise InputError(f"cannot read an image from {paths[0]}")
    frames = ((k, None, str(p)) for k, p in enumerate(paths))
    return frames, len(paths), (int(first.shape[1]), int(first.shape[0]))


class _Cancelled(Exception):
    """Raised inside the frame loop when the job is cancelled."""


class FrameJob:
    """Every frame calibrated (:func:`~..calib.video.calibrate_frames`), blocking
    (:meth:`run`) or in a worker thread (:meth:`start`), with a count of the
    frames done and a cancel. It touches no Blender data.

    Args:
        path (Path): a video or one frame (or the pattern) of an image sequence.
        setup (PhotoSetup): the lens distortion and principal point.
        alpha_deg (float): the angle between the pattern's families (degrees).
        stream (bool): track the strokes from frame to frame (``--stream``).

    Raises:
        InputError: unreadable frames or camera file, or a camera file for
            another frame size.
    """

    def __init__(self, path: Path, setup, alpha_deg: float, *, stream: bool = True):
        from ..calib import CalibrationOptions, DetectionOptions
        from ..calib.photo import photo_options

        self.frames, self.total, self.size = open_frames(path)
        base = CalibrationOptions(
            angle_deg=float(alpha_deg), detection=DetectionOptions(target="grid")
        )
        self.options = photo_options(setup, base, image_size=self.size)
        self.stream = stream
        self.done, self.lost = 0, 0
        self.results: list | None = None
        self.error: BaseException | None = None
        self._cancel = False
        self._thread: threading.Thread | None = None

    def _progress(self, done: int, res) -> None:
        if self._cancel:
            raise _Cancelled
        self.done = done
        self.lost += res.calibration is None

    def run(self, progress=None) -> list:
        """Calibrate every frame here; ``progress(fraction)`` after each.

        Raises:
            InputError: the video has no frames.
        """
        from ..calib.video import calibrate_frames

        def tick(done: int, res) -> None:
            self._progress(done, res)
            if progress is not None:
                progress(done / self.total if self.total else 0.0)

        self.results = calibrate_frames(
            self.frames, self.options, progress=tick, stream=self.stream
        )
        if not self.results:
            raise InputError("the video has no frames")
        return self.results

    def _run_caught(self) -> None:
        try:
            self.run()
        except _Cancelled:
            pass
        except BaseException as exc:  # handed to the main thread
            self.error = exc

    def start(self) -> None:
        """Calibrate in a worker thread (poll :attr:`running`)."""
        self._thread = threading.Thread(target=self._run_caught, daemon=True)
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def cancel(self) -> None:
        """Stop after the frame being calibrated (waits for it)."""
        self._cancel = True
        if self._thread is not None:
            self._thread.join()

    def rows(self) -> list[tuple[int, float | None]]:
        """(frame, f px or None) per frame, as a ``--per-frame`` table's."""
        return [
            (r.frame, None if r.calibration is None else r.calibration.focal_length_px)
            for r in self.results
        ]

    def status(self) -> str:
        total = self.total or "?"
        return f"frame {self.done}/{total}, {self.lost} without the pattern"


class _StatusBar:
    """The modal form's timer, progress bar and status text, until closed."""

    def __init__(self, context, step: float):
        self.wm, self.workspace = context.window_manager, context.workspace
        self.timer = self.wm.event_timer_add(step, window=context.window)
        self.wm.progress_begin(0.0, 1.0)

    def show(self, fraction: float, text: str) -> None:
        self.wm.progress_update(fraction)
        self.workspace.status_text_set(text)

    def close(self) -> None:
        self.wm.event_timer_remove(self.timer)
        self.wm.progress_end()
        self.workspace.status_text_set(None)


_IMAGE_GLOB = ";".join(f"*{s}" for s in IMAGE_SUFFIXES)


class FOCALGRID_OT_keyframe_lens(bpy.types.Operator):
    """Keyframe the scene camera's lens from a per-frame CSV (focalgrid calibrate
    VIDEO --per-frame OUT.csv), or from a video or numbered image sequence
    calibrated frame by frame; frames without the pattern get no key"""

    bl_idname = ids.OP_KEYFRAME_LENS
    bl_label = "Keyframe Lens from CSV or Video"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    #: seconds between two looks at the worker thread (modal form)
    TIMER_STEP = 0.2

    filepath: StringProperty(
        name="File",
        description=(
            "A per-frame CSV, a video (.mp4, .mov, .avi, ...), or one frame of a "
            "numbered image sequence (frame_0001.png; or frame_%04d.png)"
        ),
        subtype="FILE_PATH",
    )
    filter_glob: StringProperty(
        default="*.csv;*.mp4;*.mov;*.avi;*.mkv;*.m4v;*.webm;" + _IMAGE_GLOB,
        options={"HIDDEN"},
    )
    frame_offset: IntProperty(
        name="Frame Offset",
        description="Frame k (from 0) is keyed at scene frame start + k + this offset",
        default=0,
    )
    lens_distortion: EnumProperty(
        name="Lens Distortion",
        description="A video's or sequence's lens distortion (a CSV has its f)",
        items=[
            (
                "ESTIMATE",
                "Estimate k1",
                "Estimate radial distortion per frame from the strokes' straightness "
                "(a frame whose lines do not determine it is a pinhole), as "
                "focalgrid calibrate does by default",
            ),
            (
                "CAMERA_FILE",
                "Camera File",
                "A previous calibration (below): its principal point and distortion",
            ),
            (
                "NONE",
                "None (pinhole)",
                "Treat the camera as a pinhole (the strokes are then tracked from "
                "frame to frame, faster)",
            ),
        ],
        default="ESTIMATE",
    )
    camera_file: StringProperty(
        name="Camera File",
        description="OpenCV YAML/XML/JSON camera file for the video's frame size",
        subtype="FILE_PATH",
        default="",
    )
    stream: BoolProperty(
        name="Track Strokes",
        description=(
            "Start each frame from the previous frame's strokes (focalgrid "
            "calibrate --stream; pinhole only)"
        ),
        default=True,
    )

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def _setup(self):
        from ..calib.camera import DistortionModel
        from ..calib.photo import DistortionSetup, PhotoSetup

        if self.lens_distortion == "NONE":
            return PhotoSetup()
        if self.lens_distortion == "CAMERA_FILE":
            return PhotoSetup(
                DistortionSetup.CAMERA_FILE,
                camera_file=bpy.path.abspath(self.camera_file),
            )
        return PhotoSetup(
            DistortionSetup.ESTIMATED,
            model=DistortionModel.K1,
            distortion_required=False,
        )

    def _error(self, message: str):
        self.report({"ERROR"}, message)
        return {"CANCELLED"}

    def execute(self, context):
        scene = context.scene
        if not self.filepath:
            return self._error("choose a per-frame CSV or a video")
        cam = scene.camera
        if cam is None or cam.type != "CAMERA" or cam.data.type != "PERSP":
            return self._error("the scene needs a perspective camera")
        path = Path(bpy.path.abspath(self.filepath))
        try:
            if path.suffix.lower() == ".csv":
                return self._keyframe_table(scene, cam, path)
            job = FrameJob(
                path, self._setup(), scene.focalgrid.alpha_deg, stream=self.stream
            )
        except FocalgridError as exc:
            return self._error(str(exc))
        if context.window is None or bpy.app.background:
            return self._run_blocking(context, job)
        return self._start_modal(context, job)

    def _keyframe_table(self, scene, cam, path: Path):
        from ..calib.video import read_per_frame_csv

        rows = read_per_frame_csv(path)
        keys = lens_keys(scene, cam, rows, self.frame_offset)
        return self._apply(cam, keys, [f for f, v in rows if v is None])

    def _run_blocking(self, context, job: FrameJob):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            job.run(progress=wm.progress_update)
        except FocalgridError as exc:
            return self._error(str(exc))
        finally:
            wm.progress_end()
        return self._finish(context, job)

    def _finish(self, context, job: FrameJob):
        """The calibrated frames as keys (the scene changes only here)."""
        rows = job.rows()
        if all(f is None for _, f in rows):
            return self._error(
                f"the pattern was found in none of the {len(rows)} frames"
            )
        scene = context.scene
        try:
            keys = lens_keys(
                scene, scene.camera, rows, self.frame_offset, frame_size=job.size
            )
        except InputError as exc:
            return self._error(str(exc))
        return self._apply(scene.camera, keys, [f for f, v in rows if v is None])

    def _start_modal(self, context, job: FrameJob):
        self.job = job
        job.start()
        self.bar = _StatusBar(context, self.TIMER_STEP)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job, bar = self.job, self.bar
        if event.type == "ESC":
            job.cancel()
            bar.close()
            self.report({"WARNING"}, f"focalgrid: cancelled at {job.status()}")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if job.running:
            fraction = job.done / job.total if job.total else 0.0
            bar.show(fraction, f"focalgrid: calibrating {job.status()}, Esc to cancel")
            return {"PASS_THROUGH"}
        bar.close()
        if job.error is not None:
            exc = job.error
            if isinstance(exc, FocalgridError):
                return self._error(str(exc))
            return self._error(f"{type(exc).__name__}: {exc}")
        return self._finish(context, job)

    def _apply(self, cam, keys: list[tuple[int, float]], lost: list[int]):
        data = cam.data
        data.lens_unit = "MILLIMETERS"
        for frame, lens in keys:
            data.lens = lens
            data.keyframe_insert("lens", frame=frame)
        lo, hi = min(k[1] for k in keys), max(k[1] for k in keys)
        note = ""
        if lost:
            listed = ", ".join(str(f) for f in lost[:LOST_LISTED])
            more = (
                f" and {len(lost) - LOST_LISTED} more"
                if len(lost) > LOST_LISTED
                else ""
            )
            note = (
                f"; {len(lost)} frame(s) without the pattern, not keyed: {listed}{more}"
            )
        self.report(
            {"INFO"},
            f"focalgrid: {len(keys)} lens keys on {cam.name!r} ({lo:.2f}-{hi:.2f} mm, "
            f"scene frames {keys[0][0]}-{keys[-1][0]})" + note,
        )
        return {"FINISHED"}


CLASSES = (FOCALGRID_OT_keyframe_lens,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
