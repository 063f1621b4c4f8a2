"""The pattern as made: renders of mis-made prints (x/y scale mismatch, skew, bow)
calibrated with the designed angle, their f shift against the one the design's
fabrication error budget predicts (``Design.tolerances``, docs/tolerances.md).

Each print is rendered with the renderer's ``print_error`` (the strokes moved by
``calib.pattern.print_points``), clean, and calibrated once; so is the exact print
at the same pose. The measured shift is the difference of the two f's, its σ the
two calibrations' σ in quadrature. The budget's prediction is first order: each
error times its sensitivity at that pose (``calib.pattern.predicted_shift_pct``);
the line-level value (the detector's lines on the whole print, nonlinear terms
included) is reported beside it. Where the prediction is at least
:data:`study.config.ASMADE_MIN_Z` σ, the measured shift must be within
:data:`study.config.GOAL_ASMADE_REL` of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..cache import calibrator_fingerprint, write_json
from ..config import ASMADE_MIN_Z, GOAL_ASMADE_REL, StudyConfig
from ..progress import bar as progress_bar
from ..renderer import Renderer
from ..renders import render_grid
from ..trials import calibrate_fn, focalgrid_trial


@dataclass
class AsmadeResult:
    """The as-made stage's result.

    Args:
        rows (list[dict]): one per print (see :func:`print_row`).
        baselines (list[dict]): the exact print's calibration at each pose.
        min_z (float): a shift is checked from this many σ.
        rel_tolerance (float): checked shifts must be within this fraction.
        summary (dict): ``checked``, ``confirmed``, ``all_confirmed``,
            ``worst_rel_error`` (of the checked rows).
    """

    rows: list[dict]
    baselines: list[dict]
    min_z: float = ASMADE_MIN_Z
    rel_tolerance: float = GOAL_ASMADE_REL
    summary: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``asmade`` section of report.json."""
        return {
            "rows": self.rows,
            "baselines": self.baselines,
            "min_z": self.min_z,
            "rel_tolerance": self.rel_tolerance,
            **self.summary,
        }


def calibrate_render(grid: dict) -> dict:
    """The calibration of a clean render (cached beside it as
    ``calibration.json`` for this calibrator's sources)."""
    from ...calib.core import read_json

    path = Path(grid["render"]).with_name("calibration.json")
    fp = calibrator_fingerprint()
    old = read_json(path)
    if old and old.get("calibrator") == fp:
        return old
    rec = focalgrid_trial(
        calibrate_fn(),
        grid["render"],
        alpha_deg=grid["alpha_deg"],
        principal_point=grid["principal_point"],
    )
    rec["calibrator"] = fp
    write_json(path, rec)
    return rec


def _predictions(grid: dict, error) -> tuple[float | None, float | None]:
    """(the budget's first-order shift, the line-level shift) in % of f, from the
    render's own design (its pose)."""
    import numpy as np

    from ...calib.pattern import Design, line_level_focal, predicted_shift_pct

    design = Design.load(grid["design"])
    first = predicted_shift_pct(design.tolerances.at_pose, error)
    f = line_level_focal(design, [np.asarray(design.T_cam_plate)], [error])[0, 0]
    f0 = design.camera.focal_length_px
    line = None if not math.isfinite(f) else 100.0 * (f / f0 - 1.0)
    return first, line


def print_row(tilt, error, grid: dict, rec: dict, base: dict) -> dict:
    """One print's row: its prediction, its measured shift and the check."""
    first, line = _predictions(grid, error)
    f_true = grid["f_true"]
    row = {
        "label": error.label(),
        "tilt_deg": tilt,
        "print_error": error.to_dict(),
        "predicted_pct": first,
        "line_level_pct": line,
        "ok": rec["ok"] and base["ok"],
    }
    if not row["ok"]:
        row["error"] = rec.get("error") or base.get("error")
        row.update(checked=False, confirmed=False)
        return row
    sigma = 100.0 * math.hypot(rec["std"], base["std"]) / f_true
    measured = 100.0 * (rec["f"] - base["f"]) / f_true
    z = None if first is None or sigma <= 0 else abs(first) / sigma
    checked = z is not None and z >= ASMADE_MIN_Z
    rel = None if not first else measured / first - 1.0
    row.update(
        measured_pct=measured,
        sigma_pct=sigma,
        z_predicted=z,
        checked=checked,
        rel_error=rel,
        confirmed=bool(checked and abs(rel) <= GOAL_ASMADE_REL),
        n_lines=rec.get("n_lines"),
    )
    return row


def summary(rows: list[dict]) -> dict:
    """How many rows were checked and confirmed, and the worst checked one."""
    checked = [r for r in rows if r["checked"]]
    return {
        "checked": len(checked),
        "confirmed": sum(r["confirmed"] for r in checked),
        "all_confirmed": bool(checked) and all(r["confirmed"] for r in checked),
        "worst_rel_error": max((abs(r["rel_error"]) for r in checked), default=None),
    }


def stage_asmade(cfg: StudyConfig, renderer: Renderer) -> AsmadeResult:
    """Mis-made prints rendered and calibrated with the designed angle, against
    the design's fabrication error budget."""
    from ...calib.pattern import PrintError

    cam = cfg.cameras[0]
    prints = [(t, PrintError.from_dict(e)) for t, e in cfg.asmade_prints]
    tilts = sorted({t for t, _ in prints}, key=lambda t: -1.0 if t is None else t)
    bar = progress_bar(len(tilts) + len(prints), "prints as made")
    base, baselines = {}, []
    for t in tilts:
        bar.set_postfix_str("exact print" + ("" if t is None else f", tilt {t:g}°"))
        g = render_grid(cfg, renderer, cam, tilt_deg=t)
        base[t] = calibrate_render(g)
        baselines.append({"tilt_deg": t, **_brief(base[t], g)})
        bar.update(1)
    rows = []
    for t, err in prints:
        bar.set_postfix_str(err.label() + ("" if t is None else f", tilt {t:g}°"))
        g = render_grid(cfg, renderer, cam, tilt_deg=t, print_error=err.to_dict())
        rows.append(print_row(t, err, g, calibrate_render(g), base[t]))
        bar.update(1)
    bar.close()
    return AsmadeResult(rows=rows, baselines=baselines, summary=summary(rows))


def _brief(rec: dict, grid: dict) -> dict:
    out = {"ok": rec["ok"], "f_true": grid["f_true"]}
    if rec["ok"]:
        out.update(
            error_pct=100.0 * (rec["f"] - grid["f_true"]) / grid["f_true"],
            sigma_pct=100.0 * rec["std"] / grid["f_true"],
        )
    return out
