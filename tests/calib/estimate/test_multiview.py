"""The joint estimate from several views (calib.multiview): one view gives that
view's answer; several give sigma_single / sqrt(n) with honest coverage (seeded
line-level Monte Carlo, tolerances from mcstats); the principal point through a
camera with lens shift; the degenerate sets of views are refused."""

import math

import numpy as np
import pytest
from mcstats import coverage_bounds, mean_bound, std_ratio_bounds, within

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import NotObservableError
from focalgrid.calib.estimate.focal import (
    FocalEstimate,
    estimate_focal,
    renormalized_std,
)
from focalgrid.calib.estimate.multiview import ViewObservation, fuse_views
from focalgrid.calib.estimate.vanishing import VanishingPoint
from focalgrid.calib.synth import synthetic as sy

ALPHA = math.radians(90.0)
CAM = Camera(1000.0, 1280, 960)
# lens shift (0.05, -0.03) of the frame width, as Blender's shift_x / shift_y
SHIFTED = Camera(1000.0, 1280, 960, (639.5 + 0.05 * 1280, 479.5 + 0.03 * 1280))


def simulated_views(
    cam,
    rolls_deg,
    trials,
    seed,
    *,
    betas_deg=None,
    pp=None,
    epsilon_px=1.0,
    renormalized=False,
):
    """Per roll, ``trials`` independent line-level views (11 + 11 lines, eps 1 px),
    estimated with the principal point ``pp`` (default: the frame centre);
    ``renormalized``: each V[m] rescaled by its family's estimated noise level,
    with Satterthwaite's degrees of freedom (as the pipeline's default does)."""
    pp = pp or ((cam.width_px - 1) / 2, (cam.height_px - 1) / 2)
    rng = np.random.default_rng(seed)
    out = []
    for k, roll in enumerate(rolls_deg):
        beta = math.radians(betas_deg[k] if betas_deg else 50.0)
        segs = sy.lattice_segments(
            cam,
            alpha_rad=ALPHA,
            beta_rad=beta,
            n_lines=11,
            spacing=40.0,
            length=400.0,
            distance=1000.0,
            roll_rad=math.radians(roll),
        )
        sim = sy.simulate_line_fits(
            segs, epsilon_px=epsilon_px, density=0.5, trials=trials, rng=rng
        )
        est = estimate_focal(
            sim.families,
            angle_rad=ALPHA,
            principal_point=pp,
            kappa=sim.kappa,
            initial_focal_px=np.full(trials, 800.0),
        )
        levels = np.ones((trials, 2))
        dof = np.full(trials, np.inf)
        if renormalized:
            _, levels, dof = renormalized_std(est, [11, 11], ALPHA)
        views = []
        for t in range(trials):
            vps = tuple(
                VanishingPoint(v.m[t], v.cov[t], v.c[t], v.weights[t], v.iterations)
                for v in est.vanishing
            )
            e = FocalEstimate(
                est.focal_length_px[t],
                est.variance_px2[t],
                vps,
                est.iterations,
                est.converged[t],
            )
            views.append(
                ViewObservation.from_estimate(
                    e,
                    pp,
                    ALPHA,
                    levels=levels[t],
                    dof=float(dof[t]),
                    image_size=(cam.width_px, cam.height_px),
                    label=f"{roll}",
                )
            )
        out.append(views)
    return out


def test_one_view_is_that_view():
    (views,) = simulated_views(CAM, [30.0], 3, seed=1)
    for v in views:
        j = fuse_views([v])
        assert j.focal_length_px == pytest.approx(v.focal_px, rel=1e-9)
        assert j.std_px == pytest.approx(v.std_px, rel=1e-6)
        assert j.n_views == 1 and j.chi2_dof == 0 and j.p_value is None
        assert j.chi2 == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("renormalized", [False, True])
