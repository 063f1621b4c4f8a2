"""The camera pipeline: the first camera's renders put through a colour camera's
lens, sensor and ISP (calib/synth/camera.py), each effect alone and all
together, calibrated on green (the default) and on luma (the grey of a colour
photo before issue 24); bias, z and the coverage of the 95 % interval per
condition (docs/colour.md).

Every condition carries the same Poisson-Gaussian noise (the trials' randomness,
as the noise study's conditions carry 1 % noise); the Bayer order is drawn per
trial where a condition has a mosaic, and "all" draws a whole camera per trial
(:func:`calib.synth.random_camera`). The truth is the render's f, which is
green's: red and blue are magnified about the principal point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..cache import (
    calibrator_fingerprint,
)
from ..config import GOAL_COVERAGE, StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_grid
from ..stats import summarise

#: The noise every condition carries (electrons at full scale, read noise).
BASE_NOISE = {"full_well_e": 20000.0, "read_noise_e": 3.0}
#: The lateral CA of the CA conditions (red, blue relative to green).
CA = {"ca_red": 0.0015, "ca_blue": 0.0010}

#: The calibrator's two ways with a colour photo: green (the default) and luma.
METHODS = ("g", "luma")


def camera_conditions(quick: bool) -> list[tuple[str, dict]]:
    """The conditions: (label, recipe). A recipe is a dict of
    :class:`calib.synth.CameraPipeline` fields on top of :data:`BASE_NOISE`;
    ``"bayer": "random"`` draws the order per trial, ``"random": True`` draws a
    whole camera (:func:`calib.synth.random_camera`)."""
    mosaic = {"bayer": "random"}
    full = [
        ("noise alone", {}),
        ("lateral CA (red +0.15 %, blue +0.10 %)", dict(CA)),
        ("vignetting (cos^4)", {"vignetting": "cos4"}),
        ("Bayer + bilinear", {**mosaic, "demosaic": "bilinear"}),
        ("Bayer + edge-aware", {**mosaic, "demosaic": "ea"}),
        ("Bayer + VNG", {**mosaic, "demosaic": "vng"}),
        ("CA + Bayer + VNG", {**CA, **mosaic, "demosaic": "vng"}),
        (
            "sharpening (USM 1.25 px, 0.75)",
            {"sharpen_sigma": 1.25, "sharpen_amount": 0.75},
        ),
        ("JPEG 90 (4:2:0)", {"jpeg_quality": 90}),
        ("CA + JPEG 90", {**CA, "jpeg_quality": 90}),
        (
            "rolling shutter (tilt 5 deg/s, 30 ms readout)",
            {"rolling": {"readout_s": 0.03, "omega_rad_s": [math.radians(5), 0, 0]}},
        ),
        ("all (a random camera per trial)", {"random": True}),
    ]
    if quick:
        keep = ("noise alone", "lateral CA", "CA + Bayer + VNG", "all")
        return [c for c in full if c[0].startswith(keep)]
    return full


def trial_camera(recipe: dict, rng):
    """The :class:`calib.synth.CameraPipeline` of one trial of ``recipe``."""
    from ...calib.synth import BAYER_ORDERS, CameraPipeline, random_camera

    if recipe.get("random"):
        return random_camera(rng)
    kw = {**BASE_NOISE, **recipe}
    if kw.get("bayer") == "random":
        kw["bayer"] = str(rng.choice(BAYER_ORDERS))
    if isinstance(kw.get("rolling"), dict):
        kw["rolling"] = CameraPipeline.from_dict({"rolling": kw["rolling"]}).rolling
    return CameraPipeline(**kw)


@dataclass
class CameraResult:
    """The camera stage's result.

    Args:
        camera (str): the camera's label.
        f_true (float): its true focal length (px).
        trials (int): trials per condition.
        render_seeds (int): renders the trials cycle through.
        conditions (list[dict]): one row per condition (:func:`condition_row`).
    """

    camera: str
    f_true: float
    trials: int
    render_seeds: int
    conditions: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        """The ``camera`` section of report.json."""
        return {
            "camera": self.camera,
            "f_true": self.f_true,
            "trials": self.trials,
            "render_seeds": self.render_seeds,
            "base_noise": BASE_NOISE,
            "conditions": self.conditions,
        }


def z_stats(records: list[dict]) -> dict:
    """Mean, spread and largest |z| of the successful trials (z = error / σ)."""
    zs = [r["err"] / r["std"] for r in records if r.get("ok") and r["std"] > 0]
    if not zs:
        return {}
    n = len(zs)
    mean = sum(zs) / n
    sd = math.sqrt(sum((z - mean) ** 2 for z in zs) / (n - 1)) if n > 1 else 0.0
    return {
        "mean_z": mean,
        "mean_z_se": sd / math.sqrt(n) if n > 1 else None,
        "sd_z": sd,
        "max_abs_z": max(abs(z) for z in zs),
    }


def condition_row(label: str, recipe: dict, trials: dict, f_true: float) -> dict:
    """One condition's row: per method (green, luma) :func:`study.stats.summarise`
    plus :func:`z_stats` and the relative bias; whether green's coverage meets
    the study's goal."""
    row: dict = {"condition": label, "recipe": recipe}
    for m in METHODS:
        recs = trials[m]
        s = summarise(recs)
        s.update(z_stats(recs))
        if s.get("n"):
            s["bias_rel"] = s["bias_px"] / f_true
        row[m] = s
    cov = row["g"].get("coverage")
    row["coverage_pass"] = (
        cov is not None and GOAL_COVERAGE[0] <= cov <= GOAL_COVERAGE[1]
    )
    ca = [r for r in trials["g"] if r.get("ok") and r.get("ca")]
    if ca:
        err = {
            c: [r["ca"][c] - r["ca_true"][c] for r in ca if r["ca"].get(c) is not None]
            for c in ("r", "b")
        }
        row["ca_error"] = {c: sum(v) / len(v) if v else None for c, v in err.items()}
    return row


