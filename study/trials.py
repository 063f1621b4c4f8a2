"""Calibrations of the study's images and the Monte Carlo trials (cached per
condition in ``<cache>/mc-<config_key(spec)>.json``).

Every call of the calibrator in the study is here: :func:`calibrate_fn` (import)
and :func:`focalgrid_trial` (the call).
"""

from __future__ import annotations

import time

from ..calib.core import read_json
from .cache import (
    CACHED_TRIALS,
    calibrator_fingerprint,
    config_key,
    git_commit,
    utc_now,
    write_json,
)
from .config import StudyConfig

# --- the calibrator ---


def calibrate_fn():
    """The calibrator's ``calibrate`` function (its sources fingerprinted first, so
    that the cache keys name the code that runs)."""
    calibrator_fingerprint()
    from ..calib import calibrate

    return calibrate


def focalgrid_trial(
    calibrate,
    image,
    *,
    alpha_deg: float,
    principal_point,
    estimate_distortion: str | None = None,
    reference_focal_px: float | None = None,
    channel: str | None = None,
    keep_colour: bool = False,
) -> dict:
    """One focalgrid calibration of an image, timed.

    Args:
        calibrate: :func:`calib.pipeline.calibrate` (from :func:`calibrate_fn`).
        image (ndarray (H, W) | str): the image (grey levels) or its path.
        alpha_deg (float): angle between the families (degrees).
        principal_point (Sequence[float]): (cx, cy) in px.
        estimate_distortion (str | None): the distortion model to estimate
            (``k1``, ``k1k2``, ``division``). Defaults to None (a pinhole).
        reference_focal_px (float | None): express the estimated k1, k2 with this
            normaliser (the true f). Defaults to the calibrated f.
        channel (str | None): a colour image's plane (``g``, ``r``, ``b``,
            ``luma``). Defaults to None (the calibrator's default: green).
        keep_colour (bool): record the colour report's lateral CA (``ca``: r's and
            b's scale relative to green) and ``channel``. Defaults to False.

    Returns:
        dict: ``ok``, ``f`` (px), ``std`` (px), ``lo``, ``hi``, ``seconds``, and
        ``error`` (the message) when the calibrator failed; ``k1``, ``k2`` when
        the distortion was estimated.
    """
    from ..calib import CalibrationOptions, DetectionOptions, ImageOptions, LensOptions
    from ..calib.core import FocalgridError

    t0 = time.perf_counter()
    try:
        cal = calibrate(
            image,
            CalibrationOptions(
                angle_deg=float(alpha_deg),
                principal_point=tuple(principal_point),
                confidence=0.95,
                detection=DetectionOptions(target="grid"),
                lens=LensOptions(estimate=estimate_distortion),
                image=ImageOptions(channel=channel or "auto"),
            ),
        )
    except FocalgridError as exc:
        return {"ok": False, "seconds": time.perf_counter() - t0, "error": str(exc)}
    dt = time.perf_counter() - t0
    lo, hi = (float(v) for v in cal.ci95_px)
    rec = {
        "ok": True,
        "f": float(cal.focal_length_px),
        "std": float(cal.std_px),
        "lo": lo,
        "hi": hi,
        "seconds": dt,
    }
    d = cal.to_dict() if hasattr(cal, "to_dict") else {}
    for key in ("kappa_method", "kappa", "epsilon_px", "n_lines"):
        if key in d:
            rec[key] = d[key]
    colour = getattr(cal, "colour", None)
    if keep_colour and colour is not None:
        rec["channel"] = colour.channel
        rec["ca"] = {
            c: None if m is None else m.scale for c, m in colour.lateral_ca.items()
        }
        rec["green_sites"] = colour.green_sites.get("used")
    dist = getattr(cal, "distortion", None)
    if estimate_distortion is not None and dist is not None:
        k = dist.with_reference_focal(reference_focal_px or rec["f"])
        rec["k1"], rec["k2"] = float(k.k1), float(k.k2)
    return rec


# --- images ---


def load_grey(path: str):
    """A render as a grey-level array.

    Raises:
        InputError: the file cannot be read.
    """
    import cv2

    from ..calib.core import InputError

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"cannot read the render {path}")
    return img


# --- Monte Carlo ---


def _mc_spec(cfg, label, degradation, trials, grids, board, grid) -> dict:
    return {
        "kind": "mc",
        "label": label,
        "degradation": degradation.to_dict(),
        "trials": trials,
        "seed": cfg.seed,
        "grid": (grids[0]["key"] if len(grids) == 1 else [g["key"] for g in grids])
        if grids
        else None,
        "board": board and board["key"],
        "calibrator": calibrator_fingerprint() if grid is not None else None,
    }


