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


#: Rows of a colour image converted at a time hold about this many pixels: the
#: colour planes are split one band at a time, not the whole image at once.
_BAND_PIXELS = 1 << 20


def _grey_from_bgr8(img: np.ndarray) -> np.ndarray:
    """8-bit BGR(A) to float32 grey in [0, 1] without a float colour copy: the
    channels weighted straight into float32 (OpenCV's 0.114 B + 0.587 G + 0.299 R,
    each over 255). Within 2e-7 of dividing by 255 and then cvtColor (at most 1.5
    float32 steps, rounding), with 255 still exactly 1; about half the time on a
    3840x2160 frame (10 against 21 ms at best, one core, in calibrate()).

    The planes are split in bands of rows (:data:`_BAND_PIXELS`), so the peak is
    the colour image and the grey one (7 bytes a pixel), not also three planes
    of the whole image (10); the values are the same bit for bit (each pixel is
    weighted alone)."""
    import cv2

    # allocated by numpy, which asks for huge pages on large arrays: the later
    # full-resolution sampling from it is then faster than from OpenCV's buffer
    grey = np.empty(img.shape[:2], np.float32)
    band = max(1, _BAND_PIXELS // max(1, img.shape[1]))
    for r0 in range(0, img.shape[0], band):
        b, g, r = cv2.split(np.ascontiguousarray(img[r0 : r0 + band]))[:3]
        out = grey[r0 : r0 + band]
        cv2.addWeighted(b, 0.114 / 255, g, 0.587 / 255, 0.0, dst=out, dtype=cv2.CV_32F)
        cv2.addWeighted(out, 1.0, r, 0.299 / 255, 0.0, dst=out, dtype=cv2.CV_32F)
    return grey


def _split8(img: np.ndarray, tol: float):
    """:func:`split_image` of 8-bit BGR(A): a few rows first (a colour photo
    usually differs there: its planes split whole), then one band of rows at a
    time, each band's planes compared and, while they agree, weighted into the
    grey image as :func:`_grey_from_bgr8` does (the same values bit for bit); the
    first band that differs makes it colour. A grey image written as RGB costs
    one conversion and one comparison, not three whole planes as well."""
    import cv2

    def differ(b, g, r) -> bool:
        # the largest |b - g| and |r - g| in one pass each, without a copy
        return cv2.norm(b, g, cv2.NORM_INF) > tol or cv2.norm(r, g, cv2.NORM_INF) > tol

    step = max(1, img.shape[0] // 16)
    if differ(*cv2.split(np.ascontiguousarray(img[::step]))[:3]):
        return None, tuple(cv2.split(np.ascontiguousarray(img))[:3])
    grey = np.empty(img.shape[:2], np.float32)
    band = max(1, _BAND_PIXELS // max(1, img.shape[1]))
    for r0 in range(0, img.shape[0], band):
        b, g, r = cv2.split(np.ascontiguousarray(img[r0 : r0 + band]))[:3]
        if differ(b, g, r):
            return None, tuple(cv2.split(np.ascontiguousarray(img))[:3])
        out = grey[r0 : r0 + band]
        cv2.addWeighted(b, 0.114 / 255, g, 0.587 / 255, 0.0, dst=out, dtype=cv2.CV_32F)
        cv2.addWeighted(out, 1.0, r, 0.299 / 255, 0.0, dst=out, dtype=cv2.CV_32F)
    return grey, None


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

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype == object:
        return to_grey(img), None
    tol = _tolerance(img.dtype, tolerance_levels)
    if tol is None or img.size == 0 or min(img.shape[:2]) < MIN_SIZE_PX:
        return to_grey(img), None
    if img.dtype == np.uint8:
        return _split8(img, tol)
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


#: The default pixel limit (width x height) of an image or a video frame: the
#: largest camera sensors sold make 150-200 MP (medium format), and a
#: calibration costs about :data:`BYTES_PER_PIXEL` bytes of memory per pixel
#: (``benchmarks/memory.md``), so 200 MP needs about 1.4 GB (3.4 GB in colour).
#: Raise it with :func:`set_max_pixels` (the command line's ``--max-pixels``).
DEFAULT_MAX_PIXELS = 200_000_000
#: Peak memory of a calibration per pixel of a grey image
#: (``benchmarks/memory.md``: 7.1 for an 8-bit grey PNG, above about 160 MB for
#: Python and the libraries).
BYTES_PER_PIXEL = 7
#: The same of a colour photo, calibrated on green with the other planes
#: measured on its lines (``benchmarks/memory_colour.md``: 17.2 for a colour JPEG).
COLOUR_BYTES_PER_PIXEL = 17

#: An image file may hold at most this many bytes per pixel of the limit (16-bit
#: RGBA without compression, the largest OpenCV reads, is 8).
MAX_FILE_BYTES_PER_PIXEL = 8

_max_pixels = DEFAULT_MAX_PIXELS


def set_max_pixels(limit: int | None) -> int:
    """Set the pixel limit of :func:`read_image` and video frames (None: the
    default); returns the limit now in force.

    Raises:
        InputError: a limit that is not a positive whole number.
    """
    global _max_pixels
    if limit is None:
        _max_pixels = DEFAULT_MAX_PIXELS
        return _max_pixels
    if isinstance(limit, bool) or not float(limit) >= 1 or limit != int(limit):
        raise InputError(f"the pixel limit must be a positive integer, got {limit!r}")
    _max_pixels = int(limit)
    return _max_pixels


def max_pixels() -> int:
    """The pixel limit in force (:func:`set_max_pixels`)."""
    return _max_pixels


def check_pixels(width: int, height: int, what: str) -> None:
    """Refuse an image (or a frame) of ``width`` x ``height`` beyond the pixel
    limit, or of no pixels, before it is decoded.

    Raises:
        InputError: naming ``what``, the size, the limit and what to do.
    """
    w, h = int(width), int(height)
    if w <= 0 or h <= 0:
        raise InputError(f"{what} says it is {w}x{h} px: the file is damaged")
    n = w * h
    if n > _max_pixels:
        grey, colour = n * BYTES_PER_PIXEL / 1e9, n * COLOUR_BYTES_PER_PIXEL / 1e9
        raise InputError(
            f"{what} is {w}x{h} px ({n / 1e6:.0f} MP), above the limit of "
            f"{_max_pixels / 1e6:.0f} MP (about {grey:.1f} GB of memory would be "
            f"needed, {colour:.1f} GB for a colour photo): downscale it, or raise "
            "the limit with --max-pixels"
        )


def read_image(path: str | os.PathLike) -> np.ndarray:
    """The image file as OpenCV decodes it, unchanged (8/16-bit or float, grey or
    BGR(A)): what :func:`load_image` turns into grey.

    The size in the file's header is checked against the pixel limit
    (:func:`check_pixels`) before anything is decoded; what the decoder prints
    (libpng, libtiff) is caught and put into the error.

    Raises:
        InputError: if the file is missing, unreadable, beyond the pixel limit
            or not an image.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"expected an image path or array, got {type(path).__name__}")
    import cv2

    from .decoders import native_messages
    from .fileio import describe_os_error, not_a_file
    from .imageheader import HEADER_BYTES, header_size

    path = Path(path)
    try:
        if not path.is_file():
            raise not_a_file(path, "image file")
        if path.suffix.lower() == ".exr":
            os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
        with open(path, "rb") as fh:
            head = fh.read(HEADER_BYTES)
            if not head:
                raise InputError(f"{path} is empty")
            size = header_size(head)
            if size is not None:
                check_pixels(*size, f"the image {path}")
            n_bytes = os.fstat(fh.fileno()).st_size
            if n_bytes > MAX_FILE_BYTES_PER_PIXEL * _max_pixels + HEADER_BYTES:
                raise InputError(
                    f"the image {path} is {n_bytes / 1e9:.1f} GB, more than an "
                    f"image of {_max_pixels / 1e6:.0f} MP (the pixel limit) can "
                    "be: raise the limit with --max-pixels"
                )
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {describe_os_error(exc)}") from exc
    with native_messages() as said:
        try:
            img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
        except cv2.error:
            img = None
    del data
    if img is None:
        why = f" ({said.summary()})" if said.text.strip() else ""
        raise InputError(f"{path} is not an image OpenCV can read{why}")
    check_pixels(img.shape[1], img.shape[0], f"the image {path}")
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
