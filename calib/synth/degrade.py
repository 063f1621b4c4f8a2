"""Seeded image degradations for the verification study (pure numpy / OpenCV).

A :class:`Degradation` describes one condition of the noise study; :func:`degrade`
applies it to a clean render with a given random generator. The steps follow the
physical order of a real camera:

1. **backlight gradient** (illumination): the image is multiplied by a linear ramp
   falling by ``gradient_frac`` across the frame, in a random direction per trial;
2. **blur** (optics): a Gaussian of standard deviation ``blur_px`` pixels;
3. **sensor noise**: additive Gaussian noise of standard deviation
   ``noise_frac`` × 255 grey levels, then clipping to [0, 255] and rounding to 8 bit;
4. **JPEG** compression at ``jpeg_quality`` (encoded and decoded in memory).

Every step is skipped when its parameter is 0 / None, so ``Degradation()`` returns
the image unchanged (as 8-bit).

With ``camera`` (a :class:`.camera.CameraPipeline`) the chain goes on as a colour
camera's: the gradient and the blur act on the render's linear light, and the
camera's lens, sensor and ISP (:func:`.camera.camera_image`: lateral chromatic
aberration, vignetting, a rolling shutter, a Bayer mosaic and its demosaic,
Poisson-Gaussian noise, sharpening, JPEG) make the BGR file; the grey noise and
JPEG of the steps above are then the camera's own (``noise_frac`` 0, no
``jpeg_quality``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..core import InputError
from .camera import CameraPipeline, camera_from_render, linear_grey


@dataclass(frozen=True)
class Degradation:
    """One degradation condition.

    Args:
        noise_frac (float): standard deviation of the additive Gaussian sensor
            noise as a fraction of full scale (0.02 = 2 % = 5.1 grey levels).
            Defaults to 0.
        blur_px (float): standard deviation of the Gaussian blur (px). Defaults
            to 0.
        jpeg_quality (int | None): JPEG quality 1-100, None for no compression.
            Defaults to None.
        gradient_frac (float): relative brightness drop of the backlight across
            the frame (0.3 = the darkest corner is 30 % darker than the brightest),
            along a random direction. Defaults to 0.
        camera (CameraPipeline | None): a colour camera's pipeline after the
            gradient and the blur (the image is then BGR). Defaults to None (a
            grey sensor: the steps above).
    """

    noise_frac: float = 0.0
    blur_px: float = 0.0
    jpeg_quality: int | None = None
    gradient_frac: float = 0.0
    camera: CameraPipeline | None = None

    def __post_init__(self) -> None:
        for name in ("noise_frac", "blur_px", "gradient_frac"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a non-negative number, got {v}")
        if self.gradient_frac >= 1:
            raise InputError("gradient_frac must be below 1")
        if self.jpeg_quality is not None and not 1 <= int(self.jpeg_quality) <= 100:
            raise InputError(f"JPEG quality must be in 1..100, got {self.jpeg_quality}")
        if self.camera is not None and (self.noise_frac or self.jpeg_quality):
            raise InputError(
                "with a camera pipeline the noise and JPEG are the camera's "
                "(noise_frac 0, jpeg_quality None)"
            )

    def label(self) -> str:
        """A short human-readable name, e.g. ``"noise 2 % + JPEG 75"``."""
        parts = []
        if self.gradient_frac:
            parts.append(f"gradient {100 * self.gradient_frac:g} %")
        if self.blur_px:
            parts.append(f"blur {self.blur_px:g} px")
        if self.noise_frac:
            parts.append(f"noise {100 * self.noise_frac:g} %")
        if self.jpeg_quality is not None:
            parts.append(f"JPEG {int(self.jpeg_quality)}")
        if self.camera is not None:
            parts.append(self.camera.label())
        return " + ".join(parts) or "clean"

    def to_dict(self) -> dict:
        """JSON-ready dict (the dataclass fields; ``camera`` only when set, so
        that a grey condition's dict, and the study's cache keys, stay as they
        were)."""
        out = asdict(self)
        if self.camera is None:
            out.pop("camera")
        return out


def to_grey_float(image: np.ndarray) -> np.ndarray:
    """An 8-bit (or float) grey or colour image as float64 grey levels 0-255.

    Args:
        image (ndarray (H, W) | (H, W, 3|4)): the image (BGR(A) if colour, as
            OpenCV reads it; float images are taken as 0-255 already).

    Returns:
        ndarray (H, W): float64 grey levels.
    """
    img = np.asarray(image)
    if img.ndim == 3:
        img = img[..., :3].astype(np.float64) @ np.array([0.114, 0.587, 0.299])
    elif img.ndim != 2:
        raise InputError(f"expected a 2-D or 3-D image array, got shape {img.shape}")
    if img.dtype == np.uint16:
        return img.astype(np.float64) / 257.0
    return img.astype(np.float64)


def gradient_field(
    shape: tuple[int, int], gradient_frac: float, angle_rad: float
) -> np.ndarray:
    """A linear brightness ramp from 1 down to 1 − ``gradient_frac`` along
    ``angle_rad`` (image x right, y down), spanning the frame exactly.

    Returns:
        ndarray (H, W): multiplicative gain in [1 − gradient_frac, 1].
    """
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    s = x * math.cos(angle_rad) + y * math.sin(angle_rad)
    s = (s - s.min()) / max(s.max() - s.min(), 1e-12)
    return 1.0 - gradient_frac * s


def degrade(
    image: np.ndarray,
    degradation: Degradation,
    rng: np.random.Generator,
    *,
    principal_point=None,
    focal_px: float | None = None,
) -> np.ndarray:
    """Apply ``degradation`` to a clean render.

    Args:
        image (ndarray (H, W) | (H, W, 3|4)): the clean render (8-bit or float
            0-255; colour is converted to grey).
        degradation (Degradation): what to apply.
        rng (numpy.random.Generator): the source of randomness (the gradient's
            direction, then the noise); seed it for reproducible trials.
        principal_point (tuple | None): with a camera, the centre of its CA and
            vignetting (px). Defaults to the image centre.
        focal_px (float | None): with a camera, its focal length (px), for cos⁴
            vignetting and a rolling shutter.

    Returns:
        ndarray (H, W) uint8: the degraded grey image; with a camera, its BGR
        file (uint8 or uint16).
    """
    import cv2

    d = degradation
    if d.camera is not None:
        return _camera_degrade(image, d, rng, principal_point, focal_px)
    img = to_grey_float(image)
    if d.gradient_frac > 0:
        img = img * gradient_field(
            img.shape, d.gradient_frac, rng.uniform(0.0, 2.0 * math.pi)
        )
    if d.blur_px > 0:
        img = cv2.GaussianBlur(
            img,
            (0, 0),
            sigmaX=d.blur_px,
            sigmaY=d.blur_px,
            borderType=cv2.BORDER_REFLECT,
        )
    if d.noise_frac > 0:
        img = img + rng.normal(0.0, 255.0 * d.noise_frac, size=img.shape)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if d.jpeg_quality is not None:
        ok, buf = cv2.imencode(
            ".jpg", out, [int(cv2.IMWRITE_JPEG_QUALITY), int(d.jpeg_quality)]
        )
        if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
            raise InputError("JPEG encoding failed")
        out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return out


def _camera_degrade(image, d: Degradation, rng, principal_point, focal_px):
    """:func:`degrade` with a camera: the gradient and the blur on the linear
    light, then the camera's chain."""
    import cv2

    lin = linear_grey(image)
    h, w = lin.shape
    pp = principal_point if principal_point is not None else ((w - 1) / 2, (h - 1) / 2)
    if d.gradient_frac > 0:
        lin = lin * gradient_field(
            lin.shape, d.gradient_frac, rng.uniform(0.0, 2.0 * math.pi)
        ).astype(np.float32)
    if d.blur_px > 0:
        lin = cv2.GaussianBlur(
            lin, (0, 0), d.blur_px, d.blur_px, borderType=cv2.BORDER_REFLECT
        )
    return camera_from_render(lin, d.camera, rng, pp=pp, f_px=focal_px, linear=True)


