"""The verification study: its command line, the checkerboard baseline and the
``--quick`` smoke test of the whole path (render → degrade → calibrate → report)."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.cli import study as study_cmd


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    study_cmd.add_arguments(p)
    return p.parse_args(list(argv))


def test_command_line_forwards_options():
    from focalgrid.cli.common import BLENDER_ENTRY

    args = _args("--quick", "--out", "x/y", "--trials", "7", "--stages", "lens")
    argv = study_cmd.script_argv(args)
    assert argv == ["--quick", "--out", "x/y", "--stages", "lens", "--trials", "7"]
    assert BLENDER_ENTRY.is_file() and BLENDER_ENTRY.parent.name == "cli"
    blender = study_cmd.command(
        _args("--blender", "/opt/blender", "--no-opencv", "--cache", "c")
    )
    assert blender[:5] == ["/opt/blender", "-b", "-P", str(BLENDER_ENTRY), "--"]
    assert blender[5:] == ["study", "--no-opencv", "--cache", "c"]
    with pytest.raises(InputError):
        study_cmd.command(_args("--blender", "b", "--trials", "0"))
    from focalgrid.cli import main

    assert main(["study", "--trials", "0"]) == 2  # checked before anything runs


def test_config_from_args():
    cfg = study_cmd.config_from_args(_args("--quick", "--stages", "lens, beta"))
    assert cfg.quick and cfg.stages == ("lens", "beta")
    assert str(cfg.out_dir) == "renders/verify/quick"
    with pytest.raises(InputError, match="unknown stage"):
        study_cmd.config_from_args(_args("--stages", "lens,nope"))
    cfg = study_cmd.config_from_args(
        _args("--stages", "optics", "--optics-trials", "9")
    )
    assert cfg.stages == ("optics",) and cfg.optics_trials == 9
    assert study_cmd.script_argv(_args("--optics-trials", "9")) == [
        "--optics-trials",
        "9",
    ]
    from focalgrid.cli import main

    assert main(["study", "--optics-trials", "0"]) == 2


def test_checkerboard_fills_the_frame():
    from focalgrid.study.checkerboard import (
        CheckerboardParams,
        board_geometry,
        object_points,
    )

    cam = Camera(933.33, 960, 540)
    p = CheckerboardParams(width_mm=300.0, tilt_deg=45.0)
    geo = board_geometry(cam, p)
    assert geo.square_mm == pytest.approx(300.0 / 12)
    T = geo.T_cam_board
    X = geo.outer_mm[:, :1] * T[:3, 0] + geo.outer_mm[:, 1:] * T[:3, 1] + T[:3, 3]
    px = cam.project(X)
    m = 0.05 * 540
    lo = np.array([-0.5 + m, -0.5 + m])
    hi = np.array([960 - 0.5 - m, 540 - 0.5 - m])
    assert np.all(px >= lo - 1e-6) and np.all(px <= hi + 1e-6)
    gap = np.minimum(px - lo, hi - px).min()
    assert gap < 0.01  # touches the margin: as large as it can be
    obj = object_points(p, geo.square_mm)
    assert obj.shape == (54, 3)
    assert np.allclose(np.diff(obj[:9, 0]), geo.square_mm)
    assert np.allclose(obj.mean(axis=0), 0.0, atol=1e-5)


@pytest.mark.blender
def test_checkerboard_render_opencv_recovers_f(tmp_path):
    import cv2

    from focalgrid.addon import checkerboard as cb
    from focalgrid.addon import render as rnd
    from focalgrid.addon import scene as rig
    from focalgrid.addon.verify import VerifyParams, setup_scene

    sc = setup_scene(VerifyParams(lens_mm=35.0, resolution=(640, 360)))
    truth = rig.scene_intrinsics(sc).camera()
    params = cb.CheckerboardParams(width_mm=300.0, tilt_deg=45.0)
    geo = cb.build_checkerboard(sc, truth, params)
    rnd.configure_render(sc, rnd.RenderParams(samples=8))
    path = rnd.render_to_file(sc, tmp_path / "board.png")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    res = cb.opencv_calibrate(img, params, geo.square_mm, truth.principal_point_px)
    assert res["found"]
    assert res["focal_length_px"] == pytest.approx(truth.focal_length_px, rel=0.01)
    assert res["rms_px"] < 0.5 and res["seconds"] > 0


def _calibrator_available() -> bool:
    try:
        import focalgrid.calib.pipeline  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("focalgrid.calib.pipeline"):
            return False
        raise
    return True


@pytest.mark.blender
@pytest.mark.slow
def test_quick_study_end_to_end_and_resume(tmp_path):
    """The smoke test of the whole study: ``focalgrid study --quick``."""
    assert _calibrator_available(), "the calibrator (focalgrid.calib.pipeline)"
    out = tmp_path / "verify"
    cmd = [sys.executable, "-m", "focalgrid.cli", "study", "--quick"]
    cmd += ["--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["quick"] and report["errors"] == {}
    for stage in ("lens", "noise", "claim", "beta", "optics", "asmade", "camera"):
        assert stage in report, stage
    md = (out / "report.md").read_text()
    assert "## Lens sweep" in md and "## Against OpenCV" in md
    for name in (
        "fig_lens_error",
        "fig_coverage",
        "fig_beta",
        "fig_opencv",
        "fig_optics",
        "fig_asmade",
        "fig_camera",
    ):
        assert (out / f"{name}.png").stat().st_size > 1000
    asmade = report["asmade"]  # quick: 4 prints at 640 x 360
    assert len(asmade["rows"]) == 4 and all(r["ok"] for r in asmade["rows"])
    assert asmade["checked"] >= 3
    assert "## The pattern as made" in md
    cams = report["camera"]["conditions"]  # each effect alone and all, on Cycles
    assert cams and all(c["g"]["n"] + c["g"]["failures"] > 0 for c in cams)
    assert "## Camera pipeline" in md

    rows = report["lens"]["rows"]
    assert len(rows) == 2
    for r in rows:
        assert math.isfinite(r["f"]) and r["sigma"] > 0
        assert abs(r["error_pct"]) < 2.0  # small frames: a loose sanity bound
        assert r["ci95"][0] < r["f"] < r["ci95"][1]
    seeds = report["lens"]["seeds"]  # each camera again with a second seed
    assert seeds["seeds"] == 2 and seeds["renders"] == 4
    assert [len(c["renders"]) for c in seeds["cameras"]] == [2, 2]
    assert seeds["inside"] == sum(
        r["inside"] for c in seeds["cameras"] for r in c["renders"]
    )
    assert "Cycles seeds" in md
    for c in report["noise"]["conditions"]:
        s = c["focalgrid"]
        assert s["n"] + s["failures"] == report["noise"]["trials"]
        assert s["n"] >= report["noise"]["trials"] // 2
        assert 0.0 <= s["coverage"] <= 1.0 and s["rms_px"] < 0.05 * rows[0]["f_true"]
        assert c["opencv"]["seconds_per_image"] > 0
    claim = report["claim"]
    assert claim["optimal"]["lines_per_family"] == claim["square"]["lines_per_family"]
    assert claim["optimal"]["distance_mm"] == pytest.approx(
        claim["square"]["distance_mm"]
    )
    assert claim["measured_std_ratio"] > 0
    assert len(report["beta"]["rows"]) == 3
    optics = report["optics"]["rows"]  # quick: f/2.8, f/22 and k1 = -0.2 (k2 0.05)
    assert [r["condition"] for r in optics] == ["f/2.8", "f/22", "k1 -0.2, k2 +0.05"]
    for r in optics:
        assert abs(r["clean"]["error_pct"]) < 2.0 and r["focalgrid"]["n"] >= 2
    assert optics[0]["clean"]["blur_px"][0] > optics[1]["clean"]["blur_px"][0]
    assert optics[2]["clean"]["k1_estimated"] == pytest.approx(-0.2, rel=0.1)
    assert "## Real optics" in md

    # Resume: a second run renders nothing and, unless the calibrator's sources
    # changed in between (a shared working tree), re-uses every Monte Carlo result.
    cache = out / "cache"
    before = {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}
    run2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run2.returncode == 0, run2.stderr[-3000:]
    after = {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}
    renders = [p for p in before if p.name in ("render.png", "meta.json")]
    assert len(renders) >= 2 * 7
    assert {p: after[p] for p in renders} == {p: before[p] for p in renders}
    assert not [p for p in after if p.name == "render.png" and p not in before]
    report2 = json.loads((out / "report.json").read_text())
    fp = report["machine"]["calibrator_fingerprint"]
    if report2["machine"]["calibrator_fingerprint"] == fp:
        assert after == before
        assert report2["lens"]["rows"] == rows
        # the report says the trials came from the cache, and when they were run
        cached = report2["stage_runs"]["noise"]["cached_trials"]
        assert cached["conditions"] >= len(report["noise"]["conditions"])
        assert cached["first_utc"] <= report2["machine"]["date_utc"]
        assert cached["unknown"] == 0
        assert "taken from the cache" in (out / "report.md").read_text()

    # A subset of stages updates only those and keeps the others.
    run3 = subprocess.run(
        [*cmd, "--stages", "lens"], capture_output=True, text=True, timeout=600
    )
    assert run3.returncode == 0, run3.stderr[-3000:]
    report3 = json.loads((out / "report.json").read_text())
    kept = ("noise", "claim", "beta", "optics", "asmade", "camera")
    for stage in kept:
        assert report3[stage] == report2[stage]
    assert set(report3["stage_runs"]) == {"lens", *kept}


@pytest.mark.blender
@pytest.mark.slow
def test_a_misprint_rendered_in_blender_moves_f_as_predicted(tmp_path):
    """A 1.002 x 0.998 print at 640 x 360, 16 samples: its f moves by the budget's
    0.70 % (about 50σ here) within the stage's 10 %."""
    from focalgrid.addon.study_render import BlenderRenderer
    from focalgrid.calib.pattern import PrintError
    from focalgrid.study.config import CameraSpec
    from focalgrid.study.stages.asmade import calibrate_render, print_row

    r = BlenderRenderer()
    cam = CameraSpec("35 mm", 35.0, (640, 360))
    kw = dict(
        samples=16,
        seed=0,
        alpha_deg=None,
        beta_deg=None,
        lines_per_family=None,
        distance_mm=None,
        tilt_deg=None,
    )
    err = PrintError(scale_x=1.002, scale_y=0.998)
    g0 = r.render_grid(cam, tmp_path / "exact", **kw)
    g1 = r.render_grid(cam, tmp_path / "print", print_error=err.to_dict(), **kw)
    assert g1["print_error"] == err.to_dict() and "print_error" not in g0
    row = print_row(None, err, g1, calibrate_render(g1), calibrate_render(g0))
    assert row["checked"] and row["confirmed"], row
    assert row["predicted_pct"] == pytest.approx(0.700, abs=1e-3)
