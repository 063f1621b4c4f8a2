"""A camera's unsharp mask, found on the strokes and undone, for the defocus
correction (issue 24; docs/colour.md, "Sharpening with depth of field").

An unsharp mask of the encoded image is the linear, symmetric kernel
K = (1 + a) δ − a G_σ, with ∫K = 1: it moves no profile's first moment and
lowers every profile's second moment by the same a σ², so the defocus shift
½ ν·∇σ² is the same with and without it. The ridge estimator is not a first
moment, though (a centroid of clipped weights in a fixed window), and around a
lopsided, defocused stroke the mask's negative lobes move it by an amount the
σ² field does not predict: f comes out high (+0.5 px at f/2 for σ 1.25 px,
a 0.75). K's transfer function (1 + a) − a Ĝ(ω) is at least 1 everywhere, so
the mask is undone exactly and stably once (σ, a) are known:
P = (Q + a G_σ * P) / (1 + a), a fixed point that converges as (a / (1 + a))ⁿ.

(σ, a) come from the sharpest strokes' profiles (:func:`estimate_unsharp`): a
blurred bar in linear light, encoded with the sRGB curve, then the mask and the
8-bit clipping, fitted to each profile with (σ, a) shared. Between them the
profiles pin down the mask's variance a σ² well and σ and a less so (to first
order a mask acts on a profile through a σ² alone); a wrong σ at the right a σ²
leaves a residual kernel of zero variance, whose effect on blurred profiles is
of fourth order. A mask whose a σ² is below :data:`MIN_DEFICIT_PX2` is not
reported (nor undone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The least variance a σ² (px²) of a mask that is undone. The bias it causes is
#: in proportion to it (+0.5 px of f for 1.2 px² at f/2 on the default design),
#: so below 0.1 px² it is under 0.05 px, a tenth of σ_f there; the fit of an
#: unsharpened image gives a = 0 (tests/calib/grid/test_unsharp.py).
MIN_DEFICIT_PX2 = 0.1
#: The fit's bounds on the amount a and on σ (px).
AMOUNT_BOUNDS = (0.0, 3.0)
SIGMA_BOUNDS_PX = (0.3, 4.0)
#: Profiles fitted: the sharpest of those between crossings.
FIT_PROFILES = 32
#: Their half-length (px), at most (kept off the next stroke).
FIT_HALF_PX = 8.0


@dataclass(frozen=True)
class UnsharpMask:
    """A mask found on the image: Q = P + a (P − G_σ * P).

    Attributes:
        sigma_px (float): σ of its Gaussian (px).
        amount (float): a.
        n_profiles (int): profiles fitted.
        rms (float): the fit's RMS residual (grey levels in [0, 1]).
    """

    sigma_px: float
    amount: float
    n_profiles: int
    rms: float

    @property
    def variance_px2(self) -> float:
        """a σ², what the mask takes from every profile's second moment (px²)."""
        return self.amount * self.sigma_px**2

    def to_dict(self) -> dict:
        return {
            "sigma_px": self.sigma_px,
            "amount": self.amount,
            "variance_px2": self.variance_px2,
            "n_profiles": self.n_profiles,
            "rms": self.rms,
        }


def undo_unsharp(
    grey: np.ndarray, mask: UnsharpMask, *, rounds: int = 40
) -> np.ndarray:
    """``grey`` (float32 in [0, 1], encoded) with ``mask`` undone: the fixed
    point P = (Q + a G_σ * P) / (1 + a), to (a / (1 + a))^rounds."""
    import cv2

    q = np.asarray(grey, np.float32)
    a, s = float(mask.amount), float(mask.sigma_px)
    p = q.copy()
    r = a / (1.0 + a)
    n = max(
        1, min(int(rounds), math.ceil(math.log(1e-7) / math.log(r)) if r > 0 else 1)
    )
    for _ in range(n):
        blur = cv2.GaussianBlur(p, (0, 0), s, s, borderType=cv2.BORDER_REFLECT)
        p = (q + np.float32(a) * blur) / np.float32(1.0 + a)
    return p.astype(np.float32)


