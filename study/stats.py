"""Statistics of Monte Carlo trials: bias, spread, RMS, coverage and its Wilson
interval, and the interval of a ratio of standard deviations."""

from __future__ import annotations

import math
from collections.abc import Sequence


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``.

    Args:
        k (int): successes.
        n (int): trials (at least 1).
        z (float): the normal quantile. Defaults to 1.96 (95 %).

    Returns:
        tuple[float, float]: (low, high), clipped to [0, 1].
    """
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def stats(
    errors: Sequence[float],
    sigmas: Sequence[float] | None,
    inside: Sequence[bool] | None,
) -> dict:
    """Summary of a set of trials.

    Args:
        errors (Sequence[float]): recovered minus true f (px), one per trial.
        sigmas (Sequence[float] | None): each trial's predicted σ (px).
        inside (Sequence[bool] | None): whether each trial's interval held the
            truth.

    Returns:
        dict: ``n``; with trials ``bias_px``, ``std_px`` (ddof 1), ``rms_px``;
        with ``sigmas`` ``mean_sigma_px`` and ``rms_over_sigma``; with ``inside``
        ``coverage`` and ``coverage_ci95`` (Wilson).
    """
    import numpy as np

    e = np.asarray(errors, dtype=float)
    n = len(e)
    if n == 0:
        return {"n": 0}
    out = {
        "n": n,
        "bias_px": float(e.mean()),
        "std_px": float(e.std(ddof=1)) if n > 1 else 0.0,
        "rms_px": float(np.sqrt(np.mean(e**2))),
    }
    if sigmas is not None and len(sigmas):
        s = np.asarray(sigmas, dtype=float)
        out["mean_sigma_px"] = float(s.mean())
        out["rms_over_sigma"] = out["rms_px"] / float(s.mean())
    if inside is not None and len(inside):
        k = int(np.sum(inside))
        out["coverage"] = k / n
        out["coverage_ci95"] = list(wilson(k, n))
    return out


def summarise(records: list[dict], *, with_sigma: bool = True) -> dict:
    """Statistics of a list of trial records (failures counted, not averaged).

    Args:
        records (list[dict]): trial records (``ok``, ``err``, ``std``,
            ``inside``, ``seconds``, ``error``).
        with_sigma (bool): the records have a σ and an interval (focalgrid's;
            OpenCV's have not). Defaults to True.

    Returns:
        dict: :func:`stats` plus ``failures``, ``seconds_per_image`` (median)
        and up to three ``failure_messages``.
    """
    import numpy as np

    ok = [r for r in records if r.get("ok")]
    s = stats(
        [r["err"] for r in ok],
        [r["std"] for r in ok] if with_sigma else None,
        [r["inside"] for r in ok] if with_sigma else None,
    )
    s["failures"] = len(records) - len(ok)
    if records:
        s["seconds_per_image"] = float(np.median([r["seconds"] for r in records]))
    errors = {r.get("error") for r in records if not r.get("ok") and r.get("error")}
    if errors:
        s["failure_messages"] = sorted(errors)[:3]
    return s


def ratio_ci(s1: float, n1: int, s2: float, n2: int) -> tuple[float, float]:
    """95 % interval of a ratio of standard deviations (F distribution).

    Args:
        s1 (float): the first sample's standard deviation.
        n1 (int): its size.
        s2 (float): the second sample's standard deviation.
        n2 (int): its size.

    Returns:
        tuple[float, float]: (low, high) of s1 / s2's true ratio.
    """
    from scipy.stats import f as fdist

    r2 = (s1 / s2) ** 2
    lo = r2 / fdist.ppf(0.975, n1 - 1, n2 - 1)
    hi = r2 / fdist.ppf(0.025, n1 - 1, n2 - 1)
    return math.sqrt(lo), math.sqrt(hi)
