"""The camera pipeline stage (study/stages/camera.py) with a renderer that draws
the pattern analytically: its conditions, per-trial cameras, both methods'
statistics, the cache, the report's table."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.study import CameraSpec, make_config
from focalgrid.study.report import camera_section
from focalgrid.study.stages.camera import (
    camera_conditions,
    condition_row,
    stage_camera,
    trial_camera,
)


def test_conditions_cover_each_effect_and_all():
    full = [label for label, _ in camera_conditions(False)]
    for word in (
        "noise",
        "lateral CA",
        "vignetting",
        "bilinear",
        "edge-aware",
        "VNG",
        "sharpening",
        "JPEG",
        "rolling shutter",
        "all",
    ):
        assert any(word in label for label in full), word
    quick = camera_conditions(True)
    assert len(quick) == 4 and quick[-1][1] == {"random": True}


def test_trial_cameras():
    rng = np.random.default_rng(0)
    cams = [
        trial_camera({"bayer": "random", "demosaic": "vng"}, rng) for _ in range(20)
    ]
    assert len({c.bayer for c in cams}) == 4
    assert all(c.full_well_e == 20000.0 and c.demosaic == "vng" for c in cams)
    rs = trial_camera({"rolling": {"readout_s": 0.03, "omega_rad_s": [0.1, 0, 0]}}, rng)
    assert rs.rolling.readout_s == 0.03 and rs.rolling.omega_rad_s == (0.1, 0.0, 0.0)
    assert trial_camera({"random": True}, rng).bayer is not None


def test_condition_row_statistics():
    recs = [
        {
            "ok": True,
            "f": 101.0,
            "std": 0.5,
            "lo": 100.0,
            "hi": 102.0,
            "err": 1.0,
            "inside": True,
            "seconds": 0.1,
            "ca": {"r": 0.0011, "b": 0.002},
            "ca_true": {"r": 0.001, "b": 0.002},
        },
        {
            "ok": True,
            "f": 99.0,
            "std": 0.5,
            "lo": 98.0,
            "hi": 100.0,
            "err": -1.0,
            "inside": True,
            "seconds": 0.1,
            "ca": {"r": 0.0009, "b": 0.002},
            "ca_true": {"r": 0.001, "b": 0.002},
        },
        {"ok": False, "seconds": 0.1, "error": "no pattern"},
    ]
    row = condition_row("x", {}, {"g": recs, "luma": recs[:2]}, 100.0)
    assert row["g"]["n"] == 2 and row["g"]["failures"] == 1
    assert row["g"]["mean_z"] == 0 and row["g"]["max_abs_z"] == 2
    assert row["g"]["sd_z"] == pytest.approx(2 * np.sqrt(2))
    assert row["ca_error"]["r"] == pytest.approx(0.0, abs=1e-12)
    assert row["coverage_pass"] is False  # 100 % is above 98 %


def test_stage_runs_and_caches(tmp_path, synthetic_renderer):
    cfg = make_config(
        tmp_path / "out",
        quick=True,
        cameras=(CameraSpec("35 mm", 35.0, (640, 360)),),
        render_seeds=1,
        camera_trials=2,
    )
    fake = synthetic_renderer
    res = stage_camera(cfg, fake).to_dict()
    labels = [r["condition"] for r in res["conditions"]]
    assert labels == [label for label, _ in camera_conditions(True)]
    ca = res["conditions"][1]
    # lateral CA: luma far off, green near the truth
    assert abs(ca["luma"]["mean_z"]) > 5 and abs(ca["g"]["mean_z"]) < 4
    assert abs(ca["ca_error"]["r"]) < 1e-4
    again = stage_camera(cfg, fake).to_dict()
    assert again == res and fake.renders == 1
    md = "\n".join(camera_section(res))
    assert "| lateral CA (red +0.15 %, blue +0.10 %) |" in md
