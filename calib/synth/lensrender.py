"""Rendering through a distorting lens: a wider, supersampled pinhole render
remapped through OpenCV's radial model (k1, k2).

A renderer draws ideal pinhole images; a real lens bends them. To get the image a
lens with OpenCV's coefficients (k1, k2, normalised by the camera's own focal
length f, about its principal point c) would form, the scene is rendered by a
pinhole camera with the same optical axis and the same focal length in millimetres
but

- ``supersample`` times as many pixels per millimetre (focal length S·f px), so
  that the remap samples finely and the output pixels are area averages, and
- a wider frame, centred on the optical axis, that covers every ideal position the
  distorted frame looks at (barrel distortion, k1 < 0, sees more than the pinhole
  frame; pincushion sees less).

Then for every sub-pixel of the output (S×S per pixel) its ideal position is
found by inverting the distortion (:meth:`Distortion.undistort_points`, Newton to
1e-6 px), the wide render is sampled there (bilinear), and each output pixel is
the mean of its S×S sub-pixels, in linear light (the PNG's sRGB curve undone first
and put back after), as a renderer's pixel filter would average radiance.

:func:`source_frame` says which wide render to make, :func:`lens_maps` builds the
remap maps and :func:`apply_lens` / :func:`render_through_lens` make the output.
Everything is numpy/OpenCV: Blender only renders the wide frame
(``addon.verify_job``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..camera import Distortion
from ..core import InputError

#: Rows of the supersampled output handled per chunk (bounds the memory).
_CHUNK_ROWS = 256


@dataclass(frozen=True)
class LensModel:
    """A radial lens on a camera of the output's size.

    Args:
        k1 (float): OpenCV's r^2 coefficient (normalised by ``focal_length_px``).
        k2 (float): its r^4 coefficient. Defaults to 0.
        supersample (int): wide-render pixels per output pixel side (1-4).
            Defaults to 2.
    """

    k1: float
    k2: float = 0.0
    supersample: int = 2

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or abs(v) > 1.0:
                raise InputError(f"{name} must be a number in [-1, 1], got {v}")
            object.__setattr__(self, name, v)
        s = self.supersample
        if int(s) != s or not 1 <= s <= 4:
            raise InputError(f"supersample must be 1, 2, 3 or 4, got {s}")
        object.__setattr__(self, "supersample", int(s))

    def distortion(self, focal_length_px: float) -> Distortion:
        """The :class:`Distortion` (k1, k2) with normaliser ``focal_length_px``."""
        return Distortion(self.k1, self.k2, reference_focal_px=float(focal_length_px))

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"k1": self.k1, "k2": self.k2, "supersample": self.supersample}


@dataclass(frozen=True)
class SourceFrame:
    """The wide pinhole render to make.

    Attributes:
        width_px (int): its width.
        height_px (int): its height.
        focal_length_px (float): its focal length (S·f).
        principal_point_px (tuple[float, float]): its principal point, the frame
            centre (the optical axis; no lens shift).
        supersample (int): S.
    """

    width_px: int
    height_px: int
    focal_length_px: float
    principal_point_px: tuple[float, float]
    supersample: int

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {
            "resolution": [self.width_px, self.height_px],
            "focal_length_px": self.focal_length_px,
            "principal_point_px": list(self.principal_point_px),
            "supersample": self.supersample,
        }


def _border_points(width_px: int, height_px: int, step: float = 4.0) -> np.ndarray:
    """Points along the output frame's outer edge (pixel edges, not centres)."""
    x0, x1, y0, y1 = -0.5, width_px - 0.5, -0.5, height_px - 0.5
    xs = np.linspace(x0, x1, max(2, int(width_px / step)))
    ys = np.linspace(y0, y1, max(2, int(height_px / step)))
    return np.concatenate(
        [
            np.column_stack([xs, np.full_like(xs, y0)]),
            np.column_stack([xs, np.full_like(xs, y1)]),
            np.column_stack([np.full_like(ys, x0), ys]),
            np.column_stack([np.full_like(ys, x1), ys]),
        ]
    )


def source_frame(
    size: tuple[int, int],
    focal_length_px: float,
    principal_point: Sequence[float],
    lens: LensModel,
    *,
    margin_px: int = 3,
) -> SourceFrame:
    """The wide pinhole render that covers what the distorted frame sees.

    Args:
        size (tuple[int, int]): the output (W, H).
        focal_length_px (float): the output's focal length f (and the
            coefficients' normaliser).
        principal_point (tuple[float, float]): the output's (cx, cy).
        lens (LensModel): the lens.
        margin_px (int): extra wide-render pixels on every side (bilinear
            footprint). Defaults to 3.

    Returns:
        SourceFrame: its size, focal length S·f and centred principal point.

    Raises:
        InputError: the distortion folds over inside the frame (not invertible).
    """
    w, h = (int(v) for v in size)
    pp = np.asarray(principal_point, dtype=float)
    ideal = lens.distortion(focal_length_px).undistort_points(
        _border_points(w, h), None, pp
    )
    if not np.all(np.isfinite(ideal)):
        raise InputError(
            f"k1 = {lens.k1:g}, k2 = {lens.k2:g} fold over inside the frame: "
            "the lens cannot be rendered"
        )
    s = lens.supersample
    half = np.abs(ideal - pp).max(axis=0) * s + margin_px
    ws, hs = (2 * math.ceil(v) + 1 for v in half)
    return SourceFrame(
        ws, hs, s * float(focal_length_px), ((ws - 1) / 2, (hs - 1) / 2), s
    )


