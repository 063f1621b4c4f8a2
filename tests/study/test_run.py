"""study/run.py: the whole study without Blender, through a renderer that draws
the patterns with calib/synth/synthetic.py (no light box, no Cycles noise;
tests/study/conftest.py)."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from focalgrid.study import CameraSpec, make_config, run_study
from focalgrid.study.report import format_report


@pytest.mark.slow
def test_study_without_blender(tmp_path, synthetic_renderer):
    cfg = make_config(
        tmp_path / "out",
        quick=True,
        cameras=(CameraSpec("35 mm", 35.0, (640, 360)),),
        trials=3,
        claim_trials=4,
        beta_trials=3,
        render_seeds=1,
        opencv=False,
        optics_trials=2,
    )
    fake = synthetic_renderer
    report = run_study(cfg, renderer=fake)
    assert report["errors"] == {} and report["complete"]
    assert report["machine"]["blender"] is None
    saved = json.loads((cfg.out_dir / "report.json").read_text())
    assert saved["lens"]["rows"][0]["label"] == "35 mm"
    row = saved["lens"]["rows"][0]
    assert abs(row["error_pct"]) < 1.0 and row["sigma"] > 0
    assert saved["lens"]["render_noise"]["pixel_noise_rms_grey"] == 0.0  # no Cycles
    assert [
        c["focalgrid"]["n"] + c["focalgrid"]["failures"]
        for c in saved["noise"]["conditions"]
    ] == [3] * 4
    assert "opencv" not in saved["noise"]
    assert saved["claim"]["square"]["alpha_deg"] == 90.0
    assert len(saved["beta"]["fixed_pattern_rows"]) == 3
    assert [r["condition"] for r in saved["optics"]["rows"]] == [
        "f/2.8",
        "f/22",
        "k1 -0.2, k2 +0.05",
    ]
    assert "fig_optics.png" in saved["figures"]
    assert (cfg.out_dir / "fig_optics.png").is_file()
    md = (cfg.out_dir / "report.md").read_text()
    assert md == format_report(saved)
    assert "## Against OpenCV" not in md and "## Noise study" in md
    assert "## Real optics" in md

    # Again: every render and every Monte Carlo condition comes from the cache.
    made = fake.renders
    again = run_study(cfg, renderer=fake)
    assert fake.renders == made
    assert again["noise"] == saved["noise"] and again["claim"] == saved["claim"]
    assert again["stage_runs"]["noise"]["cached_trials"]["conditions"] == 4

    # A subset: the other stages are kept from the previous report.
    sub = run_study(replace(cfg, stages=("claim",)), renderer=fake)
    assert sub["lens"] == again["lens"] and sub["beta"] == again["beta"]
    assert set(sub["stage_runs"]) == {"lens", "noise", "claim", "beta", "optics"}
    assert sub["optics"] == again["optics"]
