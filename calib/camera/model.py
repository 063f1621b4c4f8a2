"""Pinhole camera intrinsics, and Blender's camera settings converted to pixels.

Conventions (see ``docs/conventions.md``): pixel (0, 0) is the centre of the top-left
pixel, x grows to the right and y downward; the continuous frame spans
[-0.5, W - 0.5] x [-0.5, H - 0.5], so an unshifted principal point is at
((W - 1) / 2, (H - 1) / 2). Camera coordinates: x right, y down, z forward along
the optical axis; a point (X, Y, Z) images at (f X / Z + cx, f Y / Z + cy).
Focal lengths are in pixels unless the name says ``_mm``.

The Blender conversion follows ``BKE_camera_params_compute_viewplane``: the sensor
fit decides which frame dimension the sensor size spans, lens shift moves the
principal point by shift x that dimension, and a non-square pixel aspect scales y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..core import InputError


class SensorFit(StrEnum):
    """How Blender fits the sensor to the frame (``Camera.sensor_fit``)."""

    AUTO = "AUTO"
    HORIZONTAL = "HORIZONTAL"
    VERTICAL = "VERTICAL"


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive number, got {value:g}")
    return value


def image_centre(width_px: int, height_px: int) -> tuple[float, float]:
    """Centre of a W x H frame in pixel coordinates: ((W - 1) / 2, (H - 1) / 2)."""
    return ((width_px - 1) / 2.0, (height_px - 1) / 2.0)


@dataclass(frozen=True)
class Camera:
    """An ideal pinhole camera with square pixels.

    Args:
        focal_length_px (float): focal length in pixels.
        width_px (int): frame width in pixels.
        height_px (int): frame height in pixels.
        principal_point_px (tuple[float, float] | None): (cx, cy) in pixels.
            Defaults to the frame centre ((W - 1) / 2, (H - 1) / 2).
    """

    focal_length_px: float
    width_px: int
    height_px: int
    principal_point_px: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _positive("focal length", self.focal_length_px)
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float, np.integer, np.floating))
                or not math.isfinite(v)
                or int(v) != v
                or v < 1
            ):
                raise InputError(f"{name} must be a positive whole number, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.principal_point_px is None:
            pp = image_centre(self.width_px, self.height_px)
        else:
            pp = tuple(float(c) for c in self.principal_point_px)
            if len(pp) != 2 or not all(math.isfinite(c) for c in pp):
                raise InputError(f"principal point must be two numbers, got {pp}")
        object.__setattr__(self, "principal_point_px", pp)

    @property
    def cx(self) -> float:
        """Principal point x (pixels)."""
        return self.principal_point_px[0]

    @property
    def cy(self) -> float:
        """Principal point y (pixels, downward)."""
        return self.principal_point_px[1]

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3)."""
        f = self.focal_length_px
        return np.array([[f, 0.0, self.cx], [0.0, f, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Project camera-frame points to pixels.

        Args:
            points_cam (ndarray (..., 3)): points in camera coordinates (any unit),
                z > 0.

        Returns:
            ndarray (..., 2): pixel coordinates.
        """
        p = np.asarray(points_cam, dtype=float)
        return self.focal_length_px * p[..., :2] / p[..., 2:3] + np.array(
            [self.cx, self.cy]
        )

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Viewing rays (x, y, f) of pixels, not normalised.

        Args:
            pixels (ndarray (..., 2)): pixel coordinates.

        Returns:
            ndarray (..., 3): ray directions in camera coordinates.
        """
        p = np.asarray(pixels, dtype=float)
        xy = p - np.array([self.cx, self.cy])
        f = np.full((*xy.shape[:-1], 1), self.focal_length_px)
        return np.concatenate([xy, f], axis=-1)

    def frame_corners(self, margin_px: float = 0.0) -> np.ndarray:
        """Corners of the frame shrunk by ``margin_px`` on every side.

        Returns:
            ndarray (4, 2): bottom-left, bottom-right, top-right, top-left (pixels;
            "bottom" is the largest y).
        """
        x0, x1 = -0.5 + margin_px, self.width_px - 0.5 - margin_px
        y0, y1 = -0.5 + margin_px, self.height_px - 0.5 - margin_px
        return np.array([[x0, y1], [x1, y1], [x1, y0], [x0, y0]])

    def to_dict(self) -> dict:
        """JSON-ready dict (the ``camera`` object of the design schema)."""
        return {
            "focal_length_px": self.focal_length_px,
            "width_px": self.width_px,
            "height_px": self.height_px,
            "principal_point_px": list(self.principal_point_px),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        """Inverse of :meth:`to_dict` (extra keys are ignored)."""
        try:
            return cls(
                focal_length_px=d["focal_length_px"],
                width_px=d["width_px"],
                height_px=d["height_px"],
                principal_point_px=tuple(d["principal_point_px"]),
            )
        except (KeyError, TypeError) as exc:
            raise InputError(f"camera entry is incomplete or malformed: {exc}") from exc


@dataclass(frozen=True)
class BlenderIntrinsics:
    """Pixel intrinsics of a Blender camera and render settings.

    ``fx`` is in pixels of the rendered image's x axis, ``fy`` in pixels of its y
    axis; they differ only with a non-square pixel aspect.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int
    sensor_fit: SensorFit

    @property
    def square_pixels(self) -> bool:
        """Whether fx == fy (to 1e-9 relative)."""
        return abs(self.fx - self.fy) <= 1e-9 * self.fx

    def camera(self) -> Camera:
        """The square-pixel :class:`Camera` (raises if pixels are not square)."""
        if not self.square_pixels:
            raise InputError(
                "focalgrid assumes square pixels; set the render's pixel aspect to 1:1"
            )
        return Camera(self.fx, self.width_px, self.height_px, (self.cx, self.cy))


def blender_intrinsics(
    lens_mm: float,
    sensor_width_mm: float,
    resolution_x: int,
    resolution_y: int,
    *,
    sensor_height_mm: float = 24.0,
    sensor_fit: SensorFit | str = SensorFit.AUTO,
    resolution_percentage: float = 100.0,
    pixel_aspect_x: float = 1.0,
    pixel_aspect_y: float = 1.0,
    shift_x: float = 0.0,
    shift_y: float = 0.0,
) -> BlenderIntrinsics:
    """Pixel intrinsics of a Blender perspective camera.

    Args:
        lens_mm (float): ``Camera.lens``.
        sensor_width_mm (float): ``Camera.sensor_width``.
        resolution_x (int): ``RenderSettings.resolution_x``.
        resolution_y (int): ``RenderSettings.resolution_y``.
        sensor_height_mm (float): ``Camera.sensor_height`` (used by VERTICAL fit).
            Defaults to 24.
        sensor_fit (SensorFit): ``Camera.sensor_fit``. Defaults to AUTO.
        resolution_percentage (float): ``RenderSettings.resolution_percentage``.
            Defaults to 100.
        pixel_aspect_x (float): ``RenderSettings.pixel_aspect_x``. Defaults to 1.
        pixel_aspect_y (float): ``RenderSettings.pixel_aspect_y``. Defaults to 1.
        shift_x (float): ``Camera.shift_x``. Defaults to 0.
        shift_y (float): ``Camera.shift_y``. Defaults to 0.

    Returns:
        BlenderIntrinsics: fx, fy, cx, cy (pixels, y down, pixel centres at
        integers) and the rendered frame size.
    """
    lens = _positive("lens", lens_mm)
    sw = _positive("sensor width", sensor_width_mm)
    sh = _positive("sensor height", sensor_height_mm)
    pct = _positive("resolution percentage", resolution_percentage)
    ax = _positive("pixel aspect x", pixel_aspect_x)
    ay = _positive("pixel aspect y", pixel_aspect_y)
    winx = int(_positive("resolution x", resolution_x) * pct / 100.0)
    winy = int(_positive("resolution y", resolution_y) * pct / 100.0)
    if winx < 1 or winy < 1:
        raise InputError("the rendered frame is smaller than one pixel")
    fit = SensorFit(str(sensor_fit).upper())
    if fit is SensorFit.AUTO:
        fit_used = (
            SensorFit.HORIZONTAL if ax * winx >= ay * winy else SensorFit.VERTICAL
        )
        sensor = sw
    else:
        fit_used = fit
        sensor = sw if fit is SensorFit.HORIZONTAL else sh
    ycor = ay / ax
    viewfac = winx if fit_used is SensorFit.HORIZONTAL else ycor * winy
    fx = lens / sensor * viewfac
    fy = fx / ycor
    cx = winx / 2.0 - 0.5 - shift_x * viewfac
    cy = winy / 2.0 - 0.5 + shift_y * viewfac / ycor
    return BlenderIntrinsics(fx, fy, cx, cy, winx, winy, fit_used)


def lens_mm_from_focal_px(
    focal_length_px: float,
    sensor_width_mm: float,
    resolution_x: int,
    resolution_y: int,
    *,
    sensor_height_mm: float = 24.0,
    sensor_fit: SensorFit | str = SensorFit.AUTO,
    resolution_percentage: float = 100.0,
) -> float:
    """Inverse of :func:`blender_intrinsics` for the lens (square pixels).

    Returns:
        float: ``Camera.lens`` in mm that gives ``focal_length_px``.
    """
    unit = blender_intrinsics(
        1.0,
        sensor_width_mm,
        resolution_x,
        resolution_y,
        sensor_height_mm=sensor_height_mm,
        sensor_fit=sensor_fit,
        resolution_percentage=resolution_percentage,
    )
    return _positive("focal length", focal_length_px) / unit.fx
