"""A colour camera's image-formation chain, seeded (numpy / OpenCV): what turns the
light in front of the lens into the file a camera writes.

:class:`CameraPipeline` holds every parameter (each step is off at its default)
and :func:`camera_image` applies them to linear RGB radiance with one random
generator, in the physical order:

1. **lens**: lateral chromatic aberration, red and blue magnified about the
   principal point by 1 + ``ca_red`` and 1 + ``ca_blue`` relative to green
   (:func:`lateral_ca`; green is never resampled, so green's focal length is the
   camera's); vignetting, cos⁴ of the field angle or a polynomial in r²;
2. **motion**: a rolling shutter, row y exposed at t(y) while the camera turns
   (and moves) (:func:`rolling_shutter`; the middle row is the reference pose);
3. **sensor**: a Bayer mosaic in any of the four orders (sensor naming, the
   top-left 2×2 block read row by row: RGGB, BGGR, GRBG, GBRG), Poisson shot
   noise from the full well and Gaussian read noise (electrons), the ADC;
4. **ISP**: white balance on the raw mosaic, OpenCV's demosaic (bilinear,
   edge-aware or VNG; :func:`bayer_code` maps the sensor order to OpenCV's
   names), an optional 3×3 colour matrix, the sRGB curve, an unsharp mask (on
   every channel or on luma only), 8 or 16 bit, JPEG (4:2:0 or 4:4:4).

The result is BGR as OpenCV writes and reads it. :func:`camera_from_render` starts
from a grey render (a Blender render written as RGB with equal channels, or a
synthetic one): its linear light times the backlight's colour is the radiance.

OpenCV's Bayer codes are named by the second row's second and third pixels, so
the sensor's RGGB is ``COLOR_BayerBG2BGR`` (OpenCV 4.5+ also has the sensor-named
alias ``COLOR_BayerRGGB2BGR``, the same code). Bilinear and edge-aware take 8 and
16 bit; VNG takes 8 bit only, so with VNG the linear mosaic is quantised to 8 bit
(as a camera with an 8-bit raw path would).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..core import InputError

__all__ = [
    "BAYER_ORDERS",
    "CAMERA_PRESETS",
    "DEMOSAICS",
    "CameraPipeline",
    "CameraRanges",
    "RollingShutter",
    "bayer_code",
    "camera_from_render",
    "camera_image",
    "cfa_masks",
    "lateral_ca",
    "linear_grey",
    "parse_camera",
    "random_camera",
    "rolling_shutter",
    "vignetting_gain",
]

#: Sensor order (top-left 2×2, row-major) -> OpenCV's classic code stem.
_CV_STEM = {"RGGB": "BG", "BGGR": "RG", "GRBG": "GB", "GBRG": "GR"}
BAYER_ORDERS = tuple(_CV_STEM)
DEMOSAICS = ("bilinear", "ea", "vng")
_CV_SUFFIX = {"bilinear": "", "ea": "_EA", "vng": "_VNG"}


def bayer_code(order: str, demosaic: str = "bilinear") -> int:
    """The ``cv2.cvtColor`` code that demosaics a sensor ``order`` (RGGB, BGGR,
    GRBG, GBRG) with ``demosaic`` (bilinear, ea, vng) into BGR: OpenCV's classic
    names, which every 4.x and 5.x build has.

    Raises:
        InputError: an unknown order or method.
    """
    import cv2

    if order not in _CV_STEM:
        raise InputError(f"Bayer order must be one of {', '.join(BAYER_ORDERS)}")
    if demosaic not in _CV_SUFFIX:
        raise InputError(f"demosaic must be one of {', '.join(DEMOSAICS)}")
    return int(getattr(cv2, f"COLOR_Bayer{_CV_STEM[order]}2BGR{_CV_SUFFIX[demosaic]}"))


def cfa_masks(shape: tuple[int, int], order: str) -> np.ndarray:
    """(3, H, W) bool: which pixels carry R, G and B under a sensor ``order``."""
    H, W = shape
    m = np.zeros((3, H, W), bool)
    for k, ch in enumerate(order):
        dy, dx = divmod(k, 2)
        m["RGB".index(ch), dy::2, dx::2] = True
    return m


@dataclass(frozen=True)
class RollingShutter:
    """Camera motion while one frame is read out (camera frame: x right, y down,
    z forward).

    Attributes:
        readout_s (float): time from the first row to the last (s).
        omega_rad_s (tuple[float, float, float]): angular velocity about x, y, z
            (rad/s): about x tilts, about y pans, about z rolls.
        velocity_mm_s (tuple[float, float, float]): linear velocity (mm/s); needs
            ``plane``.
        plane (tuple | None): ((nx, ny, nz), d) of the scene plane n·X = d in the
            middle row's camera frame (mm), for the translation. Defaults to None
            (rotation only).
    """

    readout_s: float = 0.0
    omega_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_mm_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    plane: tuple | None = None


@dataclass(frozen=True)
class CameraPipeline:
    """Every parameter of the chain (:func:`camera_image`); each step is off at its
    default, so ``CameraPipeline()`` is an ideal colour camera (sRGB, 8 bit).

    Attributes:
        backlight_rgb (tuple): the backlight's colour in linear RGB (the plate's
            light); the white balance makes it neutral again. Defaults to white.
        ca_red (float): red's magnification about the principal point relative
            to green, less 1 (0.001 = 0.1 %: r·0.001 px at radius r). Defaults to 0.
        ca_blue (float): blue's. Defaults to 0.
        vignetting (str | None): None, ``"cos4"`` (cos⁴ of the field angle; needs
            the focal length) or ``"poly"`` (gain 1 + v2 ρ² + v4 ρ⁴ with ρ the
            radius over the farthest corner's). Defaults to None.
        vignetting_poly (tuple[float, float]): (v2, v4). Defaults to (-0.3, 0).
        rolling (RollingShutter | None): camera motion during the readout.
        bayer (str | None): the sensor's colour filter order (RGGB, BGGR, GRBG,
            GBRG), or None: every pixel sees R, G and B. Defaults to None.
        full_well_e (float | None): electrons at linear 1.0 (Poisson shot noise);
            None: no noise. Defaults to None.
        read_noise_e (float): Gaussian read noise (electrons). Defaults to 0.
        adc_bits (int): the raw's bits (8-16). Defaults to 12.
        demosaic (str): ``bilinear``, ``ea`` (OpenCV's edge-aware) or ``vng``.
            Defaults to bilinear.
        white_balance (bool): gains on the raw mosaic that make the backlight
            neutral. Defaults to True.
        ccm (tuple | None): a 3×3 camera→sRGB matrix (rows sum to 1) in RGB.
            Defaults to None.
        gamma (str | None): ``"srgb"`` or None (linear output). Defaults to sRGB.
        sharpen_sigma (float): the unsharp mask's Gaussian σ (px). Defaults to 0.
        sharpen_amount (float): its amount a: I + a (I − G_σ * I). Defaults to 0.
        sharpen_on (str): ``"rgb"`` (each channel) or ``"luma"`` (Y only).
            Defaults to rgb.
        out_bits (int): 8 or 16. Defaults to 8.
        jpeg_quality (int | None): JPEG quality 1-100 (8 bit only). Defaults to
            None (lossless).
        jpeg_sampling (str): ``"420"`` (OpenCV's default) or ``"444"``.
    """

    backlight_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ca_red: float = 0.0
    ca_blue: float = 0.0
    vignetting: str | None = None
    vignetting_poly: tuple[float, float] = (-0.3, 0.0)
    rolling: RollingShutter | None = None
    bayer: str | None = None
    full_well_e: float | None = None
    read_noise_e: float = 0.0
    adc_bits: int = 12
    demosaic: str = "bilinear"
    white_balance: bool = True
    ccm: tuple | None = None
    gamma: str | None = "srgb"
    sharpen_sigma: float = 0.0
    sharpen_amount: float = 0.0
    sharpen_on: str = "rgb"
    out_bits: int = 8
    jpeg_quality: int | None = None
    jpeg_sampling: str = "420"

    def __post_init__(self) -> None:
        if self.bayer is not None and self.bayer not in _CV_STEM:
            raise InputError(f"bayer must be one of {', '.join(BAYER_ORDERS)}")
        if self.demosaic not in DEMOSAICS:
            raise InputError(f"demosaic must be one of {', '.join(DEMOSAICS)}")
        if self.vignetting not in (None, "cos4", "poly"):
            raise InputError("vignetting must be cos4, poly or none")
        if self.gamma not in (None, "srgb"):
            raise InputError("gamma must be srgb or none")
        if self.sharpen_on not in ("rgb", "luma"):
            raise InputError("sharpen_on must be rgb or luma")
        if self.out_bits not in (8, 16):
            raise InputError("out_bits must be 8 or 16")
        if not 8 <= int(self.adc_bits) <= 16:
            raise InputError("adc_bits must be in 8..16")
        if self.jpeg_quality is not None:
            if not 1 <= int(self.jpeg_quality) <= 100:
                raise InputError("JPEG quality must be in 1..100")
            if self.out_bits != 8:
                raise InputError("JPEG is 8 bit: out_bits must be 8")
        if self.jpeg_sampling not in ("420", "444"):
            raise InputError("jpeg_sampling must be 420 or 444")
        for name in ("ca_red", "ca_blue"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and abs(v) < 0.05):
                raise InputError(f"{name} must be a magnification below 5 %")
        if self.full_well_e is not None and not float(self.full_well_e) > 0:
            raise InputError("full_well_e must be positive")
        for name in ("read_noise_e", "sharpen_sigma", "sharpen_amount"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a non-negative number")
        if any(not float(v) > 0 for v in self.backlight_rgb):
            raise InputError("the backlight's colour must be positive")

    @property
    def sharpens(self) -> bool:
        """Whether the unsharp mask is on."""
        return self.sharpen_amount > 0 and self.sharpen_sigma > 0

    def label(self) -> str:
        """A short name of the steps that are on, e.g. ``"CA + RGGB/ea + noise"``."""
        parts = []
        if self.ca_red or self.ca_blue:
            parts.append(f"CA r{100 * self.ca_red:+.3g} % b{100 * self.ca_blue:+.3g} %")
        if self.vignetting:
            parts.append(f"vignetting {self.vignetting}")
        if self.rolling is not None and self.rolling.readout_s > 0:
            parts.append("rolling shutter")
        if self.bayer:
            parts.append(f"{self.bayer}/{self.demosaic}")
        if self.full_well_e:
            parts.append(f"noise {self.full_well_e:g} e-")
        if self.ccm is not None:
            parts.append("colour matrix")
        if self.sharpens:
            parts.append(
                f"USM {self.sharpen_sigma:g}/{self.sharpen_amount:g}"
                + (" luma" if self.sharpen_on == "luma" else "")
            )
        if self.jpeg_quality is not None:
            parts.append(f"JPEG {int(self.jpeg_quality)}")
        return " + ".join(parts) or "ideal colour camera"

    def to_dict(self) -> dict:
        """JSON-ready dict (the dataclass fields)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CameraPipeline:
        """The inverse of :meth:`to_dict` (unknown keys are an InputError)."""
        d = dict(d)
        names = set(cls.__dataclass_fields__)
        bad = sorted(set(d) - names)
        if bad:
            raise InputError(f"unknown camera pipeline parameter(s): {', '.join(bad)}")
        if isinstance(d.get("rolling"), dict):
            r = dict(d["rolling"])
            for k in ("omega_rad_s", "velocity_mm_s"):
                if k in r:
                    r[k] = tuple(float(v) for v in r[k])
            d["rolling"] = RollingShutter(**r)
        for k in ("backlight_rgb", "vignetting_poly"):
            if k in d:
                d[k] = tuple(float(v) for v in d[k])
        if d.get("ccm") is not None:
            d["ccm"] = tuple(tuple(float(v) for v in row) for row in d["ccm"])
        return cls(**d)


# ------------------------------------------------------------------- the lens
def scale_about(image: np.ndarray, scale: float, pp) -> np.ndarray:
    """``image`` magnified by ``scale`` about ``pp``: output pixel q samples the
    input at pp + (q − pp) / scale, bilinearly (which reproduces linear
    functions, so every profile's first moment moves exactly with the map; it
    adds a blur of variance d(1 − d) px² at sub-pixel phase d)."""
    import cv2

    if scale == 1.0:
        return image
    H, W = image.shape[:2]
    cx, cy = (float(v) for v in pp)
    M = np.array(
        [[1.0 / scale, 0.0, cx - cx / scale], [0.0, 1.0 / scale, cy - cy / scale]]
    )
    return cv2.warpAffine(
        image,
        M,
        (W, H),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )


def lateral_ca(rgb: np.ndarray, ca_red: float, ca_blue: float, pp) -> np.ndarray:
    """Linear RGB (H, W, 3) with R and B magnified about ``pp`` by 1 + ca relative
    to G (green is left as it is)."""
    out = np.array(rgb, np.float32, copy=True)
    if ca_red:
        out[..., 0] = scale_about(out[..., 0], 1.0 + ca_red, pp)
    if ca_blue:
        out[..., 2] = scale_about(out[..., 2], 1.0 + ca_blue, pp)
    return out


def vignetting_gain(
    shape: tuple[int, int],
    pp,
    *,
    model: str,
    f_px: float | None = None,
    poly: tuple[float, float] = (-0.3, 0.0),
) -> np.ndarray:
    """(H, W) float32 gain: ``"cos4"`` cos⁴ of the field angle (needs ``f_px``), or
    ``"poly"`` 1 + v2 ρ² + v4 ρ⁴, ρ = r / (the farthest corner's radius)."""
    H, W = shape
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    r2 = (x - float(pp[0])) ** 2 + (y - float(pp[1])) ** 2
    if model == "cos4":
        if not f_px:
            raise InputError("cos4 vignetting needs the focal length")
        return (1.0 / (1.0 + r2 / float(f_px) ** 2) ** 2).astype(np.float32)
    rmax2 = max(
        (cx - float(pp[0])) ** 2 + (cy - float(pp[1])) ** 2
        for cx in (0, W - 1)
        for cy in (0, H - 1)
    )
    rn2 = r2 / rmax2
    return (1.0 + poly[0] * rn2 + poly[1] * rn2 * rn2).astype(np.float32)


# ----------------------------------------------------------------- the motion
def rolling_shutter(image: np.ndarray, rs: RollingShutter, f_px: float, pp):
    """The frame a rolling shutter reads while the camera moves: row y is exposed
    at t(y) = (y / (H − 1) − ½) readout, so the middle row is the reference pose
    and the truth is unchanged. At t the camera has turned by R(t) = exp([ω t])
    and moved by c(t) = v t; a point of the plane n·X = d is then at
    Rᵀ (I − c nᵀ / d) X, so the image at t is H_t = K Rᵀ (I − c nᵀ / d) K⁻¹ of the
    reference image, and output pixel (x, y) samples it at H_t(y)⁻¹ (x, y):
    one bilinear remap (exact for rotation; for translation, exact for the
    plane)."""
    import cv2

    H, W = image.shape[:2]
    if rs.readout_s == 0:
        return image
    K = np.array([[f_px, 0, pp[0]], [0, f_px, pp[1]], [0, 0, 1.0]], float)
    Ki = np.linalg.inv(K)
    om = np.asarray(rs.omega_rad_s, float)
    v = np.asarray(rs.velocity_mm_s, float)
    translate = rs.plane is not None and bool(np.any(v))
    if translate:
        n, d = np.asarray(rs.plane[0], float), float(rs.plane[1])
    xs = np.arange(W, dtype=np.float64)
    mx = np.empty((H, W), np.float32)
    my = np.empty((H, W), np.float32)
    for y in range(H):
        t = (y / max(H - 1, 1) - 0.5) * rs.readout_s
        A = cv2.Rodrigues((om * t).reshape(3, 1))[0].T
        if translate:
            A = A @ (np.eye(3) - np.outer(v * t, n) / d)
        Hinv = np.linalg.inv(K @ A @ Ki)
        q = Hinv @ np.stack([xs, np.full(W, float(y)), np.ones(W)])
        mx[y] = q[0] / q[2]
        my[y] = q[1] / q[2]
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


# ----------------------------------------------------------------- the sensor
def _mosaic_noise(rgb: np.ndarray, p: CameraPipeline, rng) -> np.ndarray:
    """Linear RGB (H, W, 3) -> the raw in DN (float64, 0 .. 2^adc_bits − 1): the
    colour filter (when ``bayer``), Poisson(light × full well) + N(0, read
    noise) electrons, the ADC (clip and round)."""
    H, W = rgb.shape[:2]
    if p.bayer is None:
        light = rgb
    else:
        m = cfa_masks((H, W), p.bayer)
        light = np.zeros((H, W), np.float32)
        for c in range(3):
            light[m[c]] = rgb[..., c][m[c]]
    light = np.clip(light, 0.0, None).astype(np.float64)
    full = 2 ** int(p.adc_bits) - 1
    if p.full_well_e is not None:
        e = rng.poisson(light * float(p.full_well_e)).astype(np.float64)
        if p.read_noise_e > 0:
            e += rng.normal(0.0, float(p.read_noise_e), e.shape)
        dn = e / float(p.full_well_e) * full
    else:
        dn = light * full
    return np.clip(np.rint(dn), 0, full)


def _white_balance_gains(p: CameraPipeline) -> np.ndarray:
    """RGB gains that make the backlight neutral (green's gain 1)."""
    b = np.asarray(p.backlight_rgb, float)
    return b[1] / b if p.white_balance else np.ones(3)


def _demosaic(raw_dn: np.ndarray, p: CameraPipeline) -> np.ndarray:
    """The raw (H, W) in DN -> linear RGB float32 in [0, 1], white balanced on
    the raw, demosaiced by OpenCV (16 bit, or 8 bit for VNG)."""
    import cv2

    v = raw_dn / (2 ** int(p.adc_bits) - 1)
    if p.white_balance:
        g = _white_balance_gains(p)
        m = cfa_masks(raw_dn.shape, p.bayer)
        for c in range(3):
            v[m[c]] *= g[c]
    v = np.clip(v, 0.0, 1.0)
    scale = 255.0 if p.demosaic == "vng" else 65535.0
    raw = np.rint(v * scale).astype(np.uint8 if p.demosaic == "vng" else np.uint16)
    bgr = cv2.cvtColor(raw, bayer_code(p.bayer, p.demosaic))
    return np.ascontiguousarray(bgr[..., ::-1], dtype=np.float32) / np.float32(scale)


# -------------------------------------------------------------------- the ISP
def unsharp(img: np.ndarray, sigma: float, amount: float) -> np.ndarray:
    """img + amount (img − G_σ * img) on float data (no clipping here)."""
    import cv2

    blur = cv2.GaussianBlur(img, (0, 0), sigma, sigma, borderType=cv2.BORDER_REFLECT)
    return img + amount * (img - blur)


def _srgb_encode(v: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(v, np.float32), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055).astype(
        np.float32
    )


def _sharpen(img: np.ndarray, p: CameraPipeline) -> np.ndarray:
    """The unsharp mask on every channel, or on BT.601 luma only (chroma kept)."""
    if p.sharpen_on == "rgb":
        return unsharp(img, p.sharpen_sigma, p.sharpen_amount)
    y = img @ np.array([0.299, 0.587, 0.114], np.float32)
    dy = unsharp(y, p.sharpen_sigma, p.sharpen_amount) - y
    return img + dy[..., None]


def _encode(img: np.ndarray, p: CameraPipeline) -> np.ndarray:
    """RGB float in [0, 1] -> BGR uint8/uint16, then JPEG in memory."""
    import cv2

    full = 255 if p.out_bits == 8 else 65535
    out = np.rint(np.clip(img, 0.0, 1.0) * full).astype(
        np.uint8 if p.out_bits == 8 else np.uint16
    )
    bgr = np.ascontiguousarray(out[..., ::-1])
    if p.jpeg_quality is None:
        return bgr
    buf = np.frombuffer(jpeg_bytes(bgr, p), np.uint8)
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


def jpeg_bytes(bgr: np.ndarray, p: CameraPipeline) -> bytes:
    """The JPEG file a camera writes of its 8-bit BGR image: ``p``'s quality and
    chroma sampling (what :func:`camera_image` decodes again; a file keeps the
    header that says how its chroma was stored)."""
    import cv2

    if p.jpeg_quality is None:
        raise InputError("the camera writes no JPEG (jpeg_quality is None)")
    params = [int(cv2.IMWRITE_JPEG_QUALITY), int(p.jpeg_quality)]
    if p.jpeg_sampling == "444":
        params += [
            int(cv2.IMWRITE_JPEG_SAMPLING_FACTOR),
            int(cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444),
        ]
    ok, buf = cv2.imencode(".jpg", bgr, params)
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
        raise InputError("JPEG encoding failed")
    return buf.tobytes()


def camera_image(
    radiance_rgb: np.ndarray,
    p: CameraPipeline,
    rng: np.random.Generator,
    *,
    pp,
    f_px: float | None = None,
) -> np.ndarray:
    """The chain on linear RGB radiance.

    Args:
        radiance_rgb (ndarray (H, W, 3)): linear light, RGB, 1 = the full well.
        p (CameraPipeline): the camera.
        rng (numpy.random.Generator): the one source of randomness (shot noise,
            then read noise); seed it for reproducible trials.
        pp (tuple[float, float]): the principal point (px), the centre of the
            CA and the vignetting.
        f_px (float | None): the focal length (px), for cos⁴ vignetting and the
            rolling shutter.

    Returns:
        ndarray (H, W, 3) uint8 or uint16: BGR, as OpenCV reads a camera's file.
    """
    img = np.asarray(radiance_rgb, np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"expected linear RGB (H, W, 3), got shape {img.shape}")
    if p.ca_red or p.ca_blue:
        img = lateral_ca(img, p.ca_red, p.ca_blue, pp)
    if p.vignetting:
        gain = vignetting_gain(
            img.shape[:2], pp, model=p.vignetting, f_px=f_px, poly=p.vignetting_poly
        )
        img = img * gain[..., None]
    if p.rolling is not None and p.rolling.readout_s > 0:
        if not f_px:
            raise InputError("a rolling shutter needs the focal length")
        img = rolling_shutter(img, p.rolling, f_px, pp)
    raw = _mosaic_noise(img, p, rng)
    if p.bayer is not None:
        img = _demosaic(raw, p)
    else:
        lin = raw / (2 ** int(p.adc_bits) - 1) * _white_balance_gains(p)[None, None, :]
        img = np.clip(lin, 0.0, 1.0).astype(np.float32)
    if p.ccm is not None:
        img = np.clip(img @ np.asarray(p.ccm, np.float32).T, 0.0, 1.0)
    if p.gamma == "srgb":
        img = _srgb_encode(img)
    if p.sharpens:
        img = _sharpen(img, p)
    return _encode(img, p)


def linear_grey(render: np.ndarray) -> np.ndarray:
    """A render's linear light (H, W) float32 in [0, 1]: grey or BGR(A) with equal
    channels (Blender's RGB PNGs), 8 or 16 bit, sRGB-encoded (Blender's Standard
    view transform), or float (taken as linear already)."""
    img = np.asarray(render)
    if img.ndim == 3:
        img = img[..., 1]
    if img.dtype == np.uint8:
        v = img.astype(np.float32) / 255.0
    elif img.dtype == np.uint16:
        v = img.astype(np.float32) / 65535.0
    else:
        return np.clip(img.astype(np.float32), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(
        np.float32
    )


def camera_from_render(
    render: np.ndarray,
    p: CameraPipeline,
    rng: np.random.Generator,
    *,
    pp,
    f_px: float | None = None,
    linear: bool = False,
) -> np.ndarray:
    """:func:`camera_image` of a grey render of the backlit plate: its linear
    light (:func:`linear_grey`, or the array itself with ``linear``) times the
    backlight's colour. The render's own sampling noise stays in it."""
    lin = np.asarray(render, np.float32) if linear else linear_grey(render)
    if lin.ndim == 3:
        lin = lin[..., 1]
    radiance = lin[..., None] * np.asarray(p.backlight_rgb, np.float32)[None, None, :]
    return camera_image(radiance, p, rng, pp=pp, f_px=f_px)


@dataclass(frozen=True)
class CameraRanges:
    """The ranges :func:`random_camera` draws from (uniform unless said).

    Attributes:
        ca (tuple[float, float]): |ca_red| and |ca_blue|, each with a random sign.
        full_well_e (tuple[float, float]): log-uniform.
        read_noise_e (tuple[float, float]): read noise.
        sharpen_sigma (tuple[float, float]): the unsharp mask's σ.
        sharpen_amount (tuple[float, float]): its amount.
        sharpen_p (float): the chance that a camera sharpens.
        jpeg_quality (tuple[int, int]): JPEG quality (inclusive).
        jpeg_p (float): the chance that it writes JPEG (else PNG/TIFF, 8 or 16 bit).
        vignetting_poly (tuple[float, float]): v2 of a polynomial falloff.
        demosaics (tuple[str, ...]): the demosaics drawn from.
    """

    ca: tuple[float, float] = (0.0005, 0.002)
    full_well_e: tuple[float, float] = (1000.0, 50000.0)
    read_noise_e: tuple[float, float] = (1.0, 5.0)
    sharpen_sigma: tuple[float, float] = (0.5, 1.5)
    sharpen_amount: tuple[float, float] = (0.3, 1.0)
    sharpen_p: float = 0.5
    jpeg_quality: tuple[int, int] = (80, 97)
    jpeg_p: float = 0.6
    vignetting_poly: tuple[float, float] = (-0.4, -0.05)
    demosaics: tuple[str, ...] = DEMOSAICS


def random_camera(
    rng: np.random.Generator, ranges: CameraRanges | None = None, **fixed
) -> CameraPipeline:
    """A camera drawn at random from ``ranges``: lateral CA of random size and
    sign, vignetting (cos⁴ or a polynomial), a tinted backlight, a random Bayer
    order and demosaic, Poisson-Gaussian noise, sharpening or not, JPEG or a
    lossless 8/16-bit file; ``fixed`` overrides any field. No colour matrix and no
    rolling shutter (neither is corrected by the calibrator: docs/colour.md)."""
    r = ranges or CameraRanges()
    sign = rng.choice([-1.0, 1.0], size=2)
    ca = sign * rng.uniform(*r.ca, size=2)
    jpeg = bool(rng.random() < r.jpeg_p)
    sharpen = bool(rng.random() < r.sharpen_p)
    vig = str(rng.choice(["cos4", "poly"]))
    kw = {
        "backlight_rgb": tuple(float(v) for v in rng.uniform(0.85, 1.0, 3)),
        "ca_red": float(ca[0]),
        "ca_blue": float(ca[1]),
        "vignetting": vig,
        "vignetting_poly": (float(rng.uniform(*r.vignetting_poly)), 0.0),
        "bayer": str(rng.choice(BAYER_ORDERS)),
        "demosaic": str(rng.choice(r.demosaics)),
        "full_well_e": float(math.exp(rng.uniform(*np.log(r.full_well_e)))),
        "read_noise_e": float(rng.uniform(*r.read_noise_e)),
        "sharpen_sigma": float(rng.uniform(*r.sharpen_sigma)) if sharpen else 0.0,
        "sharpen_amount": float(rng.uniform(*r.sharpen_amount)) if sharpen else 0.0,
        "jpeg_quality": int(rng.integers(r.jpeg_quality[0], r.jpeg_quality[1] + 1))
        if jpeg
        else None,
        "out_bits": 8 if jpeg or rng.random() < 0.5 else 16,
    }
    kw.update(fixed)
    return CameraPipeline(**kw)


#: The named starting points of :func:`parse_camera`: a lossless colour camera
#: with lateral CA (0.15 % red, 0.1 % blue: about 1.1 and 0.7 px at the corners of
#: 1280×720), cos⁴ vignetting, an RGGB mosaic, OpenCV's edge-aware demosaic and
#: the noise of a 15 000 e⁻ full well with 3 e⁻ of read noise; ``phone`` adds the
#: unsharp mask and JPEG a phone applies.
CAMERA_PRESETS = {
    "default": {
        "ca_red": 0.0015,
        "ca_blue": 0.0010,
        "vignetting": "cos4",
        "bayer": "RGGB",
        "demosaic": "ea",
        "full_well_e": 15000.0,
        "read_noise_e": 3.0,
    },
    "phone": {
        "ca_red": 0.0015,
        "ca_blue": 0.0010,
        "vignetting": "cos4",
        "bayer": "RGGB",
        "demosaic": "ea",
        "full_well_e": 6000.0,
        "read_noise_e": 2.5,
        "sharpen_sigma": 1.0,
        "sharpen_amount": 0.6,
        "jpeg_quality": 92,
    },
    "ideal": {},
}


def _value(key: str, text: str):
    """One ``key=value`` of :func:`parse_camera`, typed by the field."""
    t = text.strip()
    if t.lower() in ("none", "null", "off", ""):
        return None
    if key in ("bayer",):
        return t.upper()
    if key in ("demosaic", "vignetting", "gamma", "sharpen_on", "jpeg_sampling"):
        return t.lower()
    if key in ("jpeg_quality", "out_bits", "adc_bits"):
        return int(float(t))
    if key == "white_balance":
        return t.lower() in ("1", "true", "yes", "on")
    if key in ("backlight_rgb", "vignetting_poly"):
        return tuple(float(v) for v in t.split(":"))
    return float(t)


def parse_camera(spec: str) -> CameraPipeline:
    """A camera from text: a preset (:data:`CAMERA_PRESETS`: ``default``,
    ``phone``, ``ideal``), optionally followed by ``key=value`` overrides of
    :class:`CameraPipeline`'s fields, comma-separated (``default,jpeg_quality=90,
    demosaic=vng``; a tuple's values separated by ``:``, e.g.
    ``backlight_rgb=1:0.95:0.8``). Text without a preset starts from
    ``default``.

    Raises:
        InputError: an unknown preset or field, or a bad value.
    """
    parts = [p.strip() for p in str(spec).split(",") if p.strip()]
    base = "default"
    if parts and "=" not in parts[0]:
        base = parts.pop(0).lower()
    if base not in CAMERA_PRESETS:
        raise InputError(
            f"unknown camera pipeline {base!r} (presets: "
            f"{', '.join(CAMERA_PRESETS)}; or key=value,...)"
        )
    kw = dict(CAMERA_PRESETS[base])
    fields = set(CameraPipeline.__dataclass_fields__) - {"rolling", "ccm"}
    for p in parts:
        if "=" not in p:
            raise InputError(f"camera pipeline: expected key=value, got {p!r}")
        k, v = (x.strip() for x in p.split("=", 1))
        if k not in fields:
            raise InputError(
                f"camera pipeline: unknown parameter {k!r} (one of "
                f"{', '.join(sorted(fields))})"
            )
        try:
            kw[k] = _value(k, v)
        except ValueError as exc:
            raise InputError(f"camera pipeline: bad value for {k}: {v!r}") from exc
    return CameraPipeline(**kw)
