"""The paper's claim: the optimal grid (α*, β*) against the square grid (90°, its
own optimal β), everything else held equal; the measured std ratio against the
predicted 0.884."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..config import StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_grid
from ..stats import ratio_ci, summarise
from ..trials import run_trials


def held_equal(distance_mm: float, lines_per_family: int) -> str:
    """The report's sentence on what the two patterns share."""
    return (
        "camera (lens, sensor, frame, principal point), camera-to-plate distance "
        f"({distance_mm:.1f} mm), lines per family (N = {lines_per_family}), stroke "
        "width in the image, "
        "frame margin, render samples, noise and its random draws; each pattern at its "
        "own optimal β for its α. The grid region is the frame less the margin for "
        "both, so the plates differ slightly in size (see plate_mm)."
    )


@dataclass
class ClaimResult:
    """The claim stage's result.

    Args:
        noise (str): the condition's label.
        trials (int): trials per pattern.
        predicted_std_ratio (float): the paper's std ratio optimal/square.
        optimal (dict): the optimal pattern and its statistics.
        square (dict): the square pattern and its statistics.
        held_equal (str): what the two share.
        ratios (dict): ``measured_std_ratio``, ``measured_rms_ratio``,
            ``predicted_sigma_ratio``, ``std_ratio_ci95`` (empty when a pattern
            has no results).
    """

    noise: str
    trials: int
    predicted_std_ratio: float
    optimal: dict
    square: dict
    held_equal: str
    ratios: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``claim`` section of report.json."""
        return {
            "noise": self.noise,
            "trials": self.trials,
            "predicted_std_ratio": self.predicted_std_ratio,
            "optimal": self.optimal,
            "square": self.square,
            **self.ratios,
            "held_equal": self.held_equal,
        }


def claim_ratios(o: dict, s: dict) -> dict:
    """The measured ratios optimal/square and the std ratio's 95 % interval.

    Args:
        o (dict): the optimal pattern's statistics (``n``, ``std_px``, ...).
        s (dict): the square pattern's.

    Returns:
        dict: empty unless both have results and the square's std is positive.
    """
    if not (o.get("n") and s.get("n") and s["std_px"] > 0):
        return {}
    return {
        "measured_std_ratio": o["std_px"] / s["std_px"],
        "measured_rms_ratio": o["rms_px"] / s["rms_px"],
        "predicted_sigma_ratio": o["mean_sigma_px"] / s["mean_sigma_px"],
        "std_ratio_ci95": list(ratio_ci(o["std_px"], o["n"], s["std_px"], s["n"])),
    }


def stage_claim(cfg: StudyConfig, renderer: Renderer) -> ClaimResult:
    """Optimal grid against the square grid, each at its own optimal β."""
    from ...calib.estimate import optimal_grid_summary
    from ...calib.synth import Degradation

    th = optimal_grid_summary()
    cam = cfg.cameras[0]
    bar = progress_bar(2 + 2 * cfg.claim_trials, "optimal vs square grid")
    opt = render_grid(cfg, renderer, cam)  # α*, β*, automatic N, the default plate
    n, dist = opt["lines_per_family"], opt["distance_mm"]
    bar.update(1)
    sq = render_grid(
        cfg, renderer, cam, alpha_deg=90.0, lines_per_family=n, distance_mm=dist
    )
    bar.update(1)
    d = Degradation(noise_frac=cfg.claim_noise)
    stats = {}
    for name, g in (("optimal", opt), ("square", sq)):
        t = run_trials(cfg, f"claim-{d.label()}", d, cfg.claim_trials, grid=g, bar=bar)
        stats[name] = {
            "alpha_deg": g["alpha_deg"],
            "beta_deg": g["beta_deg"],
            "lines_per_family": g["lines_per_family"],
            "distance_mm": g["distance_mm"],
            "plate_mm": g["plate_mm"],
            **summarise(t["focalgrid"]),
        }
    bar.close()
    return ClaimResult(
        noise=d.label(),
        trials=cfg.claim_trials,
        predicted_std_ratio=th["std_ratio"],
        optimal=stats["optimal"],
        square=stats["square"],
        held_equal=held_equal(dist, n),
        ratios=claim_ratios(stats["optimal"], stats["square"]),
    )
