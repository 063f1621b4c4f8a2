"""study/cache.py: configuration keys, the calibrator fingerprint and the
provenance of cached trials."""

from __future__ import annotations

import hashlib
import json

from focalgrid.study import cache
from focalgrid.study.cache import (
    cache_provenance,
    config_key,
    fingerprint_sources,
    stage_run,
)


def test_config_key_by_hand():
    spec = {"kind": "grid", "seed": 0}
    text = json.dumps({"v": cache.CACHE_VERSION, **spec}, sort_keys=True)
    assert config_key(spec) == hashlib.sha1(text.encode()).hexdigest()[:16]
    assert config_key({"seed": 0, "kind": "grid"}) == config_key(spec)  # sorted
    assert config_key({"kind": "grid", "seed": 1}) != config_key(spec)


def test_config_key_is_stable():
    """The cache keys must not change (renders and trials are cached under them):
    the key of the quick study's 35 mm seed-0 grid render, as the study made it
    before the restructuring."""
    spec = {
        "kind": "grid",
        "camera": {
            "label": "35 mm",
            "lens_mm": 35.0,
            "resolution": (640, 360),
            "sensor_width_mm": 36.0,
            "shift_x": 0.0,
            "shift_y": 0.0,
        },
        "samples": 16,
        "alpha_deg": None,
        "beta_deg": None,
        "lines": None,
        "distance_mm": None,
        "seed": 0,
    }
    assert config_key(spec) == "870ec63594272e4c"


def test_fingerprint_ignores_the_excluded_modules(tmp_path):
    (tmp_path / "estimate").mkdir()
    (tmp_path / "synth").mkdir()
    (tmp_path / "estimate" / "focal.py").write_text("x = 1\n")
    (tmp_path / "synth" / "degrade.py").write_text("y = 1\n")
    a = fingerprint_sources(tmp_path)
    (tmp_path / "synth" / "degrade.py").write_text("y = 2\n")
    assert fingerprint_sources(tmp_path) == a
    # a module in a room below calib/ counts (the glob is recursive)
    (tmp_path / "estimate" / "focal.py").write_text("x = 2\n")
    assert fingerprint_sources(tmp_path) != a
    assert len(a) == 12


def test_fingerprint_excludes_only_modules_that_exist():
    """Every excluded path names a module of calib/ (a move would otherwise
    silently start fingerprinting it, or leave a stale name)."""
    for rel in cache.FINGERPRINT_EXCLUDED:
        assert (cache.ROOT / "calib" / rel).is_file(), rel


def test_calibrator_fingerprint_is_of_calib():
    assert cache.calibrator_fingerprint() == fingerprint_sources(cache.ROOT / "calib")
    assert (cache.ROOT / "calib" / "pipeline.py").is_file()


def test_cache_provenance():
    assert cache_provenance([]) is None
    p = cache_provenance(
        [
            {"date_utc": "2026-01-02 00:00:00", "git_commit": "b", "seconds": 1.25},
            {"date_utc": "2026-01-01 00:00:00", "git_commit": "a", "seconds": 2.0},
            {"git_commit": "a"},
            {},
        ]
    )
    assert p == {
        "conditions": 4,
        "first_utc": "2026-01-01 00:00:00",
        "last_utc": "2026-01-02 00:00:00",
        "commits": ["a", "b"],
        "seconds": 3.2,
        "unknown": 2,
    }


def test_stage_run():
    m = {"date_utc": "d", "git_commit": "c", "calibrator_fingerprint": "f", "x": 1}
    assert stage_run(m, 2.5) == {
        "date_utc": "d",
        "git_commit": "c",
        "calibrator_fingerprint": "f",
        "seconds": 2.5,
    }
    assert stage_run({}, None)["date_utc"] is None


def test_machine_info_takes_the_renderers_version():
    m = cache.machine_info(blender="9.9 test")
    assert m["blender"] == "9.9 test"
    assert m["calibrator_fingerprint"] == cache.calibrator_fingerprint()
    assert set(m) >= {"date_utc", "host", "cpu", "python", "opencv", "numpy"}