def lens_maps(
    size: tuple[int, int],
    focal_length_px: float,
    principal_point: Sequence[float],
    lens: LensModel,
    source: SourceFrame,
) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps from the wide render to the supersampled output.

    Output sub-pixel (i, j) of the (H·S, W·S) grid is at output position
    x = (j + 0.5) / S - 0.5, y = (i + 0.5) / S - 0.5; its ideal position u is the
    inverse distortion of (x, y), and it samples the wide render at
    c_src + S (u - c).

    Returns:
        tuple[ndarray (H·S, W·S) float32, ndarray (H·S, W·S) float32]: map_x,
        map_y in wide-render pixels.
    """
    w, h = (int(v) for v in size)
    s = lens.supersample
    pp = np.asarray(principal_point, dtype=float)
    cs = np.asarray(source.principal_point_px, dtype=float)
    dist = lens.distortion(focal_length_px)
    xs = (np.arange(w * s) + 0.5) / s - 0.5
    mx = np.empty((h * s, w * s), np.float32)
    my = np.empty_like(mx)
    for r0 in range(0, h * s, _CHUNK_ROWS):
        r1 = min(h * s, r0 + _CHUNK_ROWS)
        ys = (np.arange(r0, r1) + 0.5) / s - 0.5
        gx, gy = np.meshgrid(xs, ys)
        u = dist.undistort_points(np.column_stack([gx.ravel(), gy.ravel()]), None, pp)
        src = cs + s * (u - pp)
        src[~np.isfinite(src)] = -1e6  # outside: the border value
        mx[r0:r1] = src[:, 0].reshape(r1 - r0, w * s)
        my[r0:r1] = src[:, 1].reshape(r1 - r0, w * s)
    return mx, my


def _to_linear(image: np.ndarray) -> tuple[np.ndarray, float]:
    """float32 linear light in [0, 1] from an 8/16-bit sRGB-encoded image."""
    full = 65535.0 if image.dtype == np.uint16 else 255.0
    v = image.astype(np.float32) / full
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4), full


def _to_srgb(linear: np.ndarray, full: float, dtype) -> np.ndarray:
    v = np.clip(linear, 0.0, 1.0)
    v = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    return np.round(v * full).astype(dtype)


def apply_lens(
    wide: np.ndarray,
    size: tuple[int, int],
    focal_length_px: float,
    principal_point: Sequence[float],
    lens: LensModel,
    source: SourceFrame,
    *,
    linear: bool = True,
) -> np.ndarray:
    """The image through the lens, from the wide render ``wide``.

    Args:
        wide (ndarray (Hs, Ws[, C]) uint8 or uint16): the render of ``source``.
        size (tuple[int, int]): the output (W, H).
        focal_length_px (float): the output's f.
        principal_point (tuple[float, float]): the output's (cx, cy).
        lens (LensModel): the lens.
        source (SourceFrame): what ``wide`` was rendered as.
        linear (bool): average in linear light (the input is sRGB-encoded).
            Defaults to True.

    Returns:
        ndarray (H, W[, C]): the distorted image, ``wide``'s dtype.

    Raises:
        InputError: ``wide`` is not the size ``source`` says.
    """
    import cv2

    if wide.shape[:2] != (source.height_px, source.width_px):
        raise InputError(
            f"the wide render is {wide.shape[1]}x{wide.shape[0]}, expected "
            f"{source.width_px}x{source.height_px}"
        )
    w, h = (int(v) for v in size)
    s = lens.supersample
    if linear:
        img, full = _to_linear(wide)
    else:
        img, full = wide.astype(np.float32), 1.0
    mx, my = lens_maps(size, focal_length_px, principal_point, lens, source)
    fine = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out = fine.reshape(h, s, w, s, *fine.shape[2:]).mean(axis=(1, 3))
    if linear:
        return _to_srgb(out, full, wide.dtype)
    if np.issubdtype(wide.dtype, np.integer):
        return np.clip(np.round(out), 0, np.iinfo(wide.dtype).max).astype(wide.dtype)
    return out.astype(wide.dtype)


def render_through_lens(
    wide_path,
    out_path,
    size: tuple[int, int],
    focal_length_px: float,
    principal_point: Sequence[float],
    lens: LensModel,
    source: SourceFrame,
) -> None:
    """:func:`apply_lens` from the image file ``wide_path`` to ``out_path`` (PNG,
    same bit depth and channels; written whole or not at all)."""
    import os
    import tempfile
    from pathlib import Path

    import cv2

    wide = cv2.imread(str(wide_path), cv2.IMREAD_UNCHANGED)
    if wide is None:
        raise InputError(f"cannot read the wide render {wide_path}")
    out = apply_lens(wide, size, focal_length_px, principal_point, lens, source)
    out_path = Path(out_path)
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=out_path.parent)
    os.close(fd)
    try:
        if not cv2.imwrite(tmp, out):  # pragma: no cover
            raise InputError(f"cannot write {out_path}")
        os.replace(tmp, out_path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
