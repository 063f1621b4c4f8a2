"""The image resolution kappa = eps^2 / rho of eq. 3, estimated two ways.

- ``HALF_WIDTH`` (the paper's 9.5 and appendix step 1): eps is half the average
  stroke width, a deliberately pessimistic value (kappa = d^2 / (4 rho)).
- ``RESIDUAL``: from the normal residuals of the ridge points about their fitted
  lines, corrected for the correlation of neighbouring points (blur and
  interpolation make them correlated, which a plain RMS would miss).
- ``RENORMALIZATION`` (the calibrator's default): ``RESIDUAL`` for the weights, then
  rescaled per family by renormalization's own estimate of the noise level, the
  lines' scatter about their vanishing point (section 4: c N / (N - 2), mean 1 when
  kappa is right). The scatter is what V[m] is made of, so it includes what the
  ridge residuals miss or overstate (pixel-locking of the centroids, errors of a
  line as a whole); the interval then uses Student's t with the scatter's degrees
  of freedom (see :func:`focalgrid.calib.pipeline.calibrate`).

In both rho is the density of the ridge points actually fitted (points per pixel of
line length), so that kappa is on the same footing as eq. 2's w.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..grid import RidgeLine


class KappaMethod(StrEnum):
    """How kappa is estimated (see the module docstring)."""

    HALF_WIDTH = "half-width"
    RESIDUAL = "residual"
    RENORMALIZATION = "renormalization"


@dataclass(frozen=True)
class KappaEstimate:
    """kappa and the quantities behind it.

    Attributes:
        kappa (float): eps^2 / rho (pixels^2 per point-per-pixel).
        epsilon_px (float): eps, RMS 2-D displacement of a ridge point (pixels).
        density (float): rho, ridge points per pixel of length.
        method (KappaMethod): which rule gave it.
    """

    kappa: float
    epsilon_px: float
    density: float
    method: KappaMethod


def half_width_kappa(lines: list[RidgeLine]) -> KappaEstimate:
    """kappa = (d / 2)^2 / rho with d the average stroke width (point-weighted
    mean of the lines' equivalent widths = total area / total length)."""
    n = np.array([len(ln.points) for ln in lines], dtype=float)
    w = np.array([ln.width_px for ln in lines])
    rho = float(np.mean([ln.density for ln in lines]))
    d = float(np.sum(n * w) / np.sum(n))
    eps = d / 2.0
    return KappaEstimate(eps * eps / rho, eps, rho, KappaMethod.HALF_WIDTH)


def residual_kappa(lines: list[RidgeLine], *, max_lag: int = 6) -> KappaEstimate:
    """kappa from the fit residuals, corrected for correlated neighbours.

    The normal residuals r have long-run variance S = sum_k c_k (autocovariance c_k
    at lag k samples); a least-squares line through n points then has offset
    variance S / n, which eq. 2 writes as kappa / (2 w) with w = n / rho, so
    kappa = 2 S / rho. For independent points S = eps^2 / 2 and kappa = eps^2 / rho.

    Args:
        lines (list[RidgeLine]): the fitted lines of both families.
        max_lag (int): autocovariance lags summed. Defaults to 6.

    Returns:
        KappaEstimate: with eps = sqrt(2 c_0).
    """
    lines = [ln for ln in lines if len(ln.residuals) >= 3]
    if not lines:
        from ..core import PatternNotFoundError

        raise PatternNotFoundError("no line has enough points to estimate kappa")
    cov = _autocovariances(lines, max_lag)
    n = np.array([len(ln.residuals) for ln in lines], dtype=float)
    cov *= (n / np.maximum(n - 2, 1))[:, None]  # 2 dof per fitted line
    long_run = np.maximum(cov[:, 0] + 2.0 * cov[:, 1:].sum(axis=1), cov[:, 0])
    rho = np.array([ln.density for ln in lines])
    # per-line estimates, pooled by their mean without the lines beyond 4x the
    # median: one bad line (a merged or curved stroke) must not set the noise
    # level of all the others
    k_line = 2.0 * long_run / rho
    ok = k_line <= 4.0 * np.median(k_line)
    kappa = float(np.mean(k_line[ok]))
    eps = math.sqrt(2.0 * float(np.mean(cov[ok, 0])))
    return KappaEstimate(kappa, eps, float(np.mean(rho)), KappaMethod.RESIDUAL)


#: Bytes of residual rows handled at once by :func:`_autocovariances`: below
#: malloc's threshold for fresh pages, so that a block's arrays reuse memory
#: (page faults cost more than the loop over blocks).
_BLOCK_BYTES = 96 * 1024


def _autocovariances(lines: list[RidgeLine], max_lag: int) -> np.ndarray:
    """Per line, the mean product of the residuals k = 0..max_lag samples apart
    over the pairs that are both there (missing samples: gaps at crossings).

    The residuals are laid out by sample number, one row per line (0 where there
    is none), all rows as wide as the longest line plus max_lag, in blocks of
    lines of :data:`_BLOCK_BYTES`.

    Returns:
        ndarray (L, max_lag + 1): c_k per line.
    """
    lo = [int(ln.index.min()) for ln in lines]
    width = max(int(ln.index.max()) - a for ln, a in zip(lines, lo, strict=True))
    width += 1 + max_lag
    step = max(1, _BLOCK_BYTES // (8 * width))
    return np.concatenate(
        [
            _lagged_means(lines[i : i + step], lo[i : i + step], width, max_lag)
            for i in range(0, len(lines), step)
        ]
    )


def _lagged_means(lines, lo, width: int, max_lag: int) -> np.ndarray:
    """:func:`_autocovariances` of a block of lines, rows ``width`` wide from
    sample ``lo``. The rows end to end, every product k samples apart is one
    contiguous pass (a row's last max_lag samples are empty, so no product spans
    two lines), summed over each row's first width - k samples."""
    full = np.zeros((len(lines), width))
    for row, ln, a in zip(full, lines, lo, strict=True):
        row[ln.index - a] = ln.residuals
    # which samples are there: the nonzero ones and the residuals that are 0
    have = full != 0
    for row, ln, a in zip(have, lines, lo, strict=True):
        if not ln.residuals.all():
            row[ln.index - a] = True
    flat, present = full.reshape(-1), have.reshape(-1).view(np.uint8)
    product = np.empty_like(flat)
    both = product.view(np.uint8)[: flat.size]
    pairs = np.zeros((len(lines), max_lag + 1))
    for k in range(max_lag + 1):
        end = flat.size - k
        np.bitwise_and(present[:end], present[k:], out=both[:end])
        rows = both.reshape(full.shape)[:, : width - k]
        pairs[:, k] = np.add.reduce(rows, axis=1, dtype=np.int32)
    sums = np.zeros((len(lines), max_lag + 1))
    for k in range(max_lag + 1):
        end = flat.size - k
        np.multiply(flat[:end], flat[k:], out=product[:end])
        # (plain row sums: einsum's result depends on the arrays' memory alignment)
        sums[:, k] = product.reshape(full.shape)[:, : width - k].sum(axis=1)
    return sums / np.maximum(pairs, 1)


def estimate_kappa(lines: list[RidgeLine], method: KappaMethod) -> KappaEstimate:
    """kappa by the given method (``RENORMALIZATION``: the ``RESIDUAL`` value it
    starts from; the rescaling needs the vanishing-point fits)."""
    if KappaMethod(method) is KappaMethod.HALF_WIDTH:
        return half_width_kappa(lines)
    return residual_kappa(lines)