def test_joint_sigma_is_single_over_sqrt_n_and_the_interval_covers(renormalized):
    trials, rolls = 200, [0.0, 40.0, 80.0, 120.0]
    per_roll = simulated_views(CAM, rolls, trials, seed=7, renormalized=renormalized)
    n = len(rolls)
    joint = [fuse_views([per_roll[k][t] for k in range(n)]) for t in range(trials)]
    f = np.array([j.focal_length_px for j in joint])
    s = np.array([j.std_px for j in joint])
    single = np.array([per_roll[0][t].std_px for t in range(trials)])
    # sigma_joint = sigma_single / sqrt(n) within 20 % (equal views by symmetry)
    assert np.median(s) == pytest.approx(np.median(single) / math.sqrt(n), rel=0.2)
    # the predicted sigma is the spread of the joint f (both sides)
    z = (f - CAM.focal_length_px) / s
    assert within(z.std(ddof=1), std_ratio_bounds(trials)), z.std()
    assert abs(z.mean()) < mean_bound(trials) + 0.05  # second-order bias allowance
    lo, hi = np.array([j.ci95_px for j in joint]).T
    coverage = np.mean((lo <= CAM.focal_length_px) & (CAM.focal_length_px <= hi))
    assert within(coverage, coverage_bounds(trials)), coverage
    # consistent views: chi^2 on n - 1 dof, the p-values uniform-ish
    chi2 = np.array([j.chi2 for j in joint])
    assert np.mean(chi2) == pytest.approx(n - 1, rel=0.25)
    p = np.array([j.p_value for j in joint])
    assert within(np.mean(p > 0.05), coverage_bounds(trials))


def test_a_view_that_disagrees_is_flagged():
    per_roll = simulated_views(CAM, [0.0, 40.0, 80.0, 120.0, 160.0], 1, seed=3)
    views = [r[0] for r in per_roll]
    # the fourth view was taken through a longer lens (its vanishing points 1 %
    # farther out): its f is off by about 5 sigmas
    from dataclasses import replace

    views[3] = replace(views[3], focal_px=1.01 * views[3].focal_px)
    j = fuse_views(views)
    assert j.p_value < 1e-3
    assert j.flagged == [3]
    assert j.to_dict()["flagged"] == ["120.0"]


def test_principal_point_through_lens_shift():
    trials, rolls = 60, [0.0, 70.0, 140.0, 225.0]
    per_roll = simulated_views(SHIFTED, rolls, trials, seed=11)
    truth = np.array([SHIFTED.focal_length_px, *SHIFTED.principal_point_px])
    est, std, inside = [], [], []
    for t in range(trials):
        j = fuse_views(
            [per_roll[k][t] for k in range(len(rolls))], estimate_principal_point=True
        )
        x = np.array([j.focal_length_px, *j.principal_point_px])
        s = np.array([j.std_px, *j.principal_point_std_px])
        (clo, chi), (ylo, yhi) = j.principal_point_ci95_px
        flo, fhi = j.ci95_px
        inside.append(
            [flo <= truth[0] <= fhi, clo <= truth[1] <= chi, ylo <= truth[2] <= yhi]
        )
        est.append(x)
        std.append(s)
    est, std = np.array(est), np.array(std)
    coverage = np.mean(inside, axis=0)
    for c in coverage:
        assert within(c, coverage_bounds(trials)), coverage
    z = (est - truth) / std
    for k in range(3):
        assert within(z[:, k].std(ddof=1), std_ratio_bounds(trials)), z.std(axis=0)


def test_principal_point_of_five_clean_views_within_one_pixel():
    # eps 0.25 px (a clean render's lines): cx, cy to ~0.3 px
    rolls = [0.0, 50.0, 100.0, 160.0, 250.0]
    per_roll = simulated_views(
        SHIFTED, rolls, 1, seed=21, epsilon_px=0.25, betas_deg=[50, 45, 55, 50, 48]
    )
    j = fuse_views([r[0] for r in per_roll], estimate_principal_point=True)
    truth = SHIFTED.principal_point_px
    for (lo, hi), c, s in zip(
        j.principal_point_ci95_px, truth, j.principal_point_std_px, strict=True
    ):
        assert lo <= c <= hi
        assert s < 0.5
    assert np.all(np.abs(np.subtract(j.principal_point_px, truth)) < 1.0)
    lo, hi = j.ci95_px
    assert lo <= SHIFTED.focal_length_px <= hi
    d = j.to_dict()
    assert d["principal_point_estimated"] and len(d["principal_point_std_px"]) == 2
    assert d["n_views"] == 5 and d["chi2_dof"] == 2


def test_all_rolls_alike_is_refused():
    per_roll = simulated_views(
        SHIFTED, [0.0, 0.0, 0.0, 0.0], 3, seed=5, betas_deg=[40.0, 50.0, 60.0, 45.0]
    )
    for t in range(3):
        with pytest.raises(NotObservableError, match="all rolls alike"):
            fuse_views([r[t] for r in per_roll], estimate_principal_point=True)


