"""Eq. 12 root choice, eq. 14 and predict_focal_std."""

import math

import numpy as np
import pytest

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.estimate.focal import (
    LineSet,
    estimate_focal,
    focal_from_vanishing_points,
    focal_variance,
    predict_focal_std,
)
from focalgrid.calib.estimate.nvector import (
    line_covariances,
    point_nvectors,
    segment_nvectors,
)
from focalgrid.calib.estimate.vanishing import renormalize
from focalgrid.calib.synth import synthetic as sy

ALPHA = math.radians(66.42182152)


@pytest.mark.parametrize("alpha_deg", [30.0, 66.42182152, 90.0, 120.0])
@pytest.mark.parametrize("f_tent", [300.0, 1500.0, 5000.0])
def test_root_choice_recovers_focal(alpha_deg, f_tent):
    alpha = math.radians(alpha_deg)
    cam = Camera(1200.0, 1920, 1080)
    for beta_deg in (30.0, 49.1, 70.0):
        d = sy.family_directions(alpha, math.radians(beta_deg)) @ sy.roll_matrix(0.3).T
        vp = cam.project(d)  # vanishing points = images of directions
        m = point_nvectors(vp, f_tent, cam.principal_point_px)
        f = focal_from_vanishing_points(m[0], m[1], f_tent, alpha)
        assert f == pytest.approx(1200.0, rel=1e-9)
        # the supplementary angle is the other root, so it gives a different f
        g = focal_from_vanishing_points(m[0], m[1], f_tent, math.pi - alpha)
        if alpha_deg != 90.0:
            assert not (abs(g - 1200.0) < 1e-6 * 1200)


def test_optimal_pose_vanishing_points_and_eq14_symmetry():
    cam = Camera(1000.0, 1280, 960)
    d = sy.family_directions(ALPHA, math.radians(49.1066053))
    vp = cam.project(d) - cam.principal_point_px
    np.testing.assert_allclose(np.abs(vp), 1000 * math.sqrt(3) / 2, rtol=1e-7)
    m = point_nvectors(vp + cam.principal_point_px, 1000.0, cam.principal_point_px)
    cov = np.eye(3) * 1e-8
    v = focal_variance(m[0], cov, m[1], cov, 1000.0, ALPHA)
    assert v > 0 and np.isfinite(v)


def _lattice(cam, spacing, length):
    """9 lines a family at the optimal pose, 1000 px away."""
    return sy.lattice_segments(
        cam,
        alpha_rad=ALPHA,
        beta_rad=math.radians(49.1066053),
        n_lines=9,
        spacing=spacing,
        length=length,
        distance=1000,
    )


def test_predict_focal_std_scales_with_sqrt_kappa_and_estimate_is_exact():
    cam = Camera(1000.0, 1280, 960)
    segs = _lattice(cam, 30, 240)
    s1 = predict_focal_std(
        segs,
        focal_length_px=1000.0,
        principal_point=cam.principal_point_px,
        angle_deg=66.42182152,
        kappa=1.0,
    )
    s4 = predict_focal_std(
        segs,
        focal_length_px=1000.0,
        principal_point=cam.principal_point_px,
        angle_deg=66.42182152,
        kappa=4.0,
    )
    assert s4 == pytest.approx(2 * s1, rel=1e-6)
    fams = tuple(LineSet.from_segments(s) for s in segs)
    for f0 in (200.0, 800.0, 4000.0):
        est = estimate_focal(
            fams,
            angle_rad=ALPHA,
            principal_point=cam.principal_point_px,
            kappa=1.0,
            initial_focal_px=f0,
        )
        assert float(est.focal_length_px) == pytest.approx(1000.0, rel=1e-9)
        assert float(est.std_px) == pytest.approx(s1, rel=1e-6)


def test_families_of_different_sizes_are_fitted_as_if_alone():
    # estimate_focal fits both families as one padded batch: each family's
    # vanishing point must be the one renormalization gives it alone
    cam = Camera(1000.0, 1280, 960)
    segs = _lattice(cam, 40.0, 400.0)
    rng = np.random.default_rng(4)
    noisy = [s + rng.normal(0, 0.3, s.shape) for s in (segs[0][:6], segs[1])]
    fams = tuple(LineSet.from_segments(s) for s in noisy)
    pp = cam.principal_point_px
    est = estimate_focal(
        fams, angle_rad=ALPHA, principal_point=pp, kappa=0.2, initial_focal_px=900.0
    )
    f = float(est.focal_length_px)
    assert [len(vp.weights) for vp in est.vanishing] == [6, 9]
    for fam, vp in zip(fams, est.vanishing, strict=True):
        n = segment_nvectors(fam.midpoints, fam.directions, f, pp)
        V = line_covariances(fam.midpoints, fam.directions, fam.lengths, f, pp, 0.2)
        alone = renormalize(n, V)
        np.testing.assert_allclose(vp.m, alone.m, atol=1e-9)
        assert float(vp.c) == pytest.approx(float(alone.c), rel=1e-4)