def _grid_record(calibrate, img, grid: dict) -> dict:
    rec = focalgrid_trial(
        calibrate,
        img,
        alpha_deg=grid["alpha_deg"],
        principal_point=grid["principal_point"],
        estimate_distortion=grid.get("estimate_distortion"),
        reference_focal_px=grid["f_true"],
    )
    if rec["ok"]:
        rec["err"] = rec["f"] - grid["f_true"]
        rec["inside"] = rec["lo"] <= grid["f_true"] <= rec["hi"]
    return rec


def _board_record(img, board: dict) -> dict:
    from .checkerboard import CheckerboardParams, opencv_calibrate

    bparams = CheckerboardParams(
        inner_corners=tuple(board["board"]["inner_corners"]),
        width_mm=board["board"]["width_mm"],
        tilt_deg=board["board"]["tilt_deg"],
    )
    rec = opencv_calibrate(img, bparams, board["square_mm"], board["principal_point"])
    rec["ok"] = rec.pop("found")
    if rec["ok"]:
        rec["f"] = rec.pop("focal_length_px")
        rec["err"] = rec["f"] - board["f_true"]
    return rec


def run_trials(
    cfg: StudyConfig,
    label: str,
    degradation,
    trials: int,
    *,
    grid: dict | list[dict] | None = None,
    board: dict | None = None,
    bar=None,
) -> dict:
    """Degrade the clean render(s) ``trials`` times and calibrate each.

    Trial k of a condition uses the generator ``trial_rng(seed, label, k)`` for
    the grid and for the checkerboard alike (the same noise draws when the frames
    are the same size), and the two calibrations run one after the other.

    Args:
        cfg (StudyConfig): the study.
        label (str): the condition's name (part of the seeds).
        degradation (calib.degrade.Degradation): the condition.
        trials (int): how many.
        grid (dict | list[dict] | None): a :func:`study.renders.render_grid` entry
            to calibrate with focalgrid, or several renders of one scene (other
            seeds): trial k uses entry k mod their number.
        board (dict | None): a :func:`study.renders.render_checkerboard` entry for
            OpenCV.
        bar: a tqdm bar to advance per trial.

    Returns:
        dict: ``focalgrid`` and/or ``opencv``: lists of trial records; ``made``:
        when, at which commit and in how many seconds they were run.
    """
    grids = [grid] if isinstance(grid, dict) else list(grid or [])
    spec = _mc_spec(cfg, label, degradation, trials, grids, board, grid)
    return cached_trials(
        cfg,
        spec,
        trials,
        bar,
        lambda: _run_trials(cfg, label, degradation, trials, grids, board, bar),
    )


def cached_trials(cfg: StudyConfig, spec: dict, trials: int, bar, run) -> dict:
    """The trials that ``spec`` names, from ``<cache>/mc-<key>.json`` (the bar
    advanced by ``trials`` at once), or ``run()``'s (a dict of trial lists),
    stored there with when, at which commit and in how many seconds they ran."""
    path = cfg.cache_dir / f"mc-{config_key(spec)}.json"
    done = read_json(path)
    if done is not None:
        if bar is not None:
            bar.update(trials)
        CACHED_TRIALS.append(done.get("made") or {})
        return done
    t_start = time.perf_counter()
    made = {"date_utc": utc_now(), "git_commit": git_commit()}
    out = run()
    out["made"] = {**made, "seconds": round(time.perf_counter() - t_start, 1)}
    write_json(path, out)
    return out


def _run_trials(cfg, label, degradation, trials, grids, board, bar) -> dict:
    """:func:`run_trials`' trials, run."""
    from ..calib.synth import degrade, trial_rng

    calibrate = calibrate_fn() if grids else None
    grid_imgs = [load_grey(g["render"]) for g in grids]
    board_img = load_grey(board["render"]) if board is not None else None
    out: dict[str, list] = {}
    if grids:
        out["focalgrid"] = []
    if board is not None:
        out["opencv"] = []
    for k in range(trials):
        if grids:
            i = k % len(grids)
            img = degrade(grid_imgs[i], degradation, trial_rng(cfg.seed, label, k))
            out["focalgrid"].append(_grid_record(calibrate, img, grids[i]))
        if board is not None:
            img = degrade(board_img, degradation, trial_rng(cfg.seed, label, k))
            out["opencv"].append(_board_record(img, board))
        if bar is not None:
            bar.update(1)
    return out
