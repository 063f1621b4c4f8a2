"""Frames of a video (or a numbered image sequence) calibrated one by one, the
per-frame table, and the frames fused into one f (:mod:`.multiview`).

A frame without the pattern (or where f is not observable) is reported as lost,
with its reason, not guessed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core import InputError, NotObservableError, PatternNotFoundError

__all__ = [
    "CSV_HEADER",
    "VIDEO_SUFFIXES",
    "FrameResult",
    "calibrate_frames",
    "is_video",
    "per_frame_csv",
    "read_per_frame_csv",
    "read_video",
    "streamable",
]

#: File name endings read with OpenCV's VideoCapture.
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm")
#: A per-frame table is read only up to this size (an hour at 60 frames a second
#: is about 15 MB).
MAX_TABLE_BYTES = 256 << 20
#: The ``--per-frame`` table's header.
CSV_HEADER = "frame,time_s,focal_length_px,std_px,lo_px,hi_px,n_lines"


def is_video(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a video file (by its ending)."""
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


def video_frame_count(path: str | os.PathLike) -> int | None:
    """The container's frame count (None if it does not say, or the file is not
    a video: :func:`read_video` says why)."""
    import cv2

    from .core import native_messages

    with native_messages():
        cap = cv2.VideoCapture(str(path))
        try:
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
        finally:
            cap.release()
    return n if n > 0 else None


def _open_video(path: str | os.PathLike):
    """An opened ``cv2.VideoCapture`` of ``path``, its frame size checked against
    the pixel limit (:func:`~.core.check_pixels`) before a frame is decoded.

    Raises:
        InputError: no such file, a folder, not a video OpenCV reads (with what
            the decoder said), or frames beyond the pixel limit.
    """
    import cv2

    from .core import check_pixels, is_file, native_messages, not_a_file

    p = Path(path)
    if not is_file(p):
        raise not_a_file(p, "video")
    with native_messages() as said:
        cap = cv2.VideoCapture(str(path))
        opened = cap.isOpened()
    if not opened:
        cap.release()
        why = f": {said.summary()}" if said.text.strip() else ""
        raise InputError(f"cannot read the video {path} (OpenCV VideoCapture{why})")
    w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    if w > 0 or h > 0:
        try:
            check_pixels(w, h, f"a frame of the video {path}")
        except InputError:
            cap.release()
            raise
    return cap


def read_video(
    path: str | os.PathLike,
) -> Iterator[tuple[int, float | None, np.ndarray]]:
    """The frames of a video: (index from 0, time in s or None, BGR image).

    The frame size the container states is checked against the pixel limit
    before any frame is decoded, and every decoded frame is checked too (a
    stream may change size); what the decoder prints is caught.

    Raises:
        InputError: OpenCV cannot open the file, or a frame is beyond the pixel
            limit.
    """
    import cv2

    from .core import check_pixels, native_messages

    cap = _open_video(path)
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    try:
        k = 0
        while True:
            with native_messages():
                ok, frame = cap.read()
            if not ok or frame is None:
                break
            check_pixels(frame.shape[1], frame.shape[0], f"frame {k} of {path}")
            t = k / fps if fps > 0 and math.isfinite(fps) else None
            yield k, t, frame
            k += 1
    finally:
        cap.release()


@dataclass(frozen=True)
class FrameResult:
    """One frame's calibration, or why there is none.

    Attributes:
        frame (int): index (from 0).
        time_s (float | None): its time (s), None if unknown.
        calibration (Calibration | None): the result, None if lost.
        error (str | None): why the frame was lost.
        label (str): the frame's name (file, or ``frame N``).
    """

    frame: int
    time_s: float | None
    calibration: object | None
    error: str | None = None
    label: str = ""

    def csv_row(self) -> str:
        """The frame's row of :data:`CSV_HEADER` (empty values when lost)."""
        t = "" if self.time_s is None else f"{self.time_s:.6f}"
        cal = self.calibration
        if cal is None:
            return f"{self.frame},{t},,,,,"
        lo, hi = cal.ci95_px
        n = int(sum(cal.n_lines))
        return (
            f"{self.frame},{t},{cal.focal_length_px:.6f},{cal.std_px:.6f},"
            f"{lo:.6f},{hi:.6f},{n}"
        )


