"""The lens sweep: every camera through ``focalgrid verify``'s pipeline (one render,
one calibration each, resumable), each camera again with other Cycles seeds, and
the render's own sampling noise (two seeds of the first camera)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from ...calib.core import read_json
from ..cache import calibrator_fingerprint, config_key, write_json
from ..config import GOAL_LENS_ERROR_PCT, CameraSpec, StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_grid
from ..stats import wilson
from ..trials import calibrate_fn, focalgrid_trial, load_grey


@dataclass
class LensResult:
    """The lens stage's result.

    Args:
        rows (list[dict]): one per camera (``label``, ``f_true``, ``f``,
            ``sigma``, ``ci95``, ``error_px``, ``error_pct``, ``inside``,
            ``pass``, ...; or ``error`` when it failed).
        seeds (dict | None): the cameras with more Cycles seeds (None with one).
        render_noise (dict): the render's sampling noise.
        all_pass (bool): every row met the goal.
    """

    rows: list[dict]
    seeds: dict | None
    render_noise: dict
    all_pass: bool

    def to_dict(self) -> dict:
        """The ``lens`` section of report.json."""
        return {
            "rows": self.rows,
            "seeds": self.seeds,
            "render_noise": self.render_noise,
            "all_pass": self.all_pass,
        }


def lens_row(cam: CameraSpec, res: dict) -> dict:
    """The table row of one camera from its verification result.

    Args:
        cam (CameraSpec): the camera.
        res (dict): its ``result.json`` (``study_error`` if it failed).

    Returns:
        dict: the row; ``pass`` when the truth is inside the interval and the
        error is under :data:`GOAL_LENS_ERROR_PCT`.
    """
    if "focal_length_px" not in res:
        return {
            "label": cam.label,
            "lens_mm": cam.lens_mm,
            "resolution": list(cam.resolution),
            "error": res.get("study_error", "no result"),
            "pass": False,
        }
    f_true = res["true_focal_length_px"]
    err = res["focal_length_px"] - f_true
    return {
        "label": cam.label,
        "lens_mm": cam.lens_mm,
        "resolution": list(cam.resolution),
        "shift": [cam.shift_x, cam.shift_y],
        "principal_point": res["principal_point_px"],
        "lines_per_family": res["lines_per_family"],
        "f_true": f_true,
        "f": res["focal_length_px"],
        "sigma": res["std_px"],
        "ci95": res["ci95_px"],
        "error_px": err,
        "error_pct": 100.0 * err / f_true,
        "inside": bool(res["inside"]),
        "render_seconds": res.get("render_seconds"),
        "calibrate_seconds": res.get("calibrate_seconds"),
        "pass": bool(res["inside"]) and abs(100.0 * err / f_true) < GOAL_LENS_ERROR_PCT,
    }


def _verify_camera(cfg: StudyConfig, renderer: Renderer, cam: CameraSpec):
    """One camera's cached verification result, and the calibrator's absence
    (an exception to raise after the other cameras) or None."""
    from ...calib.core import FocalgridError

    spec = {"kind": "verify", "camera": asdict(cam), "samples": cfg.samples}
    folder = cfg.cache_dir / config_key(spec)
    res = read_json(folder / "result.json")
    rendered = bool(res and Path(res.get("render", "")).is_file())
    fp = calibrator_fingerprint()
    if rendered and ("focal_length_px" not in res or res.get("study_calibrator") != fp):
        # Rendered by an earlier run, not (or differently) calibrated.
        try:
            res = calibrate_cached(res, folder)
        except FocalgridError as exc:
            res = {**res, "study_error": f"{type(exc).__name__}: {exc}"}
    elif not rendered:
        try:
            res = renderer.verify_camera(cam, folder, samples=cfg.samples)
            res["study_calibrator"] = fp
            write_json(folder / "result.json", res)
        except FocalgridError as exc:
            res = read_json(folder / "result.json") or {}
            res["study_error"] = f"{type(exc).__name__}: {exc}"
            if "not available" in str(exc):
                return res, exc  # render the others; report it at the end
    return res, None


def stage_lens(cfg: StudyConfig, renderer: Renderer) -> LensResult:
    """The lens sweep (one :meth:`Renderer.verify_camera` per camera, resumable),
    the cameras with more seeds and the render-noise check (two Cycles seeds).

    Raises:
        FocalgridError: the calibrator is not available (after every camera is
            rendered).
    """
    rows = []
    missing = None
    bar = progress_bar(len(cfg.cameras) + 1, "lens sweep")
    for cam in cfg.cameras:
        bar.set_postfix_str(cam.label)
        res, absent = _verify_camera(cfg, renderer, cam)
        missing = absent or missing
        rows.append(lens_row(cam, res))
        bar.update(1)
    bar.close()
    if missing is not None:
        raise missing
    seeds = lens_seeds(cfg, renderer, rows)
    render_noise = _render_noise(cfg, renderer)
    return LensResult(
        rows=rows,
        seeds=seeds,
        render_noise=render_noise,
        all_pass=all(r["pass"] for r in rows),
    )


def _render_noise(cfg: StudyConfig, renderer: Renderer) -> dict:
    """The first camera rendered with a second Cycles seed: the render's own
    sampling noise in grey levels and in f."""
    import numpy as np

    bar = progress_bar(1, "render noise")
    bar.set_postfix_str("render noise (seed 1)")
    cam = cfg.cameras[0]
    a = render_grid(cfg, renderer, cam, seed=0)
    b = render_grid(cfg, renderer, cam, seed=1)
    ia = load_grey(a["render"]).astype(float)
    ib = load_grey(b["render"]).astype(float)
    calibrate = calibrate_fn()
    ra = focalgrid_trial(
        calibrate,
        ia.astype(np.uint8),
        alpha_deg=a["alpha_deg"],
        principal_point=a["principal_point"],
    )
    rb = focalgrid_trial(
        calibrate,
        ib.astype(np.uint8),
        alpha_deg=b["alpha_deg"],
        principal_point=b["principal_point"],
    )
    diff = ia - ib
    out = {
        "camera": cam.label,
        "samples": cfg.samples,
        "pixel_noise_rms_grey": float(np.sqrt(np.mean(diff**2)) / math.sqrt(2)),
        "pixel_noise_rms_grey_max_in_edges": float(
            np.sqrt(np.mean(diff[np.abs(diff) > 0] ** 2)) / math.sqrt(2)
        )
        if np.any(diff)
        else 0.0,
        "f_seed0": ra.get("f"),
        "f_seed1": rb.get("f"),
        "sigma": ra.get("std"),
        "f_difference_px": (ra["f"] - rb["f"]) if ra["ok"] and rb["ok"] else None,
    }
    bar.update(1)
    bar.close()
    return out


def _seed_record(seed: int, rec: dict, f_true: float) -> dict:
    if not rec["ok"]:
        return {"seed": seed, "error": rec["error"], "inside": False}
    return {
        "seed": seed,
        "error_px": rec["f"] - f_true,
        "sigma": rec["std"],
        "inside": rec["lo"] <= f_true <= rec["hi"],
    }


def seeds_summary(n: int, cameras: list[dict]) -> dict:
    """Coverage and error/σ over every render of every camera.

    Args:
        n (int): Cycles seeds per camera.
        cameras (list[dict]): ``label`` and ``renders`` (``error_px``,
            ``sigma``, ``inside`` per seed) per camera.

    Returns:
        dict: ``seeds``, ``cameras``, ``renders``, ``inside``, ``coverage``,
        ``coverage_ci`` (Wilson), ``z_mean``, ``z_std`` (of error/σ).
    """
    import numpy as np

    flat = [r for c in cameras for r in c["renders"]]
    k = sum(bool(r["inside"]) for r in flat)
    z = [r["error_px"] / r["sigma"] for r in flat if r.get("sigma")]
    return {
        "seeds": n,
        "cameras": cameras,
        "renders": len(flat),
        "inside": k,
        "coverage": k / len(flat) if flat else None,
        "coverage_ci": list(wilson(k, len(flat))) if flat else None,
        "z_mean": float(np.mean(z)) if z else None,
        "z_std": float(np.std(z, ddof=1)) if len(z) > 1 else None,
    }


def lens_seeds(cfg: StudyConfig, renderer: Renderer, rows: list[dict]) -> dict | None:
    """Every lens-sweep camera rendered with Cycles seeds 1 .. lens_seeds - 1 too
    (the row itself is seed 0): on a clean render the only error is the render's
    own sampling noise, so whether one interval holds the truth is one draw; over
    several seeds it is a coverage."""
    n = max(1, int(cfg.lens_seeds))
    if n < 2:
        return None
    calibrate = calibrate_fn()
    bar = progress_bar(len(cfg.cameras) * (n - 1), "lens sweep, more seeds")
    out = []
    for cam, row in zip(cfg.cameras, rows, strict=True):
        per = []
        if "f" in row:
            per.append(
                {
                    "seed": 0,
                    "error_px": row["error_px"],
                    "sigma": row["sigma"],
                    "inside": row["inside"],
                }
            )
        for seed in range(1, n):
            bar.set_postfix_str(f"{cam.label}, seed {seed}")
            g = render_grid(cfg, renderer, cam, seed=seed)
            rec = focalgrid_trial(
                calibrate,
                load_grey(g["render"]),
                alpha_deg=g["alpha_deg"],
                principal_point=g["principal_point"],
            )
            per.append(_seed_record(seed, rec, g["f_true"]))
            bar.update(1)
        out.append({"label": cam.label, "renders": per})
    bar.close()
    return seeds_summary(n, out)


def calibrate_cached(res: dict, folder: Path) -> dict:
    """Complete a verification result whose render exists but whose calibration
    does not (the same call as ``addon.verify.render_and_calibrate`` makes)."""
    calibrate = calibrate_fn()
    rec = focalgrid_trial(
        calibrate,
        res["render"],
        alpha_deg=res["alpha_deg"],
        principal_point=res["principal_point_px"],
    )
    if not rec["ok"]:
        from ...calib.core import PatternNotFoundError

        raise PatternNotFoundError(f"{res['render']}: {rec['error']}")
    f_true = res["true_focal_length_px"]
    res = dict(res)
    res.update(
        {
            "focal_length_px": rec["f"],
            "std_px": rec["std"],
            "ci95_px": [rec["lo"], rec["hi"]],
            "inside": rec["lo"] <= f_true <= rec["hi"],
            "error_px": rec["f"] - f_true,
            "calibrate_seconds": round(rec["seconds"], 3),
            "study_calibrator": calibrator_fingerprint(),
        }
    )
    write_json(folder / "result.json", res)
    return res
