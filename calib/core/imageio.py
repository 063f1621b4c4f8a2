"""Image loading for the calibrator: any 8/16-bit or float grey/RGB/RGBA image that
OpenCV reads, as a float32 grey array in [0, 1]; and the sRGB transfer curve both ways
(blur adds light, not encoded values)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputError

#: Images smaller than this (pixels, either side) are refused.
MIN_SIZE_PX = 64

#: A colour image whose three channels agree to within this many levels (of
#: 255) at every pixel carries no colour: it is taken as grey. A grey image
#: written as RGB has equal channels (Blender's renders), one that went through
#: YCbCr (a grey video's frames, MJPEG) differs by 1-2 levels; a camera's photo
#: of the pattern differs by far more where its lateral CA fringes the strokes.
GREY_TOLERANCE_LEVELS = 2


def to_grey(image: np.ndarray) -> np.ndarray:
    """Convert an image array to float32 grey in [0, 1].

    Args:
        image (ndarray (H, W) | (H, W, 3) | (H, W, 4)): uint8, uint16, bool or float
            (floats are taken as linear values, 1 = white, and clipped). Colour
            channels are in OpenCV's BGR(A) order; alpha is ignored.

    Returns:
        ndarray (H, W) float32.

    Raises:
        InputError: for empty, tiny, non-finite-only or oddly shaped arrays.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype == object or img.size == 0:
        raise InputError("the image is empty")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise InputError(f"not an image: array of shape {img.shape}")
    h, w = img.shape[:2]
    if min(h, w) < MIN_SIZE_PX:
        raise InputError(
            f"the image is {w}x{h} px; at least {MIN_SIZE_PX} px on each side is needed"
        )
    if img.dtype == np.uint8 and img.ndim == 3:
        return _grey_from_bgr8(img)
    if img.dtype == np.bool_:
        img = img.astype(np.float32)
    elif img.dtype == np.uint8:
        # one pass; the same values as img.astype(np.float32) / 255
        img = np.divide(img, np.float32(255.0), dtype=np.float32)
    elif img.dtype == np.uint16:
        img = np.divide(img, np.float32(65535.0), dtype=np.float32)
    elif np.issubdtype(img.dtype, np.integer):
        info = np.iinfo(img.dtype)
        img = (img.astype(np.float64) - info.min) / float(info.max - info.min)
        img = img.astype(np.float32)
    elif np.issubdtype(img.dtype, np.floating):
        img = img.astype(np.float32)
        finite = np.isfinite(img)
        if not finite.any():
            raise InputError("the image has no finite pixel values")
        if not finite.all():  # (the replacing pass only when there is any)
            img = np.nan_to_num(img, nan=0.0, posinf=1.0, neginf=0.0)
        img = np.clip(img, 0.0, 1.0)
    else:
        raise InputError(f"unsupported pixel type {img.dtype}")
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img[..., :3]), cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(img, dtype=np.float32)


def _grey_from_bgr8(img: np.ndarray) -> np.ndarray:
    """8-bit BGR(A) to float32 grey in [0, 1] without a float colour copy: the
    channels weighted straight into float32 (OpenCV's 0.114 B + 0.587 G + 0.299 R,
    each over 255). Within 2e-7 of dividing by 255 and then cvtColor (at most 1.5
    float32 steps, rounding), with 255 still exactly 1; about half the time on a
    3840x2160 frame (10 against 21 ms at best, one core, in calibrate())."""
    import cv2

    b, g, r = cv2.split(np.ascontiguousarray(img))[:3]
    return _grey_from_planes8(b, g, r)


def _grey_from_planes8(b: np.ndarray, g: np.ndarray, r: np.ndarray) -> np.ndarray:
    """:func:`_grey_from_bgr8`'s arithmetic on the split planes."""
    import cv2

    # allocated by numpy, which asks for huge pages on large arrays: the later
    # full-resolution sampling from it is then faster than from OpenCV's buffer
    grey = np.empty(g.shape[:2], np.float32)
    cv2.addWeighted(b, 0.114 / 255, g, 0.587 / 255, 0.0, dst=grey, dtype=cv2.CV_32F)
    return cv2.addWeighted(grey, 1.0, r, 0.299 / 255, 0.0, dst=grey, dtype=cv2.CV_32F)


