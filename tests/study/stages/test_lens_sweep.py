"""study/stages/lens_sweep.py: a camera's row and its goal (the truth inside the
interval and the error under 0.05 %), the seeds' coverage (with its Wilson
interval) and z-scores, a render calibrated after the fact, and the stage with
the synthetic renderer: resumable from its cache."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core import read_json
from focalgrid.calib.core.errors import PatternNotFoundError
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth.synthetic import render_design
from focalgrid.study import CameraSpec
from focalgrid.study.stages.lens_sweep import (
    calibrate_cached,
    lens_row,
    seeds_summary,
    stage_lens,
)
from focalgrid.study.stats import wilson

CAM = CameraSpec("35 mm", 35.0, (640, 360))


def _result(f, lo, hi, f_true=1000.0):
    return {
        "true_focal_length_px": f_true,
        "focal_length_px": f,
        "std_px": (hi - lo) / 3.92,
        "ci95_px": [lo, hi],
        "inside": lo <= f_true <= hi,
        "principal_point_px": [319.5, 179.5],
        "lines_per_family": 9,
    }


def test_a_cameras_row_and_its_goal():
    row = lens_row(CAM, _result(1000.3, 999.0, 1001.0))
    assert row["error_px"] == pytest.approx(0.3)
    assert row["error_pct"] == pytest.approx(0.03) and row["pass"]
    assert not lens_row(CAM, _result(1000.6, 999.0, 1001.0))["pass"]  # 0.06 %
    assert not lens_row(CAM, _result(1000.3, 1000.1, 1000.5))["pass"]  # outside
    failed = lens_row(CAM, {"study_error": "PatternNotFoundError: no lines"})
    assert failed["error"].startswith("PatternNotFoundError") and not failed["pass"]
    assert lens_row(CAM, {})["error"] == "no result"


def test_the_seeds_summary():
    renders = [
        {"error_px": e, "sigma": s, "inside": i}
        for e, s, i in [(0.1, 0.1, True), (-0.3, 0.1, False), (0.05, 0.2, True)]
    ]
    cams = [
        {"label": "a", "renders": renders[:2]},
        {"label": "b", "renders": renders[2:]},
    ]
    s = seeds_summary(2, cams)
    assert (s["renders"], s["inside"]) == (3, 2)
    assert s["coverage"] == pytest.approx(2 / 3)
    assert s["coverage_ci"] == list(wilson(2, 3))
    z = np.array([1.0, -3.0, 0.25])
    assert s["z_mean"] == pytest.approx(z.mean()) and s["z_std"] == pytest.approx(
        z.std(ddof=1)
    )
    empty = seeds_summary(2, [])
    assert empty["coverage"] is None and empty["z_std"] is None


def test_calibrate_cached(tmp_path):
    cam = Camera(500.0, 640, 360)
    design = design_pattern(DesignParams(camera=cam))
    cv2.imwrite(str(tmp_path / "render.png"), render_design(design).image)
    res = {
        "render": str(tmp_path / "render.png"),
        "alpha_deg": design.alpha_deg,
        "principal_point_px": list(cam.principal_point_px),
        "true_focal_length_px": 500.0,
    }
    out = calibrate_cached(res, tmp_path)
    lo, hi = out["ci95_px"]
    assert out["inside"] == (lo <= 500.0 <= hi)
    assert out["error_px"] == pytest.approx(out["focal_length_px"] - 500.0)
    assert abs(out["error_px"]) < 0.5 and out["std_px"] > 0
    assert read_json(tmp_path / "result.json") == out
    assert "focal_length_px" not in res  # the caller's dict is not changed
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((360, 640), 200, np.uint8))
    with pytest.raises(PatternNotFoundError, match=r"blank\.png"):
        calibrate_cached({**res, "render": str(tmp_path / "blank.png")}, tmp_path)


def test_the_stage_resumes_from_its_cache(small_config, synthetic_renderer):
    cfg = small_config(lens_seeds=2)
    d = stage_lens(cfg, synthetic_renderer).to_dict()
    (row,) = d["rows"]
    assert row["label"] == "35 mm" and abs(row["error_pct"]) < 0.01
    assert d["all_pass"] == row["pass"]
    assert d["seeds"]["renders"] == 2
    # the synthetic renderer has no sampling noise: the two seeds are the same
    assert d["render_noise"]["pixel_noise_rms_grey"] == 0.0
    assert d["render_noise"]["f_difference_px"] == 0.0
    made = synthetic_renderer.renders
    assert stage_lens(cfg, synthetic_renderer).to_dict() == d
    assert synthetic_renderer.renders == made