def trial_rng(seed: int, *keys: int | str) -> np.random.Generator:
    """A generator for one trial, independent of every other (seed, keys) pair.

    Args:
        seed (int): the study's seed.
        *keys (int | str): e.g. the condition's index and the trial number.

    Returns:
        numpy.random.Generator: a PCG64 generator.
    """
    import zlib

    words = [int(seed)] + [
        k if isinstance(k, int) else zlib.crc32(str(k).encode()) for k in keys
    ]
    return np.random.default_rng(np.random.SeedSequence(words))


def aperture_samples(n: int) -> np.ndarray:
    """``n`` points spread evenly over the unit disc (Vogel's sunflower spiral),
    (n, 2): the aperture positions of :func:`defocus_aperture`."""
    k = np.arange(int(n)) + 0.5
    r = np.sqrt(k / n)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def defocus_aperture(
    linear: np.ndarray,
    radius_plane: tuple[float, float, float],
    *,
    samples: int | None = None,
    second_moment: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """A planar scene seen through a lens with depth of field, as a ray tracer
    sees it: the mean over the aperture of the pinhole image seen from each
    aperture point.

    A ray from aperture point a (unit disc) to the focus plane through pixel q
    meets a plane whose pinhole image point y has blur radius R(y) (signed:
    negative before the focus) where q = y + R(y) a. For a plane R is affine in
    the pixel coordinates, R = r0 + gx x + gy y, so each aperture point sees the
    sharp image through the affine map y -> y + R(y) a. (Scattering every pixel
    over a uniform disc of its own radius is not the same: it misses the
    Jacobian of that map, which makes a blurred stroke's profile lopsided and
    moves its centroid by R (∂R/∂n) / 4.)

    Args:
        linear (ndarray (H, W)): the sharp (pinhole) image in linear light.
        radius_plane (tuple): (r0, gx, gy) of the signed blur radius R (px).
        samples (int | None): aperture points. Defaults to about one per px² of
            the largest blur disc (at least 16).
        second_moment (bool): also return the mean of the squared light over the
            aperture (for a path tracer's per-pixel variance). Defaults to False.

    Returns:
        ndarray (H, W) float32, or (mean, mean of squares) if ``second_moment``.
    """
    import cv2

    img = np.asarray(linear, np.float32)
    H, W = img.shape
    r0, gx, gy = (float(v) for v in radius_plane)
    corners = [r0 + gx * x + gy * y for x in (0, W - 1) for y in (0, H - 1)]
    rmax = max(abs(c) for c in corners)
    n = int(samples or max(16, math.ceil(math.pi * rmax * rmax)))
    acc = np.zeros_like(img)
    acc2 = np.zeros_like(img) if second_moment else None
    sq = img * img if second_moment else None
    for ax, ay in aperture_samples(n):
        # q = (I + a g^T) y + r0 a
        M = np.array(
            [[1.0 + ax * gx, ax * gy, r0 * ax], [ay * gx, 1.0 + ay * gy, r0 * ay]]
        )
        acc += cv2.warpAffine(
            img, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        if acc2 is not None:
            acc2 += cv2.warpAffine(
                sq, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
    if acc2 is None:
        return acc / n
    return acc / n, acc2 / n
