"""study/stages/noise.py: a condition's row and its goals (coverage within
90-98 %, RMS / sigma within 25 % of 1, against OpenCV half its RMS in a fifth of
its time with no failures), and the stage with the synthetic renderer: every
condition of the quick study, its trials cycling through the renders' seeds."""

from __future__ import annotations

import pytest

from focalgrid.calib.synth import Degradation
from focalgrid.study.config import noise_conditions
from focalgrid.study.stages.noise import condition_row, stage_noise

COND = Degradation(noise_frac=0.02)


def _fg(n=40, inside=38, err=0.1, std=0.1, seconds=0.05):
    return [
        {"ok": True, "err": err * (-1) ** k, "std": std, "inside": k < inside,
         "seconds": seconds}
        for k in range(n)
    ]  # fmt: skip


def _cv(n=40, err=0.5, seconds=0.5, failures=0):
    ok = [{"ok": True, "err": err * (-1) ** k, "seconds": seconds} for k in range(n)]
    return ok + [{"ok": False, "error": "not found", "seconds": seconds}] * failures


def test_the_goals_of_a_condition():
    row = condition_row(COND, {"focalgrid": _fg()}, with_opencv=False)
    assert row["condition"] == COND.label() and row["degradation"] == COND.to_dict()
    assert row["coverage_pass"] and row["rms_pass"] and "opencv" not in row
    assert not condition_row(COND, {"focalgrid": _fg(inside=40)}, with_opencv=False)[
        "coverage_pass"
    ]  # 100 %: the interval is too wide
    assert not condition_row(COND, {"focalgrid": _fg(inside=34)}, with_opencv=False)[
        "coverage_pass"
    ]  # 85 %
    assert not condition_row(COND, {"focalgrid": _fg(err=0.13)}, with_opencv=False)[
        "rms_pass"
    ]  # RMS 1.3 sigma
    assert not condition_row(COND, {"focalgrid": []}, with_opencv=False)["rms_pass"]


def test_against_opencv():
    row = condition_row(COND, {"focalgrid": _fg(), "opencv": _cv()}, with_opencv=True)
    assert row["rms_ratio"] == pytest.approx(0.1 / 0.5)
    assert row["time_ratio"] == pytest.approx(0.05 / 0.5)
    assert row["opencv_pass"]
    slow = condition_row(
        COND, {"focalgrid": _fg(seconds=0.2), "opencv": _cv()}, with_opencv=True
    )
    assert not slow["opencv_pass"]  # 0.4 of OpenCV's time: not a fifth
    close = condition_row(
        COND, {"focalgrid": _fg(), "opencv": _cv(err=0.15)}, with_opencv=True
    )
    assert not close["opencv_pass"]  # 2/3 of OpenCV's RMS: not half
    failing = condition_row(
        COND, {"focalgrid": _fg(), "opencv": _cv(failures=1)}, with_opencv=True
    )
    assert failing["opencv"]["failures"] == 1 and not failing["opencv_pass"]


def test_the_stage(small_config, synthetic_renderer):
    cfg = small_config(trials=3, render_seeds=2, opencv=False)
    d = stage_noise(cfg, synthetic_renderer).to_dict()
    assert [c["seed"] for c in synthetic_renderer.grid_calls] == [0, 1]
    assert [c["condition"] for c in d["conditions"]] == [
        c.label() for c in noise_conditions(True)
    ]
    for c in d["conditions"]:
        assert c["focalgrid"]["n"] + c["focalgrid"]["failures"] == 3
    assert d["render_seeds"] == 2 and d["trials"] == 3 and "opencv" not in d
    assert d["camera"] == "35 mm" and d["lines_per_family"] > 0
