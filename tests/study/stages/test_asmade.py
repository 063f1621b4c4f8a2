"""study/stages/asmade.py with a renderer that draws mis-made prints exactly
(tests/printrender.py: noise free, the analytic edge model), at a small frame."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cv2
import pytest
from printrender import render_print

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern import DesignParams, PrintError, design_pattern
from focalgrid.study import CameraSpec, make_config
from focalgrid.study.stages import stage_asmade


class PrintRenderer:
    """``render_grid`` of a :class:`focalgrid.study.Renderer`, drawn exactly."""

    def __init__(self):
        self.renders = []

    def version(self):
        return None

    def render_grid(self, cam, out_dir: Path, *, samples, seed, tilt_deg, **kw):
        from focalgrid.calib.pattern.design import pose_matrix

        w, h = cam.resolution
        d = design_pattern(DesignParams(camera=Camera(cam.lens_mm / 36 * w, w, h)))
        if tilt_deg is not None:
            T = pose_matrix(math.radians(tilt_deg), d.distance_mm)
            d = replace(d, beta_deg=float(tilt_deg), T_cam_plate=T)
        err = PrintError.from_dict(kw.get("print_error"))
        self.renders.append((tilt_deg, err.label()))
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / "render.png"
        cv2.imwrite(str(path), render_print(d, err))
        return {
            "render": str(path),
            "design": str(d.save(out_dir / "design.json")),
            "f_true": d.camera.focal_length_px,
            "principal_point": list(d.camera.principal_point_px),
            "alpha_deg": d.alpha_deg,
            "beta_deg": d.beta_deg,
            "lines_per_family": d.lines_per_family,
            "distance_mm": d.distance_mm,
            "plate_mm": [d.plate.width_mm, d.plate.length_mm],
        }


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    cfg = make_config(
        tmp_path_factory.mktemp("asmade") / "out",
        quick=True,
        cameras=(CameraSpec("35 mm", 35.0, (960, 540)),),
        stages=("asmade",),
    )
    fake = PrintRenderer()
    return cfg, fake, stage_asmade(cfg, fake).to_dict()


def test_every_print_rendered_once_with_its_baseline(run):
    cfg, fake, res = run
    assert len(res["rows"]) == len(cfg.asmade_prints) == 4
    assert [b["tilt_deg"] for b in res["baselines"]] == [None, 60.0]
    assert sorted(fake.renders, key=str) == sorted(
        [(None, "exact"), (60.0, "exact")]
        + [(t, PrintError.from_dict(e).label()) for t, e in cfg.asmade_prints],
        key=str,
    )


def test_predicted_shifts_confirmed(run):
    """Noise-free renders: σ is 3e-4-0.03 % of f, every shift is tens of σ; the
    affine prints within 1 % of the budget's prediction, the bow within 10 %."""
    _, _, res = run
    rows = {(r["tilt_deg"], r["label"]): r for r in res["rows"]}
    assert res["checked"] == 4 and res["all_confirmed"]
    assert res["confirmed"] == 4 and res["worst_rel_error"] < 0.10
    mm = rows[(None, "sx1.002_sy0.998")]
    assert mm["predicted_pct"] == pytest.approx(0.700, abs=1e-3)
    assert mm["measured_pct"] == pytest.approx(mm["predicted_pct"], rel=0.01)
    tilt = rows[(60.0, "sx1.002_sy0.998")]
    s2 = math.sin(math.radians(60.0)) ** 2
    assert tilt["predicted_pct"] == pytest.approx(0.4 / s2, rel=1e-3)
    assert tilt["measured_pct"] == pytest.approx(tilt["predicted_pct"], rel=0.01)
    bow = rows[(None, "bowx0.5")]
    assert bow["line_level_pct"] == pytest.approx(bow["predicted_pct"], rel=0.02)
    for r in res["rows"]:
        assert r["z_predicted"] >= 5 and r["n_lines"]


def test_the_stage_resumes_from_its_cache(run):
    cfg, _, res = run
    again = PrintRenderer()
    assert stage_asmade(cfg, again).to_dict() == res
    assert again.renders == []  # every render and calibration from the cache


def test_report_section_and_figure(run, tmp_path):
    from focalgrid.study.figures import fig_asmade
    from focalgrid.study.report import asmade_headline, asmade_section

    _, _, res = run
    md = "\n".join(asmade_section(res))
    assert "## The pattern as made" in md
    assert md.count("| sx1.002_sy0.998 |") == 2
    (row,) = asmade_headline(res)
    assert row[-1] == "yes" and "4/4 checked prints" in row[2]
    assert fig_asmade(res, tmp_path) == ["fig_asmade.png"]
    assert (tmp_path / "fig_asmade.png").stat().st_size > 1000
    # a row under 5σ is reported, not checked
    quiet = json.loads(json.dumps(res))
    quiet["rows"][0]["sigma_pct"] = 1.0
    quiet["rows"][0].update(checked=False, confirmed=False, z_predicted=0.7)
    assert "(under 5σ)" in "\n".join(asmade_section(quiet))
    assert "1/1" not in asmade_headline(quiet)[0][2]
