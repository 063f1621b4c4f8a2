"""study/config.py: the full and quick configurations and their overrides."""

from __future__ import annotations

from dataclasses import FrozenInstanceError
from pathlib import Path

import pytest

from focalgrid.study import STAGES, CameraSpec, StudyConfig, make_config
from focalgrid.study.config import (
    ASMADE_PRINTS,
    ASMADE_QUICK,
    full_cameras,
    noise_conditions,
    quick_cameras,
)


def test_stages_in_order():
    assert STAGES == ("lens", "noise", "claim", "beta", "optics", "asmade", "camera")


def test_quick_sizes():
    cfg = make_config("out/q", quick=True)
    assert cfg.quick and cfg.out_dir == Path("out/q")
    assert cfg.cameras == quick_cameras()
    assert [c.lens_mm for c in cfg.cameras] == [35.0, 85.0]
    assert (cfg.samples, cfg.trials, cfg.claim_trials, cfg.beta_trials) == (16, 8, 8, 6)
    assert cfg.betas_deg == (40.0, 49.1066053, 58.0)
    assert cfg.tilts_deg == (40.0, 50.0) and cfg.tilt_trials == 3
    assert (cfg.render_seeds, cfg.lens_seeds) == (2, 2)
    assert cfg.stages == STAGES and cfg.seed == 2026 and cfg.opencv
    assert cfg.asmade_prints == ASMADE_QUICK and len(ASMADE_QUICK) == 4


def test_full_sizes():
    cfg = make_config("out/f")
    assert not cfg.quick and cfg.cameras == full_cameras()
    assert len(cfg.cameras) == 9 and cfg.cameras[0].label == "35 mm"
    assert cfg.cameras[-1] == CameraSpec(
        "35 mm, shift (0.1, 0.05)", 35.0, (1920, 1080), shift_x=0.1, shift_y=0.05
    )
    assert (cfg.samples, cfg.trials, cfg.claim_trials) == (64, 100, 200)
    assert cfg.asmade_prints == ASMADE_PRINTS
    # every quick print is one of the full study's
    assert set(map(repr, ASMADE_QUICK)) <= set(map(repr, ASMADE_PRINTS))


def test_overrides_none_keeps_the_mode_default():
    cfg = make_config("o", quick=True, trials=3, samples=None, opencv=False)
    assert cfg.trials == 3 and cfg.samples == 16 and cfg.opencv is False
    with pytest.raises(TypeError):
        make_config("o", no_such_field=1)


def test_cache_dir():
    assert make_config("o").cache_dir == Path("o/cache")
    assert make_config("o", cache=Path("/c")).cache_dir == Path("/c")


def test_config_is_frozen():
    cfg = StudyConfig(out_dir=Path("x"))
    with pytest.raises(FrozenInstanceError):
        cfg.trials = 2  # type: ignore[misc]


def test_noise_conditions():
    quick = [d.label() for d in noise_conditions(True)]
    assert len(quick) == 4 and quick[0] == "noise 2 %"
    assert "gradient 30 % + noise 1 %" in quick
    full = noise_conditions(False)
    assert len(full) == 11
    assert all(d.noise_frac > 0 for d in full)  # every condition is random
