"""Synthetic proof for issue 7: distorted views of the optimal grid and of a
checkerboard, k1 in {-0.3, -0.1, 0.1} (cv2.remap through the exact inverse map);
recover k1 within 10 % and f inside its interval, with occluded strokes (a hand, a
clip), a 30 % backlight gradient, blur and noise; and a seeded Monte Carlo showing
the interval with k1 estimated stays honest. Everything goes through the product's
``calibrate()`` (and the plumb-line estimator for the point-level check).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from mcstats import coverage_bounds, mean_bound, std_ratio_bounds, within

from focalgrid.calib.camera.distortion import Distortion
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth.degrade import gradient_field
from focalgrid.calib.synth.synthetic import render_checkerboard

F_TRUE = 35.0 / 36.0 * 1920
CAM = Camera(F_TRUE, 1920, 1080)
PP = CAM.principal_point_px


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
def test_plumb_line_recovers_k1_from_occluded_stroke_points(design, k1):
    """Exact stroke centre points, 20 % of every stroke hidden, 0.2 px noise."""
    from focalgrid.calib.estimate.plumbline import estimate_radial_distortion

    rng = np.random.default_rng(int(1000 * (k1 + 1)))
    truth = Distortion(k1, reference_focal_px=F_TRUE)
    fams = _stroke_points(design, truth, rng)
    est = estimate_radial_distortion(
        fams[0] + fams[1], principal_point=PP, scale_px=1500.0
    )
    k = est.with_reference_focal(F_TRUE)
    assert k.k1 == pytest.approx(k1, rel=0.10)
    assert abs(k.k1 - k1) <= 4 * k.std[0]
    assert k.std[0] > 0


def _board_image(k1, rng, *, noise=2.0):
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
    img += rng.normal(0, noise, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.1])
def test_distorted_checkerboard_render(k1):
    """A checkerboard render, distorted, 30 % backlight gradient, blur and noise,
    through ``calibrate(board=(9, 7))``: with k1 to be estimated from the one view,
    refused (issue 13: a significant distortion from one view of a small board is
    not pinned down honestly on a real lens), the message quoting k1 (within 10 %,
    normalised by f) and naming what to supply; with the true distortion given
    (OpenCV's convention, normalised by the tentative f), f inside its interval."""
    import re

    from focalgrid.calib import (
        CalibrationOptions,
        DetectionOptions,
        LensOptions,
        calibrate,
    )
    from focalgrid.calib.core.errors import NotObservableError

    gray = _board_image(k1, np.random.default_rng(11))

    def options(lens):
        board = DetectionOptions(board=(9, 7))
        return CalibrationOptions(
            angle_deg=90.0, principal_point=PP, detection=board, lens=lens
        )

    with pytest.raises(NotObservableError) as exc:
        calibrate(gray, options(LensOptions(estimate="k1")))
    msg = str(exc.value)
    assert "--camera-file" in msg and "--distortion" in msg
    k = float(re.search(r"k1 = ([-+0-9.]+)", msg).group(1))
    assert k == pytest.approx(k1, rel=0.10)
    given = calibrate(gray, options(LensOptions(distortion=Distortion(k1))))
    assert abs(given.focal_length_px - F_TRUE) <= 1.96 * given.std_px


@pytest.fixture(scope="module")
def grid_render(design):
    from focalgrid.calib.synth.synthetic import render_design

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
    """``calibrate()`` on a distorted render of the optimal grid with a hand, a
    clip and a 30 % gradient: with k1 estimated from its own strokes, k1 within
    10 % and f inside its interval (which carries the estimate's uncertainty);
    with the true distortion given, f inside its interval; ignoring the
    distortion is worse."""
    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate

    rng = np.random.default_rng(int(100 * (k1 + 1)))
    truth = Distortion(k1, reference_focal_px=F_TRUE)
    img = _distorted_grid(grid_render, truth, rng)
    cal = calibrate(img, CalibrationOptions(lens=LensOptions(estimate="k1")))
    assert abs(cal.focal_length_px - F_TRUE) <= 1.96 * cal.std_px
    assert cal.distortion.with_reference_focal(F_TRUE).k1 == pytest.approx(k1, rel=0.10)
    assert cal.std_distortion_px > 0
    assert cal.std_px == pytest.approx(
        math.hypot(cal.std_lines_px, cal.std_distortion_px)
    )
    assert cal.distortion_source.startswith("estimated")
    given = calibrate(img, CalibrationOptions(lens=LensOptions(distortion=truth)))
    assert abs(given.focal_length_px - F_TRUE) <= 1.96 * given.std_px
    plain = calibrate(img)
    assert abs(plain.focal_length_px - F_TRUE) > 10 * abs(cal.focal_length_px - F_TRUE)


def test_grid_interval_with_estimated_k1_monte_carlo(grid_render):
    """Seeded Monte Carlo over the image noise (k1 = -0.1, 30 % gradient, blur,
    noise 4/255): with k1 estimated, |f - f_true| / sigma_f behaves like a standard
    normal (most within 1.96, spread about 1) and k1's reported standard error
    matches its spread."""
    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate

    truth = Distortion(-0.1, reference_focal_px=F_TRUE)
    mx, my = truth.undistort_map(1920, 1080, principal_point=PP)
    base = cv2.remap(grid_render, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    base *= gradient_field(base.shape, 0.3, 2.2).astype(np.float32)
    base = cv2.GaussianBlur(base, (0, 0), 0.7)
    z, k1, k1_std = [], [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        noisy = base + rng.normal(0, 4.0, base.shape).astype(np.float32)
        img = np.clip(noisy, 0, 255).astype(np.uint8)
        cal = calibrate(img, CalibrationOptions(lens=LensOptions(estimate="k1")))
        z.append((cal.focal_length_px - F_TRUE) / cal.std_px)
        d = cal.distortion.with_reference_focal(F_TRUE)
        k1.append(d.k1)
        k1_std.append(d.std[0])
    z = np.array(z)
    # 8 renders: bounds from the trial count, both sides (an interval too wide
    # shows as z-scores of small spread)
    assert within(np.mean(np.abs(z) <= 1.96), coverage_bounds(len(z))), z
    assert within(np.std(z, ddof=1), std_ratio_bounds(len(z))), z
    assert abs(np.mean(z)) < mean_bound(len(z)), z
    assert abs(np.mean(k1) + 0.1) < mean_bound(len(k1), np.mean(k1_std))
    assert within(np.std(k1, ddof=1) / np.mean(k1_std), std_ratio_bounds(len(k1)))


def test_cluttered_distorted_grid_photo_like():
    """Photo-like clutter at 1280x720, k1 = -0.3: background lines on the plate's
    border, a busy room where the plate is not, the light box's own dark edge, a
    30 % gradient, a hand and a clip, 5 px motion blur, noise and JPEG. k1 within
    10 % and f inside its interval; the rejects are reported."""
    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate
    from focalgrid.calib.synth.synthetic import render_design

    w, h = 1280, 720
    f_true = 35.0 / 36.0 * w
    cam = Camera(f_true, w, h)
    pp = cam.principal_point_px
    d = design_pattern(DesignParams(camera=cam))
    rng = np.random.default_rng(7)
    grid = render_design(d, supersample=2, clutter=8, rng=rng).image.astype(np.float32)
    truth = Distortion(-0.3, reference_focal_px=f_true)
    mx, my = truth.undistort_map(w, h, principal_point=pp)
    img = cv2.remap(grid, mx, my, cv2.INTER_LINEAR, borderValue=30.0)
    room = np.full_like(img, 60.0)
    for _ in range(60):
        a, b = rng.uniform([0, 0], [w, h], (2, 2)).astype(int)
        cv2.line(
            room,
            (int(a[0]), int(a[1])),
            (int(b[0]), int(b[1])),
            float(rng.uniform(0, 255)),
            int(rng.integers(2, 12)),
        )
    on_plate = cv2.remap(np.ones_like(grid), mx, my, cv2.INTER_NEAREST, borderValue=0.0)
    img = np.where(on_plate > 0.5, img, room)
    cv2.rectangle(img, (25, 20), (w - 25, h - 20), 15.0, 6)  # the box's edge
    img *= gradient_field(img.shape, 0.3, 0.9).astype(np.float32)
    cv2.ellipse(img, (int(0.78 * w), int(0.28 * h)), (140, 80), 30, 0, 360, 25.0, -1)
    cv2.rectangle(img, (200, 350), (280, 400), 40.0, -1)
    img = cv2.filter2D(img, -1, np.full((1, 5), 0.2, np.float32))  # motion blur
    img += rng.normal(0, 3.0, img.shape).astype(np.float32)
    img = np.clip(img, 0, 255).astype(np.uint8)
    _, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    cal = calibrate(img, CalibrationOptions(lens=LensOptions(estimate="k1")))
    assert abs(cal.focal_length_px - f_true) <= 1.96 * cal.std_px
    k = cal.distortion.with_reference_focal(f_true)
    assert k.k1 == pytest.approx(-0.3, rel=0.10)
    assert min(cal.n_lines) >= 8 and len(cal.rejected_segments) > 0


@pytest.mark.parametrize("lam", [-0.3, 0.1])
def test_division_model_render_through_the_calibrator(grid_render, lam):
    """The one-parameter division model (``estimate_distortion="division"``): a
    render distorted with a known lambda gives lambda within 10 % and f inside its
    interval; the pixel map is the same whatever normaliser it is written with."""
    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate

    rng = np.random.default_rng(int(100 * (lam + 2)))
    truth = Distortion(lam, reference_focal_px=F_TRUE, division=True)
    img = _distorted_grid(grid_render, truth, rng)
    cal = calibrate(img, CalibrationOptions(lens=LensOptions(estimate="division")))
    assert cal.distortion.division
    assert abs(cal.focal_length_px - F_TRUE) <= 1.96 * cal.std_px
    assert cal.distortion.with_reference_focal(F_TRUE).k1 == pytest.approx(lam, rel=0.1)
    assert cal.std_distortion_px > 0
    assert cal.to_dict()["distortion"]["model"] == "division"
    given = calibrate(img, CalibrationOptions(lens=LensOptions(distortion=truth)))
    assert abs(given.focal_length_px - F_TRUE) <= 1.96 * given.std_px
