"""The README's main job, ``focalgrid demo`` (design -> render -> calibrate ->
compare), end to end on a small frame: the same command as ``./scripts/demo``
with a smaller resolution and fewer samples."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.blender
def test_demo_designs_renders_calibrates_and_compares(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "focalgrid.cli", "demo"]
    cmd += ["--resolution", "480x270", "--samples", "8", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode in (0, 1), run.stderr[-3000:]
    for name in ("design.json", "design.png", "render.png", "overlay.png"):
        assert (out / name).stat().st_size > 100, name
    assert "1/2 design" in run.stdout and "2/2 verify" in run.stdout
    assert "true f" in run.stdout and "recovered f" in run.stdout
    result = json.loads((out / "result.json").read_text())
    f_true = result["true_focal_length_px"]
    assert f_true == pytest.approx(35.0 / 36.0 * 480)
    assert abs(result["focal_length_px"] - f_true) < 0.01 * f_true
    # exit 0 exactly when the true lens lies in the reported interval
    lo, hi = result["ci_px"]
    assert run.returncode == (0 if lo <= f_true <= hi else 1)


def test_demo_rejects_a_bad_resolution(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "focalgrid.cli", "demo"]
    cmd += ["--resolution", "480by270", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "resolution" in run.stderr and "Traceback" not in run.stderr
    assert not out.exists()