def test_rolled_by_half_a_turn_is_still_one_roll():
    # 0 and 180 degrees: the vanishing points stay symmetric about one line
    per_roll = simulated_views(
        SHIFTED, [0.0, 180.0, 0.0, 180.0], 1, seed=9, betas_deg=[40.0, 50.0, 60.0, 45.0]
    )
    with pytest.raises(NotObservableError, match="all rolls alike"):
        fuse_views([r[0] for r in per_roll], estimate_principal_point=True)


@pytest.mark.parametrize("n", [1, 2])
def test_too_few_views_are_refused(n):
    per_roll = simulated_views(SHIFTED, [0.0, 90.0][:n], 1, seed=2)
    with pytest.raises(NotObservableError, match=f"from {n} view"):
        fuse_views([r[0] for r in per_roll], estimate_principal_point=True)


# ------------------------------------------------- renders through the pipeline
def _shifted_renders(rolls, seed=0):
    from shifted_views import shifted_renders

    from focalgrid.calib import calibrate

    cam, images = shifted_renders(rolls, seed=seed)
    # calibrated with the (wrong) frame centre, as a user would
    views = [
        ViewObservation.from_calibration(calibrate(img), label=f"roll {roll}")
        for img, roll in zip(images, rolls, strict=True)
    ]
    return cam, views


def test_principal_point_from_renders_with_lens_shift():
    cam, views = _shifted_renders([0.0, 30.0, -30.0, 60.0, -60.0])
    # each view alone is biased by the wrong principal point
    assert max(abs(v.focal_px - cam.focal_length_px) for v in views) > 10.0
    j = fuse_views(views, estimate_principal_point=True)
    for (lo, hi), c in zip(
        j.principal_point_ci95_px, cam.principal_point_px, strict=True
    ):
        assert lo <= c <= hi
    assert np.all(
        np.abs(np.subtract(j.principal_point_px, cam.principal_point_px)) < 1.0
    )
    lo, hi = j.ci95_px
    assert lo <= cam.focal_length_px <= hi
    assert j.p_value > 0.001


def test_renders_all_at_one_roll_are_refused():
    _, views = _shifted_renders([0.0, 0.0, 0.0], seed=10)
    with pytest.raises(NotObservableError, match="all rolls alike"):
        fuse_views(views, estimate_principal_point=True)


def test_a_view_without_a_finite_answer_is_refused():
    from dataclasses import replace

    (views,) = simulated_views(CAM, [0.0], 2, seed=4)
    with pytest.raises(NotObservableError, match="no finite f"):
        fuse_views([views[0], replace(views[1], std_px=math.nan)])


def test_one_calibration_fused_is_that_calibration():
    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate
    from focalgrid.calib.pattern.design import DesignParams, design_pattern

    cam = Camera(35.0 / 36.0 * 640, 640, 360)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(3))
    # k1 estimated: the lines' part rescaled by 1 / (1 - F')^2, plus the
    # distortion's part
    cal = calibrate(si.image, CalibrationOptions(lens=LensOptions(estimate="k1")))
    assert cal.std_distortion_px > 0
    j = fuse_views([ViewObservation.from_calibration(cal)])
    assert j.focal_length_px == pytest.approx(cal.focal_length_px, rel=1e-9)
    assert j.std_px == pytest.approx(cal.std_px, rel=1e-3)
    assert j.dof == pytest.approx(cal.dof, rel=1e-6)
    assert j.ci95_px == pytest.approx(cal.ci95_px, rel=1e-6)


def test_a_colour_photos_allowances_are_common_to_the_views():
    # a JPEG's chroma and a sharpened demosaic bias every view of one camera
    # alike: they go into common_std_px, which fusing does not reduce
    from dataclasses import replace
    from types import SimpleNamespace

    from focalgrid.calib import calibrate
    from focalgrid.calib.pattern.design import DesignParams, design_pattern

    cam = Camera(35.0 / 36.0 * 640, 640, 360)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    si = sy.render_design(design, noise=0.02, blur_px=0.5, rng=np.random.default_rng(4))
    cal = calibrate(si.image)
    plain = ViewObservation.from_calibration(cal)
    assert plain.common_std_px == 0.0
    rep = SimpleNamespace(chroma_std=3e-5, sites_std=4e-5)
    coloured = ViewObservation.from_calibration(replace(cal, colour=rep))
    f = cal.focal_length_px
    assert coloured.common_std_px == pytest.approx(f * 5e-5, rel=1e-12)
    many = fuse_views([replace(coloured, label=str(k)) for k in range(4)])
    assert many.std_px >= f * 5e-5
