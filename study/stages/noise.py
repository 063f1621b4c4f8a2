"""The noise study: a Monte Carlo per degradation on the first camera's renders,
and the OpenCV checkerboard baseline degraded with the same random draws (its tilt
chosen in a small pre-study)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..config import (
    GOAL_COVERAGE,
    GOAL_OPENCV_RMS_RATIO,
    GOAL_OPENCV_TIME_RATIO,
    GOAL_RMS_OVER_SIGMA,
    StudyConfig,
    noise_conditions,
)
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_checkerboard, render_grid
from ..stats import summarise
from ..trials import run_trials


@dataclass
class NoiseResult:
    """The noise stage's result.

    Args:
        camera (str): the camera's label.
        f_true (float): its true focal length (px).
        lines_per_family (int): N of its pattern.
        trials (int): trials per condition.
        render_seeds (int): renders the trials cycle through.
        conditions (list[dict]): one row per condition (:func:`condition_row`).
        opencv (dict | None): the OpenCV baseline (pre-study, board), or None
            when it was not run.
    """

    camera: str
    f_true: float
    lines_per_family: int
    trials: int
    render_seeds: int
    conditions: list[dict] = field(default_factory=list)
    opencv: dict | None = None

    def to_dict(self) -> dict:
        """The ``noise`` section of report.json."""
        out = {
            "camera": self.camera,
            "f_true": self.f_true,
            "lines_per_family": self.lines_per_family,
            "trials": self.trials,
            "render_seeds": self.render_seeds,
            "conditions": self.conditions,
        }
        if self.opencv is not None:
            out["opencv"] = self.opencv
        return out


def condition_row(degradation, trials: dict, *, with_opencv: bool) -> dict:
    """One condition's row: focalgrid's statistics and goals, OpenCV's beside.

    Args:
        degradation (calib.degrade.Degradation): the condition.
        trials (dict): :func:`study.trials.run_trials`'s result.
        with_opencv (bool): the trials include OpenCV's.

    Returns:
        dict: ``condition``, ``degradation``, ``focalgrid``, ``coverage_pass``,
        ``rms_pass``; with OpenCV ``opencv`` and, when both have results,
        ``rms_ratio``, ``time_ratio`` and ``opencv_pass``.
    """
    fg = summarise(trials["focalgrid"])
    row = {
        "condition": degradation.label(),
        "degradation": degradation.to_dict(),
        "focalgrid": fg,
    }
    cov = fg.get("coverage")
    row["coverage_pass"] = cov is not None and (
        GOAL_COVERAGE[0] <= cov <= GOAL_COVERAGE[1]
    )
    ros = fg.get("rms_over_sigma")
    row["rms_pass"] = ros is not None and abs(ros - 1.0) <= GOAL_RMS_OVER_SIGMA
    if with_opencv:
        oc = summarise(trials["opencv"], with_sigma=False)
        row["opencv"] = oc
        if oc.get("n") and fg.get("n"):
            row["rms_ratio"] = fg["rms_px"] / oc["rms_px"] if oc["rms_px"] else None
            row["time_ratio"] = fg["seconds_per_image"] / oc["seconds_per_image"]
            row["opencv_pass"] = (
                row["rms_ratio"] is not None
                and row["rms_ratio"] <= GOAL_OPENCV_RMS_RATIO
                and row["time_ratio"] <= GOAL_OPENCV_TIME_RATIO
                and oc["failures"] == 0
            )
    return row


def _opencv_prestudy(cfg: StudyConfig, renderer: Renderer, cam, grid: dict):
    """The checkerboard at each tilt of ``cfg.tilts_deg``; the best one's render
    (or None) and the ``opencv`` section."""
    from ...calib.synth import Degradation

    width = float(grid["plate_mm"][0])  # the focalgrid plate's width
    bar = progress_bar(
        len(cfg.tilts_deg) * (cfg.tilt_trials + 1), "OpenCV tilt pre-study"
    )
    pre = []
    pre_cond = Degradation(noise_frac=cfg.claim_noise)
    for tilt in cfg.tilts_deg:
        bar.set_postfix_str(f"tilt {tilt:g}°")
        b = render_checkerboard(cfg, renderer, cam, width_mm=width, tilt_deg=tilt)
        bar.update(1)
        t = run_trials(
            cfg, f"tilt-{tilt:g}", pre_cond, cfg.tilt_trials, board=b, bar=bar
        )
        s = summarise(t["opencv"], with_sigma=False)
        pre.append({"tilt_deg": tilt, "distance_mm": b["distance_mm"], **s})
    bar.close()
    usable = [p for p in pre if p.get("n", 0) > 0 and p["failures"] == 0]
    usable = usable or [p for p in pre if p.get("n", 0) > 0]
    if not usable:
        return None, {"tilt_prestudy": pre, "error": "no tilt was detected"}
    best = min(usable, key=lambda p: p["rms_px"])
    board = render_checkerboard(
        cfg, renderer, cam, width_mm=width, tilt_deg=best["tilt_deg"]
    )
    return board, {
        "tilt_prestudy": pre,
        "prestudy_condition": pre_cond.label(),
        "best_tilt_deg": best["tilt_deg"],
        "board": board["board"],
        "square_mm": board["square_mm"],
        "distance_mm": board["distance_mm"],
        "grid_distance_mm": grid["distance_mm"],
    }


def stage_noise(cfg: StudyConfig, renderer: Renderer) -> NoiseResult:
    """Monte Carlo per condition on the first camera's render; the OpenCV baseline
    beside it (pre-study of its tilt first)."""
    cam = cfg.cameras[0]
    seeds = max(1, int(cfg.render_seeds))
    bar = progress_bar(seeds, "noise study renders")
    grids = []
    for s in range(seeds):
        bar.set_postfix_str(f"seed {s}")
        grids.append(render_grid(cfg, renderer, cam, seed=s))
        bar.update(1)
    bar.close()
    grid = grids[0]
    conds = noise_conditions(cfg.quick)
    result = NoiseResult(
        camera=cam.label,
        f_true=grid["f_true"],
        lines_per_family=grid["lines_per_family"],
        trials=cfg.trials,
        render_seeds=seeds,
    )
    board = None
    if cfg.opencv:
        board, result.opencv = _opencv_prestudy(cfg, renderer, cam, grid)

    bar = progress_bar(len(conds) * cfg.trials, "noise study")
    for d in conds:
        label = d.label()
        bar.set_postfix_str(label)
        t = run_trials(cfg, label, d, cfg.trials, grid=grids, board=board, bar=bar)
        result.conditions.append(condition_row(d, t, with_opencv=board is not None))
    bar.close()
    return result