def _srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(v, 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def _room(families) -> float:
    """Half the 10th-percentile gap between neighbouring strokes of a family,
    less 1 px (the profiles stay off the next stroke), at most FIT_HALF_PX."""
    gaps = [
        min(abs(b.normal @ (a.midpoint - b.midpoint)) for b in fam if b is not a)
        for fam in families
        if len(fam) > 1
        for a in fam
    ]
    room = float(np.percentile(gaps, 10)) / 2 - 1 if gaps else FIT_HALF_PX
    return max(4.0, min(FIT_HALF_PX, room))


def sharpest_profiles(grey: np.ndarray, families, k: int = FIT_PROFILES):
    """The ``k`` sharpest profiles across the strokes, between crossings: their
    offsets x (S,) px and the encoded grey levels (k, S), averaged ±3 px along
    the stroke, 4 samples per px."""
    from .profiles import crossing_midpoints, profile_variances, sample_image

    half = _room(families)
    cen, dirs = [], []
    for f in (0, 1):
        lines = families[f]
        rows, t0, t1 = crossing_midpoints(lines, families[1 - f], 16)
        if not len(rows):
            continue
        d = np.array([ln.direction for ln in lines]).reshape(-1, 2)[rows]
        a = np.array([ln.extent[0] for ln in lines]).reshape(-1, 2)[rows]
        cen.append(a + 0.5 * (t0 + t1)[:, None] * d)
        dirs.append(d)
    if not cen:
        return None, None
    cen, dirs = np.concatenate(cen), np.concatenate(dirs)
    var = profile_variances(grey, cen, dirs, np.full(len(cen), half), srgb=True)
    ok = np.flatnonzero(np.isfinite(var))
    if len(ok) < 8:
        return None, None
    pick = ok[np.argsort(var[ok])[:k]]
    cen, dirs = cen[pick], dirs[pick]
    nrm = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    x = np.arange(-half, half + 1e-9, 0.25)
    t = np.arange(-3.0, 3.01, 0.5)
    pts = (
        cen[:, None, None, :]
        + t[None, :, None, None] * dirs[:, None, None, :]
        + x[None, None, :, None] * nrm[:, None, None, :]
    )
    P, T, S = pts.shape[:3]
    prof = sample_image(np.asarray(grey, np.float32), pts.reshape(P * T, S, 2))
    return x, prof.reshape(P, T, S).mean(axis=1).astype(np.float64)


def _model(params: np.ndarray, x: np.ndarray, P: int) -> np.ndarray:
    """The profiles of blurred bars (B − D·bar_w ⊛ N(0, b²) in linear light,
    centred at x0), sRGB-encoded, the mask (σ, a) applied and clipped to
    [0, 1], at ``x``."""
    from scipy.ndimage import gaussian_filter1d
    from scipy.special import erf

    a, s = params[0], params[1]
    B, D, x0, w, b = params[2:].reshape(P, 5).T
    dx = 1.0 / 16.0
    xf = np.arange(x[0] - 8.0, x[-1] + 8.0 + 1e-9, dx)
    r2b = math.sqrt(2.0) * b[:, None]
    bar = 0.5 * (
        erf((xf[None] - x0[:, None] + w[:, None] / 2) / r2b)
        - erf((xf[None] - x0[:, None] - w[:, None] / 2) / r2b)
    )
    E = _srgb(B[:, None] - D[:, None] * bar)
    G = gaussian_filter1d(E, max(float(s), 1e-3) / dx, axis=1, mode="nearest")
    Q = np.clip((1.0 + a) * E - a * G, 0.0, 1.0)
    return Q[:, np.rint((x - xf[0]) / dx).astype(int)]


def estimate_unsharp(
    grey: np.ndarray, families, *, profiles: int = FIT_PROFILES
) -> UnsharpMask | None:
    """The unsharp mask of an sRGB-encoded image (float32 in [0, 1]), from its
    sharpest strokes (see the module docstring), or None when none with a σ² of
    at least :data:`MIN_DEFICIT_PX2` is there (or too few profiles)."""
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    x, prof = sharpest_profiles(grey, families, profiles)
    if x is None:
        return None
    P, S = prof.shape
    p0 = np.concatenate([[0.3, 1.2], np.tile([0.9, 0.8, 0.0, 4.0, 1.0], P)])
    p0[2::5] = np.clip(np.percentile(prof, 90, axis=1), 0.05, 1.0) ** 2.2
    lo = np.concatenate(
        [[AMOUNT_BOUNDS[0], SIGMA_BOUNDS_PX[0]], np.tile([0.0, 0.0, -4.0, 0.5, 0.2], P)]
    )
    hi = np.concatenate(
        [[AMOUNT_BOUNDS[1], SIGMA_BOUNDS_PX[1]], np.tile([1.0, 1.0, 4.0, 12.0, 8.0], P)]
    )
    p0 = np.clip(p0, lo, hi)
    sparsity = lil_matrix((P * S, 2 + 5 * P), dtype=np.int8)
    sparsity[:, :2] = 1
    for i in range(P):
        sparsity[i * S : (i + 1) * S, 2 + 5 * i : 7 + 5 * i] = 1

    def residuals(p):
        return (_model(p, x, P) - prof).ravel()

    fit = least_squares(
        residuals,
        p0,
        bounds=(lo, hi),
        jac_sparsity=sparsity,
        x_scale="jac",
        max_nfev=200,
    )
    a, s = float(fit.x[0]), float(fit.x[1])
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    if a * s * s < MIN_DEFICIT_PX2:
        return None
    return UnsharpMask(s, a, P, rms)
