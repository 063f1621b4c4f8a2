"""Focal solver (calib/estimate/solver.py): f and V[f] for a principal point and a
distortion, and the outlier rounds."""

import dataclasses
import math

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.imageio import load_image
from focalgrid.calib.estimate.kappa import KappaMethod
from focalgrid.calib.estimate.solver import (
    FocalSolver,
    SolverOptions,
    line_sets,
    outlying_lines,
)
from focalgrid.calib.grid.detection import detect_grid_lines
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540
PP = ((W - 1) / 2, (H - 1) / 2)


@pytest.fixture(scope="module")
def scene():
    cam = Camera(35.0 / 36.0 * W, W, H, PP)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(5))
    det = detect_grid_lines(load_image(si.image))
    solver = FocalSolver(SolverOptions(math.radians(design.alpha_deg)))
    return si, design, det, solver


def test_solve_recovers_f_and_a_positive_variance(scene):
    si, _, det, solver = scene
    sol = solver.solve(det.families, PP, float(W))
    f_true = si.camera.focal_length_px
    assert sol.focal_length_px == pytest.approx(f_true, rel=3e-3)
    assert sol.variance_factor == 1.0
    assert float(sol.estimate.variance_px2) > 0
    assert sol.kappa.method is KappaMethod.RESIDUAL
    # the starting f does not matter (eq. 12 iterated on the tentative f)
    other = solver.focal_px(det.families, PP, 3.0 * W)
    assert other == pytest.approx(sol.focal_length_px, rel=1e-7)
    # the principal point matters: f is conditional on it
    moved = solver.focal_px(det.families, (PP[0] + 40.0, PP[1]), float(W))
    assert abs(moved - sol.focal_length_px) > 1e-3


def test_the_pipeline_is_the_solver_composed(scene):
    si, design, det, solver = scene
    robust = solver.solve_robust(det.families, PP, float(W))
    cal = calibrate(
        si.image,
        CalibrationOptions(
            angle_deg=design.alpha_deg,
            detection=DetectionOptions(centroid_correction=False),
        ),
    )
    assert cal.focal_length_px == robust.solution.focal_length_px
    assert cal.n_lines == tuple(len(f) for f in robust.families)


def test_a_tilted_line_is_peeled_off(scene):
    _, _, det, solver = scene
    fam = list(det.families[0])
    k = len(fam) // 2
    c, s = math.cos(math.radians(2.0)), math.sin(math.radians(2.0))
    d = fam[k].direction
    fam[k] = dataclasses.replace(
        fam[k], direction=np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    )
    fams = [fam, list(det.families[1])]
    sol = solver.solve(fams, PP, float(W))
    bad = outlying_lines(line_sets(fams)[0], sol.estimate, 0, PP)
    assert np.flatnonzero(bad).tolist() == [k]
    robust = solver.solve_robust(fams, PP, float(W))
    assert len(robust.families[0]) == len(fam) - 1
    assert all(ln is not fam[k] for ln in robust.families[0])
    dropped = np.concatenate(robust.rejected)
    assert any(np.allclose(e, fam[k].extent) for e in dropped)


def test_a_distortion_refit_is_called_after_a_round_that_drops_lines(scene):
    _, _, det, solver = scene
    calls = []

    def refit(fams, d):
        calls.append([len(f) for f in fams])
        return d

    fam = list(det.families[0])
    fam[1] = dataclasses.replace(fam[1], direction=fam[1].direction[::-1] * [1, -1])
    solver.solve_robust([fam, det.families[1]], PP, float(W), refit_distortion=refit)
    assert calls and calls[0][0] == len(fam) - 1
