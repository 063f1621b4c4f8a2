"""Uncertainty budget (calib/estimate/budget.py): the lines', the distortion's and the
camera file's parts of sigma_f and the degrees of freedom."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from focalgrid.calib.camera.camerafile import PARAMETERS, CameraUncertainty
from focalgrid.calib.camera.distortion import Distortion
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError, NotObservableError
from focalgrid.calib.core.imageio import load_image
from focalgrid.calib.estimate.budget import (
    MAX_RELATIVE_STD,
    UncertaintyBudget,
    camera_variance,
    uncertainty_budget,
    variance_inflation,
)
from focalgrid.calib.estimate.solver import FocalSolver, SolverOptions
from focalgrid.calib.grid.detection import detect_grid_lines
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

W, H = 960, 540
PP = ((W - 1) / 2, (H - 1) / 2)


def test_variance_inflation_only_where_significant():
    est = SimpleNamespace(vanishing=[SimpleNamespace(c=1.0), SimpleNamespace(c=3.0)])
    assert variance_inflation(est, [10, 10]) == [1.0, pytest.approx(3.0 * 10 / 8)]
    mild = SimpleNamespace(vanishing=[SimpleNamespace(c=0.85)] * 2)
    assert variance_inflation(mild, [10, 2]) == [1.0, 1.0]
    assert variance_inflation(mild, [10, 2], always=True) == [
        pytest.approx(0.85 * 10 / 8),
        1.0,
    ]


def _unc(diag: dict, dof=math.inf) -> CameraUncertainty:
    cov = np.diag([diag.get(n, 0.0) for n in PARAMETERS])
    return CameraUncertainty(cov, dof=dof)


def test_camera_variance_uses_only_the_rows_that_apply():
    def focal_at(pp, d):
        k1 = 0.0 if d is None else d.k1
        ref = 0.0 if d is None or d.reference_focal_px is None else d.reference_focal_px
        return 1000.0 + 2.0 * pp[0] - 3.0 * pp[1] + 500.0 * k1 + 0.5 * ref

    unc = _unc({"f": 16.0, "cx": 4.0, "cy": 1.0, "k1": 1e-4})
    # no distortion: the principal point's rows only (2^2 4 + 3^2 1)
    assert camera_variance(focal_at, unc, PP, None, given=True) == pytest.approx(25)
    d = Distortion(-0.1, reference_focal_px=700.0)
    # a given distortion with its focal length: + 500^2 1e-4 + 0.5^2 16
    full = camera_variance(focal_at, unc, PP, d, given=True)
    assert full == pytest.approx(25 + 25 + 4)
    # estimated from this image: its rows are not the file's
    assert camera_variance(focal_at, unc, PP, d, given=False) == pytest.approx(25)
    with pytest.raises(InputError, match="8x8"):
        camera_variance(focal_at, CameraUncertainty(np.eye(3)), PP, None, given=True)


@pytest.fixture(scope="module")
def estimate():
    cam = Camera(35.0 / 36.0 * W, W, H, PP)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(9))
    det = detect_grid_lines(load_image(si.image))
    alpha = math.radians(design.alpha_deg)
    sol = FocalSolver(SolverOptions(alpha)).solve(det.families, PP, float(W))
    return sol, [len(f) for f in det.families], alpha


def _budget(estimate, **kw) -> UncertaintyBudget:
    sol, counts, alpha = estimate
    kw.setdefault("renormalize", True)
    kw.setdefault("always_inflate", False)
    return uncertainty_budget(
        sol.estimate,
        counts,
        alpha,
        sol.variance_factor,
        f_ref=sol.focal_length_px,
        principal_point=PP,
        **kw,
    )


def test_lines_only(estimate):
    b = _budget(estimate)
    assert b.std_px == b.std_lines_px > 0
    assert b.std_distortion_px == 0.0 and b.std_camera_px == 0.0
    # RENORMALIZATION: Satterthwaite's dof from the two families' N - 2
    assert 0 < b.dof < sum(estimate[1])
    known = _budget(estimate, renormalize=False)
    assert math.isinf(known.dof)


def test_camera_part_adds_in_quadrature_with_welch_satterthwaite(estimate):
    lines = _budget(estimate)
    unc = _unc({"cx": 4.0, "cy": 1.0}, dof=11.0)
    b = _budget(
        estimate,
        camera_uncertainty=unc,
        focal_at=lambda pp, d: 1000.0 + 2.0 * pp[0] - 3.0 * pp[1],
    )
    assert b.std_camera_px == pytest.approx(5.0)
    assert b.std_lines_px == lines.std_lines_px
    assert b.std_px**2 == pytest.approx(lines.std_px**2 + 25.0)
    expect = b.std_px**4 / (lines.std_px**4 / lines.dof + 25.0**2 / 11.0)
    assert b.dof == pytest.approx(expect)


def test_a_camera_file_too_uncertain_is_refused(estimate):
    f = estimate[0].focal_length_px
    huge = _unc({"cx": (MAX_RELATIVE_STD * f) ** 2})
    with pytest.raises(NotObservableError, match="camera file"):
        _budget(estimate, camera_uncertainty=huge, focal_at=lambda pp, d: pp[0])