def _tolerance(dtype, levels: float) -> float | None:
    """``levels`` of 255 in the units of ``dtype`` (None: not an image type)."""
    if dtype == np.uint8:
        return float(levels)
    if dtype == np.uint16:
        return float(levels) * 257.0
    if np.issubdtype(dtype, np.floating):
        return float(levels) / 255.0
    return None


def _planes_differ(b, g, r, tol: float) -> bool:
    """Whether B or R differs from G by more than ``tol`` anywhere (a few rows
    first: a colour photo usually shows it there)."""
    import cv2

    def worst(x, y) -> float:
        if x.dtype in (np.uint8, np.uint16):
            return float(cv2.minMaxLoc(cv2.absdiff(x, y))[1])
        with np.errstate(invalid="ignore"):
            d = np.abs(x.astype(np.float64) - y)
        return float(np.nanmax(d)) if np.isfinite(d).any() else 0.0

    step = max(1, g.shape[0] // 16)
    for sl in (slice(None, None, step), slice(None)):
        if worst(b[sl], g[sl]) > tol or worst(r[sl], g[sl]) > tol:
            return True
    return False


def split_image(
    image: np.ndarray, *, tolerance_levels: float = GREY_TOLERANCE_LEVELS
) -> tuple[np.ndarray | None, tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
    """An image array as grey or as colour planes: ``(grey, None)`` for a grey
    image and for a colour one whose channels agree to within
    ``tolerance_levels`` (of 255) at every pixel, ``grey`` being exactly
    :func:`to_grey`'s; ``(None, (B, G, R))`` for a colour image (the planes
    contiguous, in their own dtype).

    Raises:
        InputError: as :func:`to_grey`.
    """
    import cv2

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype == object:
        return to_grey(img), None
    tol = _tolerance(img.dtype, tolerance_levels)
    if tol is None or img.size == 0 or min(img.shape[:2]) < MIN_SIZE_PX:
        return to_grey(img), None
    if img.dtype == np.uint8:
        b, g, r = cv2.split(np.ascontiguousarray(img))[:3]
        if not _planes_differ(b, g, r, tol):
            return _grey_from_planes8(b, g, r), None
        return None, (b, g, r)
    planes = tuple(np.ascontiguousarray(img[..., i]) for i in range(3))
    if not _planes_differ(*planes, tol):
        return to_grey(img), None
    return None, planes


def colour_planes(
    image: np.ndarray, *, tolerance_levels: float = GREY_TOLERANCE_LEVELS
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The B, G and R planes of a colour image whose channels differ somewhere by
    more than ``tolerance_levels`` (of 255), or None for a grey image and a
    colour one whose channels agree (:data:`GREY_TOLERANCE_LEVELS`): those are
    grey (:func:`split_image`)."""
    return split_image(image, tolerance_levels=tolerance_levels)[1]


def load_image(image: str | os.PathLike | np.ndarray) -> np.ndarray:
    """Read a path (PNG, JPEG, TIFF, EXR, ... whatever OpenCV reads) or take an
    array, and return float32 grey in [0, 1].

    Raises:
        InputError: if the file is missing, unreadable or not an image.
    """
    if isinstance(image, np.ndarray):
        return to_grey(image)
    return to_grey(read_image(image))


def read_image(path: str | os.PathLike) -> np.ndarray:
    """The image file as OpenCV decodes it, unchanged (8/16-bit or float, grey or
    BGR(A)): what :func:`load_image` turns into grey.

    Raises:
        InputError: if the file is missing, unreadable or not an image.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"expected an image path or array, got {type(path).__name__}")
    import cv2

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such image file: {path}")
    if path.suffix.lower() == ".exr":
        os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from exc
    if data.size == 0:
        raise InputError(f"{path} is empty")
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
    except cv2.error:
        img = None
    if img is None:
        raise InputError(f"{path} is not an image OpenCV can read")
    return img


def srgb_to_linear(image: np.ndarray) -> np.ndarray:
    """8-bit sRGB-encoded grey levels (a render saved with Blender's Standard view
    transform) to linear light in [0, 1]: blur adds light, not encoded values."""
    v = np.asarray(image, dtype=np.float32) / 255.0
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(
        np.float32
    )


def linear_to_srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear light in [0, 1] to 8-bit sRGB-encoded grey levels (what a render
    saved with Blender's Standard view transform holds)."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    s = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    return np.clip(np.rint(255.0 * s), 0, 255).astype(np.uint8)
