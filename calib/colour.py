"""A colour photo, green first (issue 24; docs/colour.md).

A camera's lens magnifies red, green and blue slightly differently (lateral
chromatic aberration), so the grey image's lines, a mix of the three, sit where
no single colour's do, and its f is biased by 0.299 a_r + 0.114 a_b (a_c the
channel's magnification relative to green). The calibrator therefore fits one
plane fully, green by default (:func:`load_view`): the densest in a Bayer
mosaic, and, once re-interpolated from the sensor's own green sites
(:func:`.grid.green_phase`, :func:`.grid.regreen`), free of the red and blue a
demosaic like VNG mixes in. The other planes are then measured on the lines
already found (:func:`colour_report`): each line's offset in them, fitted as a
magnification about the principal point, gives their f, f_c = f_g (1 + a_c), and
the lateral CA.

A grey image, and a colour one whose channels agree (:func:`.core.split_image`:
every Blender render written as RGB), takes the grey path exactly as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .core import to_grey
from .grid import (
    TRACE_THRESHOLD,
    ColourInput,
    Magnification,
    RidgeLine,
    channel_offsets,
    colour_view,
    estimate_unsharp,
    fit_magnification,
    mean_of_four,
    regreen,
)
from .options import Channel, ImageOptions

__all__ = [
    "ColourInput",
    "ColourReport",
    "chroma_allowance",
    "colour_report",
    "joint_colour",
    "load_view",
    "never_jpeg",
    "plane_report",
    "sites_allowance",
]

#: The planes' order in :func:`.core.split_image` (OpenCV's BGR).
_INDEX = {"b": 0, "g": 1, "r": 2}
#: The sensor orders whose green sits where x + y is even (phase 0) or odd (1).
_ORDERS = {0: ("GRBG", "GBRG"), 1: ("RGGB", "BGGR")}
#: The larger-CA rule (green's sites not found) corrects f only when the
#: chosen green's magnification is this many standard errors from 0.
_RULE_SIGMAS = 3.0
#: :func:`chroma_allowance`'s bound on the shift of green's f by a JPEG's
#: subsampled chroma, per unit of |a_r| + |a_b|: this much at the finest
#: quantisation, and this much more per unit of the chroma table's scale.
CHROMA_LEAK_FLOOR = 0.005
CHROMA_LEAK_PER_SCALE = 0.08
#: :func:`sites_allowance`: the largest amount a camera's sharpening applies
#: (the issue's range is 0.5-1; a fit beyond it is taken as 1), and the largest
#: mask variance a σ² that is a camera's (σ 1.5 px at amount 1 is 2.25 px²; an
#: unsharpened VNG demosaic's strokes can run the fit to 6 px²).
MAX_SHARPEN_AMOUNT = 1.0
MAX_MASK_VARIANCE_PX2 = 3.0
#: ... and the fraction of σ below which the largest sites allowance is not
#: looked for (0.3: under 4.4 % of σ in quadrature).
SITES_NEGLIGIBLE = 0.3


def load_view(
    image, options: ImageOptions | None = None
) -> tuple[np.ndarray, ColourInput | None]:
    """The image as the grey array the stages read, and its colour planes
    (:func:`.grid.colour_view` with the image options' channel and green sites).

    A grey image, a colour one whose channels agree, or ``channel="luma"`` on a
    grey one: :func:`.core.load_image`'s grey, bit for bit, and None. A colour
    image: the chosen plane (``auto``: green, re-interpolated from its own sites
    when they are found), as float32 in [0, 1], and its :class:`ColourInput`.

    Raises:
        InputError: an unreadable image or a bad option.
    """
    o = (options or ImageOptions()).check()
    return colour_view(image, o.channel.value, green_sites=o.green_sites)


@dataclass(frozen=True)
class ColourReport:
    """f per channel and the lateral chromatic aberration it implies.

    Attributes:
        channel (str): the plane calibrated (``g``, ``r``, ``b``, ``luma``).
        focal_length_px_by_channel (dict[str, float]): f of r, g and b (px); the
            calibrated plane's is the calibration's f.
        std_px_by_channel (dict[str, float]): their σ.
        lateral_ca (dict[str, Magnification | None]): r's and b's magnification
            relative to green (``scale`` 0.001: 0.1 % larger), None where it
            could not be measured.
        corner_px (float): the distance from the principal point to the
            farthest corner (px): a scale's shift there is scale × corner_px.
        green_sites (dict): how green was taken (the sensor's green sites found
            or not, the orders that put green there, what was done).
        method (str): how the other planes were measured.
        correction (float): a relative correction of green's f by the larger-CA
            rule (0: none); the calibration's f is then f (1 + correction).
        correction_std (float): its standard error.
        chroma_std (float): the relative σ a JPEG's subsampled chroma adds to
            f (:func:`chroma_allowance`; 0: none), in ``std_px_by_channel``.
        jpeg (dict | None): the JPEG file's chroma subsampling and quantisation
            scale (:class:`.core.JpegChroma`), None for any other input.
        sites_std (float): the relative σ a sharpening after the demosaic adds
            to green rebuilt from its sites (:func:`sites_allowance`; 0: none).
        sharpening_amount (float): that mask's amount as found (0: none).
        ridge_weights (str): the weights the plane's lines were found with
            (``signed`` on a photo that was never a JPEG by default:
            :class:`.options.RidgeWeights`).
    """

    channel: str
    focal_length_px_by_channel: dict[str, float]
    std_px_by_channel: dict[str, float]
    lateral_ca: dict[str, Magnification | None]
    corner_px: float
    green_sites: dict = field(default_factory=dict)
    method: str = "offsets of the other planes' strokes from the lines"
    correction: float = 0.0
    correction_std: float = 0.0
    chroma_std: float = 0.0
    jpeg: dict | None = None
    ridge_weights: str = "clipped"
    sites_std: float = 0.0
    sharpening_amount: float = 0.0

    def to_dict(self) -> dict:
        """The ``--json`` keys it adds (plain floats)."""
        ca = {"reference": "g"}
        for c, m in self.lateral_ca.items():
            ca[c] = None if m is None else _ca_dict(m, self.corner_px)
        return {
            "channel": self.channel,
            "focal_length_px_by_channel": {
                c: _num(v) for c, v in self.focal_length_px_by_channel.items()
            },
            "std_px_by_channel": {
                c: _num(v) for c, v in self.std_px_by_channel.items()
            },
            "lateral_ca": ca,
            "colour": {
                "method": self.method,
                "green_sites": self.green_sites,
                "correction": float(self.correction),
                "correction_std": float(self.correction_std),
                "chroma_std": float(self.chroma_std),
                "jpeg": self.jpeg,
                "ridge_weights": self.ridge_weights,
                "sites_std": float(self.sites_std),
                "sharpening_amount": float(self.sharpening_amount),
            },
        }

    def summary(self) -> str:
        """One line: the channel and the lateral CA (the text report)."""
        name = {"g": "green", "r": "red", "b": "blue", "luma": "luma"}[self.channel]
        parts = []
        for c in ("r", "b"):
            m = self.lateral_ca.get(c)
            if m is None:
                continue
            parts.append(
                f"{'red' if c == 'r' else 'blue'} {100 * m.scale:+.4f} % "
                f"± {100 * m.std:.4f} ({m.scale * self.corner_px:+.2f} px at the "
                "corner)"
            )
        ca = "; lateral CA vs green: " + ", ".join(parts) if parts else ""
        return f"{name} channel{ca}"


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _ca_dict(m: Magnification, corner_px: float) -> dict:
    return {
        "scale": m.scale,
        "std": m.std,
        "percent": 100 * m.scale,
        "corner_px": m.scale * corner_px,
        "shift_px": list(m.shift_px),
        "n_lines": m.n_lines,
        "rms_px": m.rms_px,
    }


def _float_plane(p: np.ndarray) -> np.ndarray:
    return to_grey(p)


def _green_sites(colour: ColourInput) -> dict:
    ph = colour.phase
    out: dict = {"searched": colour.channel == "g" and colour.green_sites}
    if ph is not None:
        out.update(
            phase=ph.phase,
            ratio=ph.ratio,
            orders=list(_ORDERS[ph.phase]) if ph.phase is not None else None,
        )
    out["used"] = (
        "green from its own sites"
        if colour.regreened
        else ("the demosaic's green" if colour.channel == "g" else "-")
    )
    return out


def colour_report(
    colour: ColourInput,
    reference: np.ndarray,
    families,
    focal_px: float,
    std_px: float,
    principal_point,
    *,
    half_window_px: int = 6,
) -> ColourReport:
    """The other planes measured on the calibrated plane's fitted lines.

    Args:
        colour (ColourInput): :func:`load_view`'s planes.
        reference (ndarray (H, W) float32): the plane the lines were fitted on.
        families (pair of list[RidgeLine]): the lines f came from.
        focal_px (float): the calibrated plane's f.
        std_px (float): its σ.
        principal_point (tuple[float, float]): px.
        half_window_px (int): the profiles' half-length (the refinement's).

    Returns:
        ColourReport: with f_c = f (1 + a_c) for every other plane and the CA
        relative to green.
    """
    lines: list[RidgeLine] = [ln for fam in families for ln in fam]
    ch = Channel(colour.channel)
    names = [c for c in ("r", "g", "b") if c != ch.value]
    # each plane made when it is measured (one float copy at a time)
    planes = [partial(_float_plane, colour.planes[_INDEX[c]]) for c in names]
    # green's sites not found: the larger-CA rule's candidates
    rule = ch is Channel.GREEN and colour.green_sites and not colour.regreened
    if rule:
        # (the reference is the demosaic's green itself: its mean of four once)
        g = np.asarray(reference, np.float32)
        planes += _both_regreens(g)
        names += ["g0", "g1"]
    if colour.regreened:  # the demosaic's own green, against the rebuilt one
        planes.append(partial(colour.plane, "g"))
        names.append("demosaic")
    off = channel_offsets(
        reference, planes, lines, principal_point, half_window_px=half_window_px
    )
    mags = {
        n: fit_magnification(off.offsets[k], off.rho, off.normal, off.counts)
        for k, n in enumerate(names)
    }
    correction, corr_std, rule_note = 0.0, 0.0, None
    if rule:
        correction, corr_std, rule_note, mags = _larger_ca_rule(mags)
    sites_std, amount = 0.0, 0.0
    if colour.regreened:
        floor = SITES_NEGLIGIBLE * std_px / focal_px
        demosaic = mags.pop("demosaic")
        sites_std, amount = sites_allowance(demosaic, reference, families, floor)
    ref = ch.value
    scale = {ref: 0.0, **{n: (m.scale if m else math.nan) for n, m in mags.items()}}
    sd = {ref: 0.0, **{n: (m.std if m else math.nan) for n, m in mags.items()}}
    ca = _relative_to_green(scale, sd, mags)
    chroma = chroma_allowance(colour, ca)
    f_ref = focal_px * (1.0 + correction)
    std_ref = math.hypot(std_px * (1.0 + correction), focal_px * corr_std)
    std_ref = math.hypot(std_ref, f_ref * math.hypot(chroma, sites_std))
    by, by_std = {}, {}
    for c in ("r", "g", "b"):
        a, sa = scale.get(c, math.nan), sd.get(c, math.nan)
        by[c] = f_ref * (1.0 + a) if c != ref else f_ref
        by_std[c] = math.hypot(std_ref * (1.0 + a), f_ref * sa) if c != ref else std_ref
    H, W = reference.shape
    cx, cy = principal_point
    corner = max(math.hypot(x - cx, y - cy) for x in (0, W - 1) for y in (0, H - 1))
    sites = _green_sites(colour)
    if rule_note:
        sites["used"] = rule_note
    return ColourReport(
        ch.value,
        by,
        by_std,
        ca,
        float(corner),
        sites,
        correction=correction,
        correction_std=corr_std,
        chroma_std=chroma,
        jpeg=None if colour.jpeg is None else colour.jpeg.to_dict(),
        sites_std=sites_std,
        sharpening_amount=amount,
    )


def sites_allowance(
    demosaic: Magnification | None,
    reference: np.ndarray,
    families,
    negligible: float = 0.0,
) -> tuple[float, float]:
    """The relative standard uncertainty of green rebuilt from the sensor's
    sites when the photo was sharpened after its demosaic, and the mask's
    amount as used; (0, 0) when no mask is found.

    At a raw green site an unsharp mask subtracts a a blur of the plane around
    it, where the demosaic's interpolated greens sit: from red and blue too with
    VNG, so the raw sites carry part of the magnification δ that the demosaic's
    own green shows against the rebuilt one (``demosaic``, measured on the
    lines: 10-35·10⁻⁵ of f with VNG and CA of 0.1-0.2 %, about 0 with
    bilinear). On random cameras green's error was -0.16 to -0.49 δ for
    a/(1 + a) of 0.24 to 0.49 (docs/colour.md). The mask is found on the rebuilt
    green (:func:`.grid.estimate_unsharp`): its variance a σ² well, a itself to
    within a factor of two, and a small σ (0.6-0.9 px) runs the fit to its bound
    on a; so the shift is not corrected but sized, |δ| a/(1 + a) as one
    standard deviation, a capped at :data:`MAX_SHARPEN_AMOUNT`. A fit whose
    a σ² exceeds :data:`MAX_MASK_VARIANCE_PX2` is no camera's mask. The mask
    is not looked for (a fit of 0.5-2 s) when the largest allowance, |δ|/2 at
    a = 1, is below ``negligible`` (relative): the calibration passes
    :data:`SITES_NEGLIGIBLE` of its σ/f, which added in quadrature would change
    σ by under 4.4 % (a bilinear or edge-aware demosaic's δ is about 0), nor
    when δ is within 3 of its standard errors of 0 (nothing measured to size).
    """
    if demosaic is None or not math.isfinite(demosaic.scale):
        return 0.0, 0.0
    delta = abs(float(demosaic.scale))
    if delta * MAX_SHARPEN_AMOUNT / 2.0 < negligible:
        return 0.0, 0.0
    if delta < _RULE_SIGMAS * float(demosaic.std):  # δ not told from 0
        return 0.0, 0.0
    mask = estimate_unsharp(reference, families)
    if mask is None or mask.variance_px2 > MAX_MASK_VARIANCE_PX2:
        return 0.0, 0.0
    a = min(float(mask.amount), MAX_SHARPEN_AMOUNT)
    return abs(float(demosaic.scale)) * a / (1.0 + a), a


def never_jpeg(colour: ColourInput) -> bool:
    """Whether a colour photo was never a JPEG: not a JPEG file, and its pixels
    carry no JPEG block grid (:attr:`.grid.ColourInput.block_trace`)."""
    return colour.jpeg is None and colour.block_trace <= TRACE_THRESHOLD


def chroma_allowance(colour: ColourInput, ca: dict) -> float:
    """The relative standard uncertainty that a JPEG's subsampled chroma adds to
    the f of a plane (r, g or b; not luma, which the chroma never reaches).

    A JPEG keeps the luma Y = 0.299 R + 0.587 G + 0.114 B at full resolution and
    the chroma at half (4:2:0, 4:2:2), quantised more coarsely; the decoded
    green is Y less the chroma, so a stroke's red and blue, magnified by the
    lateral CA, reach green through the chroma's blur and its quantisation. The
    shift is not linear in the CA, nor of one sign per channel (quantisation
    rounds), so it is not corrected; its size is bounded by the measured CA
    and the chroma table's scale s (:class:`.core.JpegChroma`):
    (:data:`CHROMA_LEAK_FLOOR` + :data:`CHROMA_LEAK_PER_SCALE` s)
    (|a_r| + |a_b|), taken as one standard deviation, a_r and a_b as measured.
    The two constants are a straight line through the RMS shift of green's f
    per unit of measured |a_r| + |a_b| (less the lines' own noise), on renders
    through OpenCV's JPEG at qualities 75 to 97 (seeds 0-1 of
    scripts/bench_jpeg_chroma.py; the intervals checked on seeds 2-4:
    benchmarks/jpeg_chroma.md).
    0 for a photo that is not a subsampled JPEG file, or without CA measured."""
    jpeg = colour.jpeg
    if jpeg is None or not jpeg.subsampled or colour.channel == "luma":
        return 0.0
    total = sum(abs(m.scale) for m in ca.values() if m is not None)
    if not math.isfinite(total):
        return 0.0
    return (CHROMA_LEAK_FLOOR + CHROMA_LEAK_PER_SCALE * jpeg.chroma_scale) * total


def _both_regreens(g: np.ndarray) -> list:
    """Functions making ``regreen(g, 0)`` and ``regreen(g, 1)``, called in that
    order, with one mean of four and one copy: the two are complementary (each
    keeps green at its own quincunx and the mean at the other), so the second is
    written into the mean itself, after the first took its values from it. The
    same values bit for bit."""
    mean: list[np.ndarray] = []

    def mean4() -> np.ndarray:
        if not mean:
            mean.append(mean_of_four(g))
        return mean[0]

    def g0() -> np.ndarray:
        m = mean4()
        out = np.array(g, np.float32, copy=True)
        out[0::2, 1::2] = m[0::2, 1::2]  # the sites off quincunx 0 (x + y odd)
        out[1::2, 0::2] = m[1::2, 0::2]
        return out

    def g1() -> np.ndarray:  # after g0: it overwrites the mean
        return regreen(g, 1, avg4=mean4(), in_place=True)

    return [g0, g1]


def _larger_ca_rule(mags: dict):
    """Green's sites were not found (JPEG): of the two greens rebuilt from either
    quincunx, the one farther from red and blue is the one no red or blue
    reached (mixing channels with positive weights pulls their scales
    together). Its magnification relative to the demosaic's green corrects f
    when it is significant (:data:`_RULE_SIGMAS`); when the two candidates'
    distances from red and blue are within their errors of each other the
    choice is a guess, and half the candidates' disagreement joins the
    correction's σ. Returns (the relative correction, its σ, the note, the
    magnifications relative to the corrected green)."""
    g0, g1, r, b = mags.pop("g0"), mags.pop("g1"), mags.get("r"), mags.get("b")
    kept = "the demosaic's green (its sites not found)"
    if g0 is None or g1 is None or r is None or b is None:
        return 0.0, 0.0, kept, mags

    def spread(g: Magnification) -> float:
        return abs(r.scale - g.scale) + abs(b.scale - g.scale)

    k, g = (0, g0) if spread(g0) >= spread(g1) else (1, g1)
    if abs(g.scale) < _RULE_SIGMAS * g.std:
        return 0.0, 0.0, kept, mags
    std = g.std
    # red and blue of opposite signs can leave the two candidates' spreads
    # within their errors of each other: the choice is then a guess, and its
    # error the candidates' disagreement (a JPEG of a VNG photo: -17e-5 of f
    # against sigma 3e-5 before this, docs/colour.md)
    margin = abs(spread(g0) - spread(g1))
    if margin < _RULE_SIGMAS * 2.0 * math.hypot(g0.std, g1.std):
        std = math.hypot(std, abs(g0.scale - g1.scale) / 2.0)
    s = 1.0 + g.scale
    moved = {
        n: None
        if m is None
        else Magnification(
            (1.0 + m.scale) / s - 1.0, m.std, m.shift_px, m.n_lines, m.rms_px
        )
        for n, m in mags.items()
    }
    note = (
        f"the demosaic's green scaled by {100 * g.scale:+.4f} %: the green rebuilt "
        f"from quincunx {k} ({', '.join(_ORDERS[k])}) is farther from red and blue "
        "(its sites not found)"
    )
    return g.scale, std, note, moved


def _relative_to_green(scale: dict, sd: dict, mags: dict) -> dict:
    """r's and b's scale relative to green's, from their scales relative to the
    calibrated plane."""
    out = {}
    for c in ("r", "b"):
        a_c, a_g = scale.get(c, math.nan), scale.get("g", math.nan)
        if not (math.isfinite(a_c) and math.isfinite(a_g)):
            out[c] = None
            continue
        rel = (1.0 + a_c) / (1.0 + a_g) - 1.0
        std = math.hypot(sd.get(c, 0.0), sd.get("g", 0.0))
        m = mags.get(c)
        out[c] = Magnification(
            rel,
            std,
            m.shift_px if m else (0.0, 0.0),
            m.n_lines if m else 0,
            m.rms_px if m else math.nan,
        )
    return out


def plane_report(colour: ColourInput, cal, fits: dict, principal_point) -> ColourReport:
    """A :class:`ColourReport` from every plane calibrated on its own (a
    checkerboard's photo): ``fits`` maps r, g, b (but the calibrated one) to
    their Calibration, or None where a plane gave none; the CA is the ratio of
    their f to green's, its σ from both σ (taken as independent)."""
    ref = colour.channel
    f = {ref: float(cal.focal_length_px)}
    sd = {ref: float(cal.std_px)}
    for c, fit in fits.items():
        f[c] = float(fit.focal_length_px) if fit is not None else math.nan
        sd[c] = float(fit.std_px) if fit is not None else math.nan
    ca = {}
    for c in ("r", "b"):
        if not (
            math.isfinite(f.get(c, math.nan)) and math.isfinite(f.get("g", math.nan))
        ):
            ca[c] = None
            continue
        rel = f[c] / f["g"] - 1.0
        std = math.hypot(sd[c], sd["g"] * f[c] / f["g"]) / f["g"]
        n = (fits.get(c) or cal).n_lines
        ca[c] = Magnification(rel, std, (0.0, 0.0), int(sum(n)), math.nan)
    W, H = cal.image_size
    cx, cy = principal_point
    corner = max(math.hypot(x - cx, y - cy) for x in (0, W - 1) for y in (0, H - 1))
    return ColourReport(
        ref,
        {c: f.get(c, math.nan) for c in ("r", "g", "b")},
        {c: sd.get(c, math.nan) for c in ("r", "g", "b")},
        ca,
        float(corner),
        _green_sites(colour),
        method="each plane calibrated on its own (a checkerboard)",
    )


def joint_colour(calibrations, focal_px: float, std_px: float) -> dict | None:
    """Several views' (or frames') colour reports fused: each channel's scale
    relative to green, weighted by 1/σ² over the views that measured it (σ
    scaled up by the views' scatter when that is larger, Birge's ratio), applied
    to the joint f. None unless every view is a colour one calibrated on green.

    Returns:
        dict: ``focal_length_px_by_channel``, ``std_px_by_channel`` and
        ``lateral_ca`` (r and b: ``scale``, ``std``, ``percent``, ``n_views``), as
        one view's ``--json`` has them.
    """
    reports = [getattr(c, "colour", None) for c in calibrations]
    if not reports or any(r is None or r.channel != "g" for r in reports):
        return None
    by = {"g": float(focal_px)}
    sd = {"g": float(std_px)}
    ca: dict = {"reference": "g"}
    for c in ("r", "b"):
        ms = [r.lateral_ca.get(c) for r in reports]
        ms = [m for m in ms if m is not None and m.std > 0 and math.isfinite(m.scale)]
        if not ms:
            by[c] = sd[c] = None
            ca[c] = None
            continue
        a = np.array([m.scale for m in ms])
        w = 1.0 / np.array([m.std for m in ms]) ** 2
        mean = float(np.sum(w * a) / np.sum(w))
        std = float(1.0 / math.sqrt(np.sum(w)))
        if len(ms) > 1:
            chi2 = float(np.sum(w * (a - mean) ** 2))
            std *= max(1.0, math.sqrt(chi2 / (len(ms) - 1)))
        by[c] = focal_px * (1.0 + mean)
        sd[c] = math.hypot(std_px * (1.0 + mean), focal_px * std)
        ca[c] = {
            "scale": mean,
            "std": std,
            "percent": 100 * mean,
            "n_views": len(ms),
        }
    return {
        "focal_length_px_by_channel": by,
        "std_px_by_channel": sd,
        "lateral_ca": ca,
    }