def _record(calibrate, img, grid: dict, channel: str, camera) -> dict:
    from ..trials import focalgrid_trial

    rec = focalgrid_trial(
        calibrate,
        img,
        alpha_deg=grid["alpha_deg"],
        principal_point=grid["principal_point"],
        channel=channel,
        keep_colour=True,
    )
    if rec["ok"]:
        rec["err"] = rec["f"] - grid["f_true"]
        rec["inside"] = rec["lo"] <= grid["f_true"] <= rec["hi"]
        rec["ca_true"] = {"r": camera.ca_red, "b": camera.ca_blue}
    return rec


def run_camera_trials(
    cfg: StudyConfig, label: str, recipe: dict, trials: int, grids, bar=None
):
    """``trials`` trials of one condition (cached in
    ``<cache>/mc-<key>.json``): render k mod len(grids) through the trial's
    camera (seeded by ``trial_rng(seed, "camera", label, k)``), calibrated on
    green and on luma."""
    from ..trials import cached_trials

    spec = {
        "kind": "camera",
        "label": label,
        "recipe": recipe,
        "base_noise": BASE_NOISE,
        "trials": trials,
        "seed": cfg.seed,
        "grid": [g["key"] for g in grids],
        "calibrator": calibrator_fingerprint(),
    }
    return cached_trials(
        cfg, spec, trials, bar, lambda: _run(cfg, label, recipe, trials, grids, bar)
    )


def _run(cfg: StudyConfig, label: str, recipe: dict, trials: int, grids, bar) -> dict:
    """:func:`run_camera_trials`' trials, run."""
    import cv2

    from ...calib.synth import Degradation, degrade, trial_rng
    from ..trials import calibrate_fn

    calibrate = calibrate_fn()
    renders = [cv2.imread(g["render"], cv2.IMREAD_UNCHANGED) for g in grids]
    out: dict = {m: [] for m in METHODS}
    out["cameras"] = []
    for k in range(trials):
        i = k % len(grids)
        rng = trial_rng(cfg.seed, "camera", label, k)
        camera = trial_camera(recipe, rng)
        img = degrade(
            renders[i],
            Degradation(camera=camera),
            rng,
            principal_point=grids[i]["principal_point"],
            focal_px=grids[i]["f_true"],
        )
        out["cameras"].append(camera.label())
        for m in METHODS:
            out[m].append(_record(calibrate, img, grids[i], m, camera))
        if bar is not None:
            bar.update(1)
    return out


def stage_camera(cfg: StudyConfig, renderer: Renderer) -> CameraResult:
    """Every condition of :func:`camera_conditions` on the first camera's renders
    (the noise study's, Cycles seeds 0, 1, ...)."""
    cam = cfg.cameras[0]
    seeds = max(1, int(cfg.render_seeds))
    grids = [render_grid(cfg, renderer, cam, seed=s) for s in range(seeds)]
    conds = camera_conditions(cfg.quick)
    trials = int(cfg.camera_trials)
    result = CameraResult(cam.label, grids[0]["f_true"], trials, seeds)
    bar = progress_bar(len(conds) * trials, "camera pipeline")
    for label, recipe in conds:
        bar.set_postfix_str(label)
        t = run_camera_trials(cfg, label, recipe, trials, grids, bar)
        result.conditions.append(condition_row(label, recipe, t, result.f_true))
    bar.close()
    return result
