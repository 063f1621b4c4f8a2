"""The pose: the optimal grid at several plate inclinations β (same distance and
N), redesigned at each β and, the paper's setting, one pattern turned to each β;
the error curve's minimum against β* = 49.1°."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..config import StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_grid
from ..stats import summarise
from ..trials import run_trials


@dataclass
class BetaResult:
    """The β stage's result.

    Args:
        noise (str): the condition's label.
        trials (int): trials per β.
        rows (list[dict]): the pattern redesigned at each β (``beta_deg``,
            ``theory_var_eq31`` and the statistics).
        fixed_pattern_rows (list[dict]): the β* pattern turned to each β.
        beta_star_deg (float): β* (degrees).
        fixed_fit (dict): ``fixed_parabola_min_beta_deg``,
            ``fixed_argmin_measured_std_beta_deg`` (empty with < 3 usable rows).
        redesigned_fit (dict): ``parabola_min_beta_deg``,
            ``argmin_measured_std_beta_deg``, ``argmin_predicted_sigma_beta_deg``
            (empty with < 3 usable rows).
    """

    noise: str
    trials: int
    rows: list[dict]
    fixed_pattern_rows: list[dict]
    beta_star_deg: float
    fixed_fit: dict = field(default_factory=dict)
    redesigned_fit: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``beta`` section of report.json."""
        return {
            "noise": self.noise,
            "trials": self.trials,
            "rows": self.rows,
            "fixed_pattern_rows": self.fixed_pattern_rows,
            "beta_star_deg": self.beta_star_deg,
            **self.fixed_fit,
            **self.redesigned_fit,
        }


def _parabola_min(b, y) -> float | None:
    """The vertex of the parabola fitted to (b, y), None if it opens downward."""
    import numpy as np

    c = np.polyfit(b, y, 2)
    return float(-c[1] / (2 * c[0])) if c[0] > 0 else None


def fixed_fit(fixed: list[dict]) -> dict:
    """The minimum of the one-pattern curve (rows with more than 2 results)."""
    import numpy as np

    ok = [r for r in fixed if r.get("n", 0) > 2]
    if len(ok) < 3:
        return {}
    bb = np.array([r["beta_deg"] for r in ok])
    yy = np.array([r["std_px"] for r in ok])
    return {
        "fixed_parabola_min_beta_deg": _parabola_min(bb, yy),
        "fixed_argmin_measured_std_beta_deg": float(bb[np.argmin(yy)]),
    }


def redesigned_fit(rows: list[dict]) -> dict:
    """The minima of the redesigned curve (rows with more than 2 results)."""
    import numpy as np

    good = [r for r in rows if r.get("n", 0) > 2]
    if len(good) < 3:
        return {}
    b = np.array([r["beta_deg"] for r in good])
    y = np.array([r["std_px"] for r in good])
    ys = np.array([r["mean_sigma_px"] for r in good])
    return {
        "parabola_min_beta_deg": _parabola_min(b, y),
        "argmin_measured_std_beta_deg": float(b[np.argmin(y)]),
        "argmin_predicted_sigma_beta_deg": float(b[np.argmin(ys)]),
    }


def _beta_row(beta: float, trials: dict) -> dict:
    from ...calib.estimate import ALPHA_STAR, theta_for_beta, variance_eq31

    th = theta_for_beta(ALPHA_STAR, math.radians(beta))
    return {
        "beta_deg": beta,
        "theory_var_eq31": variance_eq31(th, th, ALPHA_STAR),
        **summarise(trials["focalgrid"]),
    }


def stage_beta(cfg: StudyConfig, renderer: Renderer) -> BetaResult:
    """The optimal grid at several plate inclinations (same distance and N)."""
    from ...calib.estimate import BETA_STAR_DEG
    from ...calib.synth import Degradation

    cam = cfg.cameras[0]
    base = render_grid(cfg, renderer, cam)
    n, dist = base["lines_per_family"], base["distance_mm"]
    d = Degradation(noise_frac=cfg.claim_noise)
    label = f"beta-{d.label()}"
    bar = progress_bar(len(cfg.betas_deg) * (2 * cfg.beta_trials + 1), "β sweep")
    grids = []
    for beta in cfg.betas_deg:  # all renders first, then the trials
        bar.set_postfix_str(f"render β {beta:g}°")
        if abs(beta - BETA_STAR_DEG) < 1e-4:
            grids.append(base)  # the same design
        else:
            grids.append(
                render_grid(
                    cfg,
                    renderer,
                    cam,
                    beta_deg=beta,
                    lines_per_family=n,
                    distance_mm=dist,
                )
            )
        bar.update(1)
    rows = []
    for beta, g in zip(cfg.betas_deg, grids, strict=True):
        bar.set_postfix_str(f"β {beta:g}°")
        t = run_trials(cfg, label, d, cfg.beta_trials, grid=g, bar=bar)
        rows.append(_beta_row(beta, t))
    # The same physical pattern (designed for β*) turned to each β.
    fixed = []
    for beta in cfg.betas_deg:
        bar.set_postfix_str(f"fixed pattern, β {beta:g}°")
        if abs(beta - BETA_STAR_DEG) < 1e-4:
            g = base
        else:
            g = render_grid(cfg, renderer, cam, tilt_deg=beta)
        t = run_trials(cfg, label, d, cfg.beta_trials, grid=g, bar=bar)
        fixed.append(_beta_row(beta, t))
    bar.close()
    return BetaResult(
        noise=d.label(),
        trials=cfg.beta_trials,
        rows=rows,
        fixed_pattern_rows=fixed,
        beta_star_deg=BETA_STAR_DEG,
        fixed_fit=fixed_fit(fixed),
        redesigned_fit=redesigned_fit(rows),
    )