def calibrate_frames(
    frames: Iterable[tuple[int, float | None, object]],
    options,
    *,
    progress: Callable[[int, FrameResult], None] | None = None,
    labels: Callable[[int], str] | None = None,
    stream: bool = False,
) -> list[FrameResult]:
    """Calibrate each frame with ``options``.

    With ``stream``, a frame after a calibrated one starts from every line that
    frame detected (:func:`.detection.prior_lines`: no Hough search; the lines are
    settled and refined as after one, so the answer is the single image's). A
    streamed frame that loses the pattern or one of the detected lines is
    calibrated again from scratch, as is every frame after a lost one; so a
    stream never keeps fewer lines than a full detection of the previous frame.
    Streaming applies to the stroke grid without lens distortion
    (:func:`streamable`); otherwise it is ignored.

    Args:
        frames (Iterable): (index, time s or None, image array or path).
        options (CalibrationOptions): the settings, as for one image.
        progress (callable | None): called after each frame with (count done,
            its result). Defaults to None.
        labels (callable | None): index -> name. Defaults to ``frame N``.
        stream (bool): track the strokes from the previous frame. Defaults to
            False.

    Returns:
        list[FrameResult]: one per frame, lost frames included.
    """
    from .pipeline import calibrate

    lost = (PatternNotFoundError, NotObservableError)
    stream = stream and streamable(options)
    out = []
    prev = None  # the last calibration, for the streaming mode
    for k, t, image in frames:
        label = labels(k) if labels else f"frame {k}"
        cal = None
        if stream and prev is not None:
            cal = _calibrate_streamed(image, options, prev)
        if cal is None:
            try:
                cal = calibrate(image, options)
            except lost as exc:
                res = FrameResult(k, t, None, str(exc), label)
        if cal is not None:
            res = FrameResult(k, t, cal, None, label)
        prev = cal
        out.append(res)
        if progress is not None:
            progress(len(out), res)
    return out


def streamable(options) -> bool:
    """Whether :func:`calibrate_frames` can stream with ``options``: the stroke
    grid, no board, and no lens distortion (the fitted segments are then in the
    frame's own pixels)."""
    from .options import Target

    d = options.detection
    return (
        d.board is None
        and Target(d.target) is Target.GRID
        and not options.lens.removes_distortion
    )


def _calibrate_streamed(image, options, prev):
    """``image`` calibrated from ``prev``'s segments, or None when that loses the
    pattern or a line (the caller then detects from scratch)."""
    from .grid import prior_lines
    from .pipeline import calibrate

    # every line the previous frame detected, also those its robust solver
    # dropped: the same lines a search of this frame finds, so the same crossings
    segs = [np.asarray(s).reshape(-1, 2, 2) for s in prev.segments]
    start, sizes = prev.detected_segments, prev.detected_family_sizes
    if start is None or len(start) == 0:
        start, sizes = np.concatenate(segs), tuple(len(s) for s in segs)
    # and its families, line for line: the split is then only confirmed
    families = None
    if sizes is not None and sum(sizes) == len(start):
        families = (np.arange(sizes[0]), np.arange(sizes[0], len(start)))
    try:
        with prior_lines(np.asarray(start), families):
            cal = calibrate(image, options)
    except (PatternNotFoundError, NotObservableError):
        return None
    # a stroke lost by the tracking (not a line the robust solver drops, as it
    # would from a search too): detect this frame afresh
    found = cal.detected_segments
    if found is None or len(found) < len(start):
        return None
    return cal


def per_frame_csv(results: Iterable[FrameResult]) -> str:
    """The ``--per-frame`` table (header and one row per frame)."""
    return "\n".join([CSV_HEADER, *(r.csv_row() for r in results)]) + "\n"


def read_per_frame_csv(
    path: str | os.PathLike,
) -> list[tuple[int, float | None]]:
    """Read a ``--per-frame`` table back: (frame, focal length px or None).

    A row with an empty ``focal_length_px`` is a frame without the pattern (None).

    Raises:
        InputError: no such file, a header other than :data:`CSV_HEADER`, a row
            with the wrong number of fields, a frame that is not an integer or
            repeats, or a focal length that is not a positive finite number.
    """
    from .core import read_text_capped

    p = Path(path)
    text = read_text_capped(p, "per-frame table", MAX_TABLE_BYTES)
    rows = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not rows or rows[0].replace(" ", "") != CSV_HEADER:
        raise InputError(
            f"{p.name} is not a per-frame table: the first line must be {CSV_HEADER}"
        )
    n_fields = len(CSV_HEADER.split(","))
    out: list[tuple[int, float | None]] = []
    seen: set[int] = set()
    for i, row in enumerate(rows[1:], start=2):
        fields = [s.strip() for s in row.split(",")]
        if len(fields) != n_fields:
            raise InputError(
                f"{p.name} line {i}: {len(fields)} fields, expected {n_fields}"
            )
        try:
            frame = int(fields[0])
        except ValueError:
            raise InputError(
                f"{p.name} line {i}: frame {fields[0]!r} is not an integer"
            ) from None
        if frame in seen:
            raise InputError(f"{p.name} line {i}: frame {frame} repeats")
        seen.add(frame)
        if fields[2] == "":
            out.append((frame, None))
            continue
        try:
            f = float(fields[2])
        except ValueError:
            f = float("nan")
        if not np.isfinite(f) or f <= 0:
            raise InputError(
                f"{p.name} line {i}: focal length {fields[2]!r} is not a positive "
                "number"
            )
        out.append((frame, f))
    return out
