"""study/trials.py: one calibration of a study image (the options it is asked
with, its record, a refusal recorded, a bug not hidden), the renders read as
grey, and a Monte Carlo condition: each trial a seeded degradation of the clean
render, calibrated, its error against the truth, the condition cached."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError, PatternNotFoundError
from focalgrid.calib.options import Target
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import Degradation, degrade, trial_rng
from focalgrid.calib.synth.synthetic import render_design
from focalgrid.study import make_config
from focalgrid.study import trials as tr

PP = (319.5, 179.5)


def _fake_calibrate(calls):
    def calibrate(image, options):
        calls.append(options)
        return SimpleNamespace(
            focal_length_px=500.0,
            std_px=1.0,
            ci95_px=(498.0, 502.0),
            to_dict=lambda: {"kappa": 0.1, "n_lines": [9, 9], "other": 1},
            distortion=None,
        )

    return calibrate


def test_a_trial_asks_for_what_the_study_measures():
    calls = []
    rec = tr.focalgrid_trial(
        _fake_calibrate(calls), "x.png", alpha_deg=66.4, principal_point=PP
    )
    (o,) = calls
    assert o.angle_deg == 66.4 and o.principal_point == PP
    assert o.confidence == 0.95 and o.detection.target == Target.GRID
    assert o.lens.estimate is None
    assert {k: rec[k] for k in ("ok", "f", "std", "lo", "hi")} == {
        "ok": True, "f": 500.0, "std": 1.0, "lo": 498.0, "hi": 502.0,
    }  # fmt: skip
    assert rec["kappa"] == 0.1 and rec["n_lines"] == [9, 9] and "other" not in rec
    assert rec["seconds"] >= 0


def test_a_refusal_is_a_record_and_a_bug_is_raised():
    def refuses(image, options):
        raise PatternNotFoundError("no lines")

    rec = tr.focalgrid_trial(refuses, "x.png", alpha_deg=66.4, principal_point=PP)
    assert rec["ok"] is False and rec["error"] == "no lines"

    def breaks(image, options):
        raise ZeroDivisionError

    with pytest.raises(ZeroDivisionError):
        tr.focalgrid_trial(breaks, "x.png", alpha_deg=66.4, principal_point=PP)


def test_load_grey(tmp_path):
    img = np.random.default_rng(0).integers(0, 256, (20, 30), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), img)
    np.testing.assert_array_equal(tr.load_grey(tmp_path / "g.png"), img)
    colour = np.zeros((20, 30, 3), np.uint8)
    colour[..., 1] = 200  # green: a grey level, not three channels
    cv2.imwrite(str(tmp_path / "c.png"), colour)
    grey = tr.load_grey(tmp_path / "c.png")
    assert grey.shape == (20, 30) and 0 < grey.min() == grey.max() < 200
    with pytest.raises(InputError, match="cannot read the render"):
        tr.load_grey(tmp_path / "missing.png")


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """A clean render and its truth, as study.renders.render_grid records it."""
    cam = Camera(500.0, 640, 360)
    design = design_pattern(DesignParams(camera=cam))
    path = tmp_path_factory.mktemp("grid") / "render.png"
    cv2.imwrite(str(path), render_design(design).image)
    return {
        "key": "test-grid",
        "render": str(path),
        "alpha_deg": design.alpha_deg,
        "principal_point": list(cam.principal_point_px),
        "f_true": cam.focal_length_px,
    }


def test_a_condition_is_seeded_calibrated_and_cached(grid, tmp_path, monkeypatch):
    cfg = make_config(tmp_path, quick=True, seed=11)
    cond = Degradation(noise_frac=0.02, blur_px=0.5)
    ticks = []
    bar = SimpleNamespace(update=ticks.append)
    out = tr.run_trials(cfg, "noise 2 %", cond, 3, grid=grid, bar=bar)
    recs = out["focalgrid"]
    assert len(recs) == 3 and ticks == [1, 1, 1]
    assert "opencv" not in out and out["made"]["seconds"] >= 0
    calibrate = tr.calibrate_fn()
    clean = tr.load_grey(grid["render"])
    for k, rec in enumerate(recs):
        # trial k: the clean render degraded with the trial's own generator
        img = degrade(clean, cond, trial_rng(11, "noise 2 %", k))
        again = tr.focalgrid_trial(
            calibrate,
            img,
            alpha_deg=grid["alpha_deg"],
            principal_point=grid["principal_point"],
        )
        assert rec["f"] == again["f"] and rec["std"] == again["std"]
        assert rec["err"] == rec["f"] - grid["f_true"]
        assert rec["inside"] == (rec["lo"] <= grid["f_true"] <= rec["hi"])
    assert len({r["f"] for r in recs}) == 3  # independent draws
    # the second time from the cache: the calibrator is not called
    monkeypatch.setattr(tr, "calibrate_fn", lambda: pytest.fail("recalibrated"))
    cached = tr.run_trials(cfg, "noise 2 %", cond, 3, grid=grid, bar=bar)
    assert cached == out and ticks[-1] == 3
    assert len(list(cfg.cache_dir.glob("mc-*.json"))) == 1


def test_another_condition_is_another_cache_entry(grid, tmp_path):
    cfg = make_config(tmp_path, quick=True)
    tr.run_trials(cfg, "a", Degradation(noise_frac=0.01), 1, grid=grid)
    tr.run_trials(cfg, "a", Degradation(noise_frac=0.02), 1, grid=grid)
    tr.run_trials(cfg, "b", Degradation(noise_frac=0.02), 1, grid=grid)
    tr.run_trials(cfg, "b", Degradation(noise_frac=0.02), 2, grid=grid)
    assert len(list(cfg.cache_dir.glob("mc-*.json"))) == 4
