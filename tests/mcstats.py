"""Acceptance bounds for seeded Monte Carlo tests, from the trial count alone.

Every statistical test states the false-alarm rate it accepts (``tail``, both sides
together; default 1e-3, so a correct implementation fails one such check in a
thousand seeds) and takes its tolerance from the sampling distribution of what it
measures. Both sides are checked: an interval that is too wide (coverage near 1,
z-scores of small spread) fails as surely as one that is too narrow.

Where a quantity is a first-order prediction (a propagated variance), the test adds
an explicit model allowance on top of the sampling bound and says why.
"""

from __future__ import annotations

import math

from scipy.stats import binom, chi2, norm

TAIL = 1e-3


def coverage_bounds(
    trials: int, level: float = 0.95, *, tail: float = TAIL
) -> tuple[float, float]:
    """The range of the observed coverage (fraction of intervals that hold the
    truth) that a calibrated ``level`` interval gives with probability 1 − tail.

    Args:
        trials (int): independent trials.
        level (float): the intervals' nominal level. Defaults to 0.95.
        tail (float): the false-alarm rate, both sides. Defaults to 1e-3.

    Returns:
        tuple[float, float]: (lo, hi) fractions; a coverage outside fails.
    """
    lo = binom.ppf(tail / 2, trials, level) / trials
    hi = binom.isf(tail / 2, trials, level) / trials
    return float(lo), float(hi)


def std_ratio_bounds(trials: int, *, tail: float = TAIL) -> tuple[float, float]:
    """The range of (sample std with ddof=1) / (true std) for ``trials`` normal
    draws: sqrt(χ²_{n−1} / (n − 1)) at the two tails.

    Returns:
        tuple[float, float]: (lo, hi) ratios.
    """
    dof = trials - 1
    return (
        math.sqrt(chi2.ppf(tail / 2, dof) / dof),
        math.sqrt(chi2.isf(tail / 2, dof) / dof),
    )


def mean_bound(trials: int, std: float = 1.0, *, tail: float = TAIL) -> float:
    """|sample mean − true mean| that ``trials`` draws of spread ``std`` stay under
    with probability 1 − tail."""
    return float(norm.isf(tail / 2) * std / math.sqrt(trials))


def within(
    value: float, bounds: tuple[float, float], *, allowance: float = 0.0
) -> bool:
    """``value`` inside ``bounds`` widened by a relative model ``allowance``."""
    lo, hi = bounds
    return lo * (1 - allowance) <= value <= hi * (1 + allowance)


def variance_ratio_bounds(
    trials_a: int, trials_b: int, *, tail: float = TAIL
) -> tuple[float, float]:
    """The range of var_a / var_b (sample variances, ddof=1) over the true ratio,
    for independent normal samples: the F distribution's tails."""
    from scipy.stats import f

    d1, d2 = trials_a - 1, trials_b - 1
    return float(f.ppf(tail / 2, d1, d2)), float(f.isf(tail / 2, d1, d2))
