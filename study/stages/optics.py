"""Real optics: the optimal grid through a real lens's depth of field (an f-number
sweep, focused at the design's balanced focus) and through radial distortion
(k1, k2 rendered through the lens and estimated from the image), each condition
rendered once by ``focalgrid verify``'s pipeline and then calibrated in a seeded
Monte Carlo of sensor noise: error and coverage per condition, as the noise stage
does, and for the distortion conditions the estimated k1 against the truth."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import GOAL_COVERAGE, GOAL_LENS_ERROR_PCT, StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_optics
from ..stats import summarise
from ..trials import calibrate_fn, focalgrid_trial, run_trials

#: k1's goal on the clean render (relative error, %).
GOAL_K1_ERROR_PCT = 5.0


@dataclass
class OpticsResult:
    """The optics stage's result.

    Args:
        noise (str): the Monte Carlo's condition label.
        trials (int): trials per condition.
        rows (list[dict]): one per condition (``kind`` "dof" or "distortion",
            ``f_number`` or ``k1``/``k2``, ``clean`` (the verification of the
            clean render), ``focalgrid`` (the trials' statistics),
            ``coverage_pass``, ``clean_pass``; distortion rows also ``k1_*``).
        all_pass (bool): every row met its goals.
    """

    noise: str
    trials: int
    rows: list[dict]
    all_pass: bool

    def to_dict(self) -> dict:
        """The ``optics`` section of report.json."""
        return {
            "noise": self.noise,
            "trials": self.trials,
            "rows": self.rows,
            "all_pass": self.all_pass,
        }


def conditions(cfg: StudyConfig) -> list[dict]:
    """The stage's conditions: the f-numbers (distortion off), then the lenses
    (pinhole-sharp)."""
    out = [{"kind": "dof", "f_number": float(n)} for n in cfg.f_numbers]
    out += [
        {"kind": "distortion", "k1": float(k1), "k2": float(k2)}
        for k1, k2 in cfg.distortions
    ]
    return out


def condition_label(c: dict) -> str:
    """``f/5.6`` or ``k1 -0.2, k2 +0.05``."""
    if c["kind"] == "dof":
        return f"f/{c['f_number']:g}"
    return f"k1 {c['k1']:+g}, k2 {c['k2']:+g}"


def _clean(res: dict) -> dict:
    """The clean render's verification, summarised."""
    if "focal_length_px" not in res:
        return {"error": res.get("study_error", "no result")}
    f_true = res["true_focal_length_px"]
    err = res["focal_length_px"] - f_true
    out = {
        "f_true": f_true,
        "f": res["focal_length_px"],
        "sigma": res["std_px"],
        "ci95": res["ci95_px"],
        "error_pct": 100 * err / f_true,
        "inside": bool(res["inside"]),
    }
    lens = res.get("lens_distortion")
    if lens is not None:
        out["k1_estimated"] = lens.get("k1_estimated")
        out["k1_std"] = lens.get("k1_std")
        out["k1_error_pct"] = lens.get("k1_error_pct")
    if "optics" in res:
        o = res["optics"]
        out["blur_px"] = [o.get("blur_px_near"), o.get("blur_px_far")]
    return out


def recalibrated(res: dict, grid: dict, k1: float | None) -> dict:
    """The clean render's verification with its calibration redone by today's
    calibrator (the cached one was made when the render was, perhaps by older
    code); the rest of the verification (truth, optics) is kept."""
    if "focal_length_px" not in res:
        return res
    rec = focalgrid_trial(
        calibrate_fn(),
        grid["render"],
        alpha_deg=grid["alpha_deg"],
        principal_point=grid["principal_point"],
        estimate_distortion=grid.get("estimate_distortion"),
        reference_focal_px=grid["f_true"],
    )
    if not rec["ok"]:
        return {k: v for k, v in res.items() if k != "focal_length_px"} | {
            "study_error": rec["error"]
        }
    out = dict(res)
    out.update(
        focal_length_px=rec["f"],
        std_px=rec["std"],
        ci95_px=[rec["lo"], rec["hi"]],
        inside=rec["lo"] <= grid["f_true"] <= rec["hi"],
    )
    if k1 is not None and "k1" in rec:
        lens = {
            k: v
            for k, v in (res.get("lens_distortion") or {}).items()
            if k not in ("k1_std", "k2_std")  # the first calibration's
        }
        out["lens_distortion"] = {
            **lens,
            "k1_estimated": rec["k1"],
            "k1_error_pct": 100 * (rec["k1"] - k1) / k1,  # as addon.verify
        }
    return out


def _k1_trials(records: list[dict], k1: float) -> dict:
    """The trials' k1 estimates against the truth."""
    import numpy as np

    ks = np.array([r["k1"] for r in records if r.get("ok") and "k1" in r])
    if not len(ks):
        return {}
    return {
        "k1_mean": float(ks.mean()),
        "k1_std": float(ks.std(ddof=1)) if len(ks) > 1 else 0.0,
        "k1_rms_error_pct": float(100 * np.sqrt(np.mean((ks - k1) ** 2)) / abs(k1)),
    }


def optics_row(c: dict, res: dict, trials: dict) -> dict:
    """The report row of one condition.

    Args:
        c (dict): the condition (:func:`conditions`).
        res (dict): the clean render's verification result.
        trials (dict): :func:`study.trials.run_trials`'s result.

    Returns:
        dict: the row; ``clean_pass`` when the clean render's error is under
        :data:`GOAL_LENS_ERROR_PCT` with the truth inside (and, with distortion,
        k1 within :data:`GOAL_K1_ERROR_PCT`); ``coverage_pass`` when the trials'
        coverage is consistent with the goal's 90-98 % at their number: its
        Wilson 95 % interval meets that range (30 of 30 inside is consistent
        with 95 %, 16 of 30 is not; 200 of 200 is too wide).
    """
    fg = summarise(trials["focalgrid"])
    clean = _clean(res)
    row = {**c, "condition": condition_label(c), "clean": clean, "focalgrid": fg}
    ok = "f" in clean and abs(clean["error_pct"]) < GOAL_LENS_ERROR_PCT
    ok = ok and clean["inside"]
    if c["kind"] == "distortion":
        row.update(_k1_trials(trials["focalgrid"], c["k1"]))
        kerr = clean.get("k1_error_pct")
        ok = ok and kerr is not None and abs(kerr) < GOAL_K1_ERROR_PCT
    row["clean_pass"] = bool(ok)
    lo, hi = fg.get("coverage_ci95", (None, None))
    row["coverage_pass"] = lo is not None and (
        lo <= GOAL_COVERAGE[1] and hi >= GOAL_COVERAGE[0]
    )
    return row


def stage_optics(cfg: StudyConfig, renderer: Renderer) -> OpticsResult:
    """Every condition rendered once (cached), verified, then Monte Carlo'd."""
    from ...calib.synth import Degradation

    cam = cfg.cameras[0]
    d = Degradation(noise_frac=cfg.optics_noise)
    conds = conditions(cfg)
    bar = progress_bar(len(conds) * (cfg.optics_trials + 1), "real optics")
    rows = []
    for c in conds:
        label = condition_label(c)
        bar.set_postfix_str(f"render {label}")
        grid, res = render_optics(
            cfg,
            renderer,
            cam,
            f_number=c.get("f_number"),
            k1=c.get("k1"),
            k2=c.get("k2", 0.0),
        )
        res = recalibrated(res, grid, c.get("k1"))
        bar.update(1)
        bar.set_postfix_str(label)
        t = run_trials(
            cfg, f"optics-{label}-{d.label()}", d, cfg.optics_trials, grid=grid, bar=bar
        )
        rows.append(optics_row(c, res, t))
    bar.close()
    return OpticsResult(
        noise=d.label(),
        trials=cfg.optics_trials,
        rows=rows,
        all_pass=bool(rows) and all(r["clean_pass"] for r in rows),
    )
