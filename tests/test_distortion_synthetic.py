"""Synthetic proof for issue 7: distorted views of the optimal grid and of a
checkerboard, k1 in {-0.3, -0.1, 0.1}; recover k1 within 10 % and f inside its
interval, with occluded strokes and a 30 % backlight gradient.

The chain (plumb-line k1 -> undistort -> lines through two vanishing points ->
eq. 12 -> variance incl. the distortion's) is the prototype in
``scripts/real_photos.py`` until the calibrator's own path takes the hook.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera import Camera
from focalgrid.calib.degrade import gradient_field
from focalgrid.calib.design import DesignParams, design_pattern
from focalgrid.calib.distortion import Distortion
from focalgrid.calib.synthetic import render_checkerboard

ROOT = Path(__file__).resolve().parent.parent
F_TRUE = 35.0 / 36.0 * 1920
CAM = Camera(F_TRUE, 1920, 1080)
PP = CAM.principal_point_px


def _chain():
    name = "focalgrid_real_photos_script"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts/real_photos.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def design():
    return design_pattern(DesignParams(camera=CAM))


def _stroke_points(design, dist, rng, *, occlude=0.2, noise=0.2, step=3.0):
    """Centre points of every stroke (exact projection), 20 % of each stroke's
    length hidden (one random gap, like a hand or a clip), distorted, with noise."""
    fams = []
    for fam in design.image_segments_px():
        out = []
        for a, b in fam:
            length = float(np.hypot(*(b - a)))
            t = np.arange(0.0, length, step) / length
            s0 = rng.uniform(0.0, 1.0 - occlude)
            t = t[(t < s0) | (t > s0 + occlude)]
            p = dist.distort_points(a + np.outer(t, b - a), None, PP)
            p += rng.normal(0.0, noise, p.shape)
            inside = (p[:, 0] > -0.5) & (p[:, 0] < 1919.5)
            inside &= (p[:, 1] > -0.5) & (p[:, 1] < 1079.5)
            out.append(p[inside])
        fams.append(out)
    return fams


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.1])
def test_optimal_grid_points_recover_k1_and_f(design, k1):
    rp = _chain()
    rng = np.random.default_rng(int(1000 * (k1 + 1)))
    truth = Distortion(k1, reference_focal_px=F_TRUE)
    fams = _stroke_points(design, truth, rng)
    alpha = math.radians(design.alpha_deg)
    r = rp.calibrate_families(
        fams, alpha, principal_point=PP, f_guess=1500.0, estimate="k1"
    )
    assert r.refused is None
    assert abs(r.f - F_TRUE) <= 1.96 * r.std, (r.f, r.std)
    assert r.distortion["k1"] == pytest.approx(k1, rel=0.10)
    assert r.distortion["reference_focal_px"] == pytest.approx(r.f)
    # the distortion's own uncertainty is part of the interval
    assert r.std_distortion > 0
    # ignoring the distortion is far off (for the strong cases)
    r0 = rp.calibrate_families(fams, alpha, principal_point=PP, f_guess=1500.0)
    if abs(k1) >= 0.1:
        assert abs(r0.f - F_TRUE) > 5 * r.std + 1.0


def test_optimal_grid_interval_coverage_monte_carlo(design):
    """Seeded Monte Carlo (k1 = -0.1, strokes 20 % occluded): the 95 % interval of f
    with k1 estimated covers the truth about 95 % of the time, and the reported
    standard deviations of f and k1 match the measured spread."""
    rp = _chain()
    rng = np.random.default_rng(7)
    truth = Distortion(-0.1, reference_focal_px=F_TRUE)
    alpha = math.radians(design.alpha_deg)
    fs, stds, k1s, k1std = [], [], [], []
    for _ in range(40):
        fams = _stroke_points(design, truth, rng, noise=0.5, step=6.0)
        r = rp.calibrate_families(
            fams, alpha, principal_point=PP, f_guess=1500.0, estimate="k1"
        )
        fs.append(r.f)
        stds.append(r.std)
        k1s.append(Distortion(**_coef(r.distortion)).with_reference_focal(F_TRUE).k1)
        k1std.append(r.distortion["std"]["k1"])
    fs, stds = np.array(fs), np.array(stds)
    covered = np.mean(np.abs(fs - F_TRUE) <= 1.96 * stds)
    assert covered >= 0.85
    assert np.std(fs, ddof=1) == pytest.approx(np.sqrt(np.mean(stds**2)), rel=0.3)
    assert np.std(k1s, ddof=1) == pytest.approx(
        np.sqrt(np.mean(np.square(k1std))), rel=0.3
    )


def _coef(d: dict) -> dict:
    return {
        **{n: d[n] for n in ("k1", "k2", "p1", "p2", "k3")},
        "reference_focal_px": d["reference_focal_px"],
    }


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.1])
def test_distorted_checkerboard_render(k1):
    """A checkerboard render, distorted with cv2.remap through our inverse map,
    with a 30 % backlight gradient, blur and noise: corners -> rows and columns ->
    k1 estimated from the image itself and f inside its interval; with the true
    distortion given, f inside its interval too."""
    rp = _chain()
    rng = np.random.default_rng(11)
    img = render_checkerboard(
        CAM,
        rows=8,
        cols=10,
        square_mm=25.0,
        beta_deg=50.0,
        distance_mm=400.0,  # the board fills ~60 % of the frame width
        board_yaw_deg=25.0,
        supersample=3,
    ).image.astype(np.float32)
    truth = Distortion(k1, reference_focal_px=F_TRUE)
    mx, my = truth.undistort_map(1920, 1080, principal_point=PP)
    img = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    img *= gradient_field(img.shape, 0.3, 0.7).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    img += rng.normal(0, 2.0, img.shape).astype(np.float32)
    gray = np.clip(img, 0, 255).astype(np.uint8)
    corners = rp.find_corners(gray, (9, 7))
    est = rp.calibrate_checkerboard(
        corners,
        pattern=(9, 7),
        image_size=(1920, 1080),
        principal_point=PP,
        estimate="k1",
    )
    assert est.refused is None
    assert abs(est.f - F_TRUE) <= 1.96 * est.std, (est.f, est.std)
    assert est.distortion["k1"] == pytest.approx(k1, rel=0.10)
    given = rp.calibrate_checkerboard(
        corners,
        pattern=(9, 7),
        image_size=(1920, 1080),
        principal_point=PP,
        distortion=Distortion(k1),  # OpenCV's convention: normalised by f itself
    )
    assert abs(given.f - F_TRUE) <= 1.96 * given.std, (given.f, given.std)


@pytest.fixture(scope="module")
def grid_render(design):
    from focalgrid.calib.synthetic import render_design

    return render_design(design, supersample=2).image.astype(np.float32)


def _distorted_grid(grid_render, truth, rng):
    """The optimal grid's render, distorted by remap, under a 30 % backlight
    gradient, with a dark 'hand' and a 'clip' over parts of the strokes, blur and
    noise."""
    mx, my = truth.undistort_map(1920, 1080, principal_point=PP)
    img = cv2.remap(grid_render, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    img *= gradient_field(img.shape, 0.3, 2.2).astype(np.float32)
    cv2.ellipse(img, (1500, 300), (260, 140), 30, 0, 360, 25.0, -1)  # a hand
    cv2.rectangle(img, (300, 520), (420, 600), 40.0, -1)  # a clip
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    img += rng.normal(0, 2.0, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.1])
def test_distorted_grid_render_through_the_calibrator(grid_render, k1):
    """The calibrator's own pipeline (calib.calibrate) on a distorted render of the
    optimal grid: k1 estimated by plumb-line from its ridge points within 10 %, and
    f inside its interval both with the true distortion given and with the
    estimate (interval widened by the estimate's propagated uncertainty)."""
    from focalgrid.calib.calibrate import calibrate, detect_grid_lines
    from focalgrid.calib.distortion import (
        estimate_radial_distortion,
        focal_variance_from_distortion,
    )

    rng = np.random.default_rng(int(100 * (k1 + 1)))
    truth = Distortion(k1, reference_focal_px=F_TRUE)
    img = _distorted_grid(grid_render, truth, rng)
    det = detect_grid_lines(img)
    sets = [ln.points for fam in det.families for ln in fam]
    est = estimate_radial_distortion(sets, principal_point=PP, scale_px=1500.0)
    given = calibrate(img, distortion=truth)
    assert abs(given.focal_length_px - F_TRUE) <= 1.96 * given.std_px
    cal = calibrate(img, distortion=est)
    var_d = focal_variance_from_distortion(
        lambda d: calibrate(img, distortion=d).focal_length_px,
        est,
        focal_at_estimate=cal.focal_length_px,
    )
    std = math.sqrt(cal.std_px**2 + var_d)
    assert abs(cal.focal_length_px - F_TRUE) <= 1.96 * std
    assert est.with_reference_focal(cal.focal_length_px).k1 == pytest.approx(
        k1, rel=0.10
    )
