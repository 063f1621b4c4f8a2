"""Fixtures of the study's tests: a renderer without Blender (its ``verify_optics``
and the whole :class:`focalgrid.study.Renderer`), for tests/study and the stages'
tests in tests/study/stages."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import cv2
import pytest

from focalgrid.study import CameraSpec, make_config


def synthetic_verify_optics(
    cam, out_dir: Path, *, samples: int, f_number, k1, k2
) -> dict:
    """:meth:`focalgrid.study.Renderer.verify_optics` drawn with
    calib/synth/synthetic.py: the design exactly projected into the wide supersampled
    frame and remapped through (k1, k2) by calib/synth/lensrender.py; the depth of
    field as a Gaussian blur of 4 / N px (a stand-in, not Blender's optics)."""
    from focalgrid.calib.camera.model import Camera, blender_intrinsics
    from focalgrid.calib.pattern.design import DesignParams, design_pattern
    from focalgrid.calib.synth.lensrender import LensModel, apply_lens, source_frame
    from focalgrid.calib.synth.synthetic import render_design
    from focalgrid.study.trials import calibrate_fn, focalgrid_trial

    w, h = cam.resolution
    camera = blender_intrinsics(
        cam.lens_mm, cam.sensor_width_mm, w, h, shift_x=cam.shift_x
    ).camera()
    design = design_pattern(DesignParams(camera=camera))
    f, pp = camera.focal_length_px, camera.principal_point_px
    blur = 4.0 / f_number if f_number else 0.0
    res = {
        "true_focal_length_px": f,
        "principal_point_px": list(pp),
        "alpha_deg": design.alpha_deg,
        "lines_per_family": design.lines_per_family,
    }
    if k1 is None:
        img = render_design(design, blur_px=blur).image
    else:
        lens = LensModel(k1, k2, supersample=2)
        src = source_frame((w, h), f, pp, lens)
        wide_cam = Camera(
            src.focal_length_px, src.width_px, src.height_px, src.principal_point_px
        )
        wide = render_design(design, camera=wide_cam, blur_px=2 * blur).image
        img = apply_lens(wide, (w, h), f, pp, lens, src)
        res["lens_distortion"] = {**lens.to_dict(), "source": src.to_dict()}
    if f_number:
        res["optics"] = {"f_number": f_number, "blur_px_near": blur}
    out_dir.mkdir(parents=True, exist_ok=True)
    res["render"] = str(out_dir / "render.png")
    cv2.imwrite(res["render"], img)
    rec = focalgrid_trial(
        calibrate_fn(),
        res["render"],
        alpha_deg=design.alpha_deg,
        principal_point=pp,
        estimate_distortion=None if k1 is None else "k1k2",
        reference_focal_px=f,
    )
    res.update(
        focal_length_px=rec["f"],
        std_px=rec["std"],
        ci95_px=[rec["lo"], rec["hi"]],
        inside=rec["lo"] <= f <= rec["hi"],
    )
    if k1 is not None:
        res["lens_distortion"].update(
            k1_estimated=rec["k1"],
            k1_std=None,
            k1_error_pct=100 * (rec["k1"] - k1) / k1,
        )
    return res


@pytest.fixture
def verify_optics():
    """:func:`synthetic_verify_optics`."""
    return synthetic_verify_optics


class SyntheticRenderer:
    """A :class:`focalgrid.study.Renderer` drawing the design analytically; it
    counts its renders and records what each call of ``render_grid`` asked."""

    def __init__(self):
        self.renders = 0
        self.grid_calls: list[dict] = []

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

        self.grid_calls.append({"seed": seed, "tilt_deg": tilt_deg, **kw})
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


@pytest.fixture
def synthetic_renderer(verify_optics):
    """A :class:`SyntheticRenderer` with :func:`synthetic_verify_optics`."""
    fake = SyntheticRenderer()
    fake.verify_optics = verify_optics
    return fake


@pytest.fixture
def small_config(tmp_path):
    """The quick study for one 35 mm camera at 640x360, in ``tmp_path``: a
    function of :func:`focalgrid.study.make_config`'s overrides."""

    def make(**overrides):
        camera = CameraSpec("35 mm", 35.0, (640, 360))
        return make_config(tmp_path, quick=True, cameras=(camera,), **overrides)

    return make
