"""study/run.py: the whole study without Blender, through a renderer that draws
the patterns with calib/synth/synthetic.py (no light box, no Cycles noise)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cv2
import pytest

from focalgrid.study import CameraSpec, make_config, run_study
from focalgrid.study.report import format_report


class SyntheticRenderer:
    """A :class:`focalgrid.study.Renderer` drawing the design analytically."""

    def __init__(self):
        self.renders = 0

    def version(self) -> str | None:
        return None

    def _design(self, cam: CameraSpec, **kw):
        from focalgrid.calib.camera.model import blender_intrinsics
        from focalgrid.calib.pattern.design import DesignParams, design_pattern

        w, h = cam.resolution
        camera = blender_intrinsics(
            cam.lens_mm, cam.sensor_width_mm, w, h, shift_x=cam.shift_x
        ).camera()
        given = {k: v for k, v in kw.items() if v is not None}
        return design_pattern(DesignParams(camera=camera, **given))

    def _draw(self, design, out_dir: Path) -> str:
        from focalgrid.calib.synth.synthetic import render_design

        self.renders += 1
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / "render.png"
        cv2.imwrite(str(path), render_design(design).image)
        return str(path)

    def verify_camera(self, cam, out_dir: Path, *, samples: int) -> dict:
        from focalgrid.study.stages.lens_sweep import calibrate_cached

        d = self._design(cam)
        res = {
            "render": self._draw(d, out_dir),
            "true_focal_length_px": d.camera.focal_length_px,
            "principal_point_px": list(d.camera.principal_point_px),
            "alpha_deg": d.alpha_deg,
            "lines_per_family": d.lines_per_family,
        }
        return calibrate_cached(res, out_dir)

    def render_grid(self, cam, out_dir: Path, *, samples, seed, tilt_deg, **kw):
        from focalgrid.calib.pattern.design import pose_matrix

        d = self._design(cam, **kw)
        if tilt_deg is not None:
            d = replace(
                d,
                beta_deg=float(tilt_deg),
                T_cam_plate=pose_matrix(math.radians(tilt_deg), d.distance_mm),
            )
        return {
            "render": self._draw(d, out_dir),
            "f_true": d.camera.focal_length_px,
            "principal_point": list(d.camera.principal_point_px),
            "alpha_deg": d.alpha_deg,
            "beta_deg": d.beta_deg,
            "lines_per_family": d.lines_per_family,
            "distance_mm": d.distance_mm,
            "plate_mm": [d.plate.width_mm, d.plate.length_mm],
        }

    def render_checkerboard(self, cam, out_dir, *, samples, board):
        raise AssertionError("opencv is off in this test")


@pytest.mark.slow
def test_study_without_blender(tmp_path, verify_optics):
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
        camera_trials=2,
    )
    fake = SyntheticRenderer()
    fake.verify_optics = verify_optics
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
    cams = saved["camera"]["conditions"]
    assert [c["g"]["n"] + c["g"]["failures"] for c in cams] == [2] * 4
    assert "## Camera pipeline" in md and "fig_camera.png" in saved["figures"]

    # Again: every render and every Monte Carlo condition comes from the cache.
    made = fake.renders
    again = run_study(cfg, renderer=fake)
    assert fake.renders == made
    assert again["noise"] == saved["noise"] and again["claim"] == saved["claim"]
    assert again["stage_runs"]["noise"]["cached_trials"]["conditions"] == 4

    # A subset: the other stages are kept from the previous report.
    sub = run_study(replace(cfg, stages=("claim",)), renderer=fake)
    assert sub["lens"] == again["lens"] and sub["beta"] == again["beta"]
    assert set(sub["stage_runs"]) == {
        "lens",
        "noise",
        "claim",
        "beta",
        "optics",
        "camera",
    }
    assert sub["optics"] == again["optics"] and sub["camera"] == again["camera"]
