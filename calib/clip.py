"""A Movie Clip's frames calibrated into Blender's tracking camera.

:func:`calibrate_clip` is what *Calibrate Clip* (``addon/clip.py``) calls: it reads
the frames of a clip (an image sequence, a still or a video, described by a
:class:`ClipSource` without ``bpy``), calibrates each with the photo's set-up
(:class:`~.photo.PhotoSetup`, resolved by :func:`~.photo.photo_options`, the
same as *Calibrate Photo*), fuses several frames into one f
(:func:`~.estimate.fuse_views`), and returns the
:class:`~.camera.TrackingCamera` to write into ``clip.tracking.camera``.

With the distortion estimated from each of several frames, the tracking camera
gets their inverse-covariance weighted mean (each frame's coefficients
re-expressed with the joint f, so the means are of the same pixel map's
numbers).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import CameraModel, Distortion, TrackingCamera
from .core import InputError, NotObservableError, PatternNotFoundError
from .options import CalibrationOptions, DetectionOptions, PatternOptions, Target
from .photo import PhotoSetup, photo_options
from .result import Calibration

#: The clip's kinds, as Blender's ``MovieClip.source`` names them.
SOURCES = ("SEQUENCE", "MOVIE")


@dataclass(frozen=True)
class ClipSource:
    """Where a Movie Clip's frames are, as Blender describes them.

    Attributes:
        path (str | PathLike): ``clip.filepath`` made absolute: a movie, or one
            file of a numbered image sequence (or a single still).
        kind (str): ``clip.source``, SEQUENCE or MOVIE.
        frame_start (int): the scene frame of the clip's first frame
            (``clip.frame_start``).
        frame_offset (int): ``clip.frame_offset`` (frames skipped at the start).
        frame_duration (int | None): ``clip.frame_duration``; None: not checked.
        name (str): the clip's name, for messages.
    """

    path: str | os.PathLike
    kind: str = "SEQUENCE"
    frame_start: int = 1
    frame_offset: int = 0
    frame_duration: int | None = None
    name: str = ""

    def check_frame(self, frame: int) -> None:
        """Raise :class:`InputError` unless scene frame ``frame`` is in the clip."""
        first = int(self.frame_start)
        if frame < first or (
            self.frame_duration is not None and frame >= first + self.frame_duration
        ):
            last = (
                f"{first + self.frame_duration - 1}"
                if self.frame_duration is not None
                else "..."
            )
            raise InputError(
                f"frame {frame} is not in the clip {self.name or self.path} "
                f"(frames {first}-{last})"
            )

    def frame_path(self, frame: int) -> Path:
        """The file of scene frame ``frame`` of an image sequence: Blender's
        rule, the number in the clip's file name + frame - frame_start +
        frame_offset, with the same zero padding (a file name without a number
        is a still: every frame is that file).

        Raises:
            InputError: the frame is not in the clip, or its file does not exist.
        """
        self.check_frame(frame)
        path = Path(self.path)
        m = re.search(r"(\d+)(?!.*\d)", path.name)
        if m is None:
            out = path
        else:
            number = int(m.group(1)) + frame - int(self.frame_start)
            number += int(self.frame_offset)
            digits = f"{number:0{len(m.group(1))}d}"
            out = path.with_name(path.name[: m.start()] + digits + path.name[m.end() :])
        if not out.is_file():
            raise InputError(f"frame {frame} of the clip: no such file {out}")
        return out

    def movie_index(self, frame: int) -> int:
        """The 0-based index in the movie file of scene frame ``frame``."""
        self.check_frame(frame)
        return int(frame) - int(self.frame_start) + int(self.frame_offset)


def probe_image(size: tuple[int, int], point: tuple[float, float]) -> np.ndarray:
    """A black (H, W) float32 frame with one Gaussian dot (sigma 1.5 px) at
    ``point`` (OpenCV's pixels): what Blender's compositor shifts as a whole is
    measured on it (:func:`probe_shift`).

    Raises:
        InputError: the point is not inside the frame by 8 px.
    """
    w, h = size
    x, y = (float(v) for v in point)
    if not (8 <= x <= w - 9 and 8 <= y <= h - 9):
        raise InputError(
            f"the principal point ({x:.1f}, {y:.1f}) is outside the {w}x{h} frame: "
            "Blender's output shift cannot be measured there"
        )
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 1.5**2)).astype(np.float32)


def probe_shift(image: np.ndarray, point: tuple[float, float]) -> tuple[float, float]:
    """Where the dot of :func:`probe_image` landed, less where it was drawn
    (OpenCV's pixels, y down): the brightest blob's centroid over 13x13 px
    (4 sigma each side: the window's truncation bias is below 1e-3 px).

    Raises:
        InputError: no dot in the image.
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)
    if not np.isfinite(img).all() or img.max() <= 0.1:
        raise InputError("Blender's output has no probe dot: the shift is unknown")
    h, w = img.shape
    iy, ix = np.unravel_index(np.argmax(img), img.shape)
    x, y = float(ix), float(iy)
    for _ in range(3):
        x0, y0 = round(x), round(y)
        ya, yb, xa, xb = max(y0 - 6, 0), min(y0 + 7, h), max(x0 - 6, 0), min(x0 + 7, w)
        win = img[ya:yb, xa:xb]
        ys, xs = np.mgrid[ya:yb, xa:xb]
        x = float((win * xs).sum() / win.sum())
        y = float((win * ys).sum() / win.sum())
    return x - float(point[0]), y - float(point[1])


def parse_frames(text: str) -> list[int]:
    """``"1,40,80"`` (commas or spaces; ranges ``10-20``) -> [1, 40, 80].

    Raises:
        InputError: not whole numbers, an empty range, or a frame twice.
    """
    out: list[int] = []
    for part in str(text).replace(",", " ").split():
        m = re.fullmatch(r"(-?\d+)(?:-(-?\d+))?", part)
        if m is None:
            raise InputError(
                f"frames: {part!r} is not a frame number or a range such as 10-20"
            )
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise InputError(f"frames: the range {part} is empty")
        out += list(range(a, b + 1))
    if len(set(out)) != len(out):
        raise InputError(f"frames: a frame is given twice in {text!r}")
    return out


def read_frames(source: ClipSource, frames: Sequence[int]) -> list[tuple[str, object]]:
    """(label, image array) of each scene frame: a file of the sequence, or the
    movie's decoded frame.

    Raises:
        InputError: a frame outside the clip, a missing file, or a movie OpenCV
            cannot read to that frame.
    """
    kind = str(source.kind).upper()
    if kind not in SOURCES:
        raise InputError(f"a clip is a SEQUENCE or a MOVIE, not {source.kind!r}")
    if kind == "SEQUENCE":
        from .core import read_image

        return [(f"frame {k}", read_image(source.frame_path(k))) for k in frames]
    import cv2

    wanted = {source.movie_index(k): k for k in frames}
    if not Path(source.path).is_file():
        raise InputError(f"no such movie: {source.path}")
    cap = cv2.VideoCapture(str(source.path))
    got: dict[int, np.ndarray] = {}
    try:
        if not cap.isOpened():
            raise InputError(f"cannot read the movie {source.path} (OpenCV)")
        index = 0
        while len(got) < len(wanted):
            ok, image = cap.read()
            if not ok:
                break
            if index in wanted:
                got[index] = image
            index += 1
    finally:
        cap.release()
    missing = sorted(wanted[i] for i in wanted if i not in got)
    if missing:
        raise InputError(
            f"the movie {Path(source.path).name} has no frame "
            + ", ".join(map(str, missing))
        )
    return [(f"frame {k}", got[source.movie_index(k)]) for k in frames]


@dataclass(frozen=True)
class ClipCalibration:
    """The result of :func:`calibrate_clip`.

    Attributes:
        image_size (tuple[int, int]): the frames' (W, H).
        focal_length_px (float): f (the joint one for several frames).
        std_px (float): its sigma.
        ci_px (tuple[float, float]): its interval at ``confidence``.
        confidence (float): the interval's level.
        principal_point_px (tuple[float, float]): OpenCV's (cx, cy) the result is
            conditional on.
        distortion (Distortion | None): the lens distortion removed, normalised
            by ``focal_length_px`` (None: a pinhole).
        distortion_source (str): given, camera file, estimated (how many frames).
        camera (TrackingCamera): what to write into the clip's tracking camera.
        frames (list[tuple[str, Calibration]]): each calibrated frame.
        left_out (list[tuple[str, str]]): frames without an answer, and why.
        joint (object | None): the :class:`~.estimate.JointCalibration` of
            several frames (None for one).
    """

    image_size: tuple[int, int]
    focal_length_px: float
    std_px: float
    ci_px: tuple[float, float]
    confidence: float
    principal_point_px: tuple[float, float]
    distortion: Distortion | None
    distortion_source: str
    camera: TrackingCamera
    frames: list[tuple[str, Calibration]] = field(default_factory=list)
    left_out: list[tuple[str, str]] = field(default_factory=list)
    joint: object | None = None

    @property
    def focal_length_mm(self) -> float:
        return self.camera.focal_length_mm

    @property
    def ci_mm(self) -> tuple[float, float]:
        """f's interval in mm (on the tracking camera's sensor width)."""
        s = self.camera.sensor_width_mm / self.image_size[0]
        return (self.ci_px[0] * s, self.ci_px[1] * s)

    @property
    def message(self) -> str:
        """One line for the report (Blender's status bar)."""
        lo, hi = self.ci_px
        cam = self.camera
        xb, yb = cam.principal_point_px
        n = len(self.frames)
        what = self.frames[0][0] if n == 1 else f"{n} frames fused"
        out = (
            f"f = {self.focal_length_px:.2f} ± {0.5 * (hi - lo):.2f} px "
            f"({100 * self.confidence:g} % [{lo:.2f}, {hi:.2f}]), "
            f"{cam.focal_length_mm:.3f} mm on a {cam.sensor_width_mm:g} mm sensor; "
            f"principal point ({xb:.2f}, {yb:.2f}) px in Blender's convention; "
            f"{cam.distortion_model} ({self.distortion_source})"
        )
        if cam.model_error_px > 0:
            out += f", fitted to {cam.model_error_px:.3f} px"
        out += f"; {what}"
        if self.left_out:
            out += "; left out: " + ", ".join(label for label, _ in self.left_out)
        return out

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        out = {
            "image_size": list(self.image_size),
            "focal_length_px": self.focal_length_px,
            "std_px": self.std_px,
            "ci_px": list(self.ci_px),
            "confidence": self.confidence,
            "focal_length_mm": self.focal_length_mm,
            "ci_mm": list(self.ci_mm),
            "principal_point_px": list(self.principal_point_px),
            "distortion": None
            if self.distortion is None
            else self.distortion.to_dict(self.focal_length_px),
            "distortion_source": self.distortion_source,
            "tracking_camera": self.camera.to_dict(),
            "frames": [{"frame": label, **cal.to_dict()} for label, cal in self.frames],
            "left_out": [{"frame": a, "error": b} for a, b in self.left_out],
            "message": self.message,
        }
        if self.joint is not None:
            out["joint"] = self.joint.to_dict()
        return out


def _base_options(
    alpha_deg: float, confidence: float, target, board, cell, pattern
) -> CalibrationOptions:
    """A frame's settings apart from the lens, as :func:`~.photo.calibrate_photo`
    builds them (a board's families are at 90 degrees; the pattern as made
    defaults to a print's tolerance, as a photo's does)."""
    target = Target(str(target).lower()) if board is None else Target.CHECKERBOARD
    angle = 90.0 if target is Target.CHECKERBOARD else float(alpha_deg)
    return CalibrationOptions(
        angle_deg=angle,
        confidence=confidence,
        detection=DetectionOptions(target=target, board=board, cell=cell),
        pattern=pattern if pattern is not None else PatternOptions.process_default(),
    )


def _image_size(image: np.ndarray) -> tuple[int, int]:
    return int(image.shape[1]), int(image.shape[0])


def _calibrate_frames(frames, options, progress):
    """Each frame's calibration; frames without the pattern are left out when
    there are several (one frame: its error is the answer)."""
    from .pipeline import calibrate

    done, left_out = [], []
    for k, (label, image) in enumerate(frames):
        if progress is not None:
            progress(k / len(frames), f"calibrating {label}")
        try:
            done.append((label, calibrate(image, options)))
        except (PatternNotFoundError, NotObservableError) as exc:
            if len(frames) == 1:
                raise
            left_out.append((label, str(exc)))
    if not done:
        raise PatternNotFoundError(
            "no frame gave an answer: "
            + "; ".join(f"{label}: {why}" for label, why in left_out)
        )
    return done, left_out


def _fused_distortion(done, f: float) -> tuple[Distortion | None, str]:
    """The frames' distortion at the joint f: a given one is the same in every
    frame; estimated ones are averaged with their inverse covariances."""
    dists = [cal.distortion for _, cal in done if cal.distortion is not None]
    if not dists:
        return None, "none"
    source = done[0][1].distortion_source
    if not dists[0].estimated:
        return dists[0].with_reference_focal(f), source
    at_f = [d.with_reference_focal(f) for d in dists]
    free = [i for i, s in enumerate(at_f[0].std) if s > 0]
    info = np.zeros((len(free), len(free)))
    rhs = np.zeros(len(free))
    for d in at_f:
        cov = d.covariance[np.ix_(free, free)]
        inv = np.linalg.inv(cov)
        info += inv
        rhs += inv @ d.coefficients[free]
    cov = np.linalg.inv(info)
    coef = np.zeros(5)
    coef[free] = cov @ rhs
    full = np.zeros((5, 5))
    full[np.ix_(free, free)] = cov
    mean = Distortion(
        *coef.tolist(),
        cov=full,
        reference_focal_px=f,
        division=at_f[0].division,
    )
    if len(at_f) > 1:
        source = f"estimated, the mean of {len(at_f)} frames"
    return mean, source


def calibrate_clip(
    source: ClipSource,
    frames: Sequence[int],
    setup: PhotoSetup | None = None,
    *,
    alpha_deg: float,
    sensor_width_mm: float,
    confidence: float = 0.95,
    target: Target | str = Target.GRID,
    board: tuple[int, int] | str | None = None,
    cell: tuple[float, float] | str | None = None,
    pattern: PatternOptions | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> ClipCalibration:
    """Calibrate frames of a Movie Clip and make its tracking camera.

    Args:
        source (ClipSource): the clip's files and frame numbering.
        frames (Sequence[int]): scene frames to calibrate (one, or several for
            one joint f).
        setup (PhotoSetup | None): the distortion and principal point, as for a
            photo. Defaults to ``PhotoSetup()`` (a pinhole, the frame centre).
        alpha_deg (float): angle between the pattern's families (degrees).
        sensor_width_mm (float): the tracking camera's sensor width.
        confidence (float): the interval's level. Defaults to 0.95.
        target, board, cell: the stroke grid or a checkerboard, as
            :func:`~.photo.calibrate_photo` takes them.
        pattern (PatternOptions | None): the pattern as made (readings, exact, or
            a process's default tolerance), as for a photo. Defaults to the
            print's default tolerance.
        progress (callable | None): called with (fraction, message).

    Returns:
        ClipCalibration: f, its interval, the principal point, the distortion and
        the :class:`~.camera.TrackingCamera`.

    Raises:
        InputError: no frames, a frame outside the clip, an unreadable frame,
            frames of different sizes, a camera file for another size, or a
            camera the tracking camera cannot hold.
        FocalgridError: no frame gave an answer.
    """
    from .estimate import ViewObservation, fuse_views

    frames = list(frames)
    if not frames:
        raise InputError("no frame to calibrate")
    if len(set(frames)) != len(frames):
        raise InputError("a frame is given twice")
    images = read_frames(source, frames)
    sizes = {_image_size(img) for _, img in images}
    if len(sizes) != 1:
        raise InputError(f"the clip's frames differ in size: {sorted(sizes)}")
    (size,) = sizes
    base = _base_options(alpha_deg, confidence, target, board, cell, pattern)
    options = photo_options(setup or PhotoSetup(), base, image_size=size)
    done, left_out = _calibrate_frames(images, options, progress)
    joint = None
    if len(done) == 1:
        cal = done[0][1]
        f, std, ci = cal.focal_length_px, cal.std_px, tuple(cal.ci_px)
    else:
        obs = [ViewObservation.from_calibration(c, label=lab) for lab, c in done]
        joint = fuse_views(obs, confidence=confidence)
        f, std, ci = joint.focal_length_px, joint.std_px, tuple(joint.ci_px)
    pp = tuple(float(v) for v in done[0][1].principal_point_px)
    distortion, dsource = _fused_distortion(done, float(f))
    K = np.array([[f, 0.0, pp[0]], [0.0, f, pp[1]], [0.0, 0.0, 1.0]])
    model = CameraModel(
        K,
        None if distortion is None else distortion.coefficients,
        size,
        division=distortion is not None and distortion.division,
    )
    camera = TrackingCamera.from_model(model, sensor_width_mm=sensor_width_mm)
    if progress is not None:
        progress(1.0, "done")
    return ClipCalibration(
        size,
        float(f),
        float(std),
        (float(ci[0]), float(ci[1])),
        float(confidence),
        pp,
        distortion,
        dsource,
        camera,
        done,
        left_out,
        joint,
    )
