"""Lens distortion: the model, its inverse, the plumb-line estimate, its errors."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from mcstats import mean_bound, std_ratio_bounds, within

from focalgrid.calib.camera.distortion import Distortion, DistortionModel
from focalgrid.calib.core.errors import InputError, NotObservableError
from focalgrid.calib.estimate.plumbline import (
    estimate_radial_distortion,
    focal_variance_from_distortion,
    plumb_line_residuals,
    solve_focal_fixed_point,
)


# A test-side helper (the product does not need it).
def grid_point_sets(
    corners_px: np.ndarray, pattern_size: tuple[int, int]
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Rows and columns of a checkerboard's inner corners as straight point sets.

    Args:
        corners_px (ndarray (cols * rows, 2) or (cols * rows, 1, 2)): corners in
            OpenCV's order (row by row, ``cols`` per row).
        pattern_size (tuple[int, int]): (cols, rows) of inner corners, as passed to
            ``cv2.findChessboardCorners`` (e.g. (9, 6)).

    Returns:
        tuple[list[ndarray (cols, 2)], list[ndarray (rows, 2)]]: the ``rows`` rows
        (one line family) and the ``cols`` columns (the other family).
    """
    cols, rows = pattern_size
    g = np.asarray(corners_px, dtype=float).reshape(rows, cols, 2)
    return [g[i] for i in range(rows)], [g[:, j] for j in range(cols)]


REF = (-0.2659, -0.0414, 0.0020, -0.0003, 0.2419)  # OpenCV sample camera
REF_F, REF_PP = 536.45, (342.05, 235.98)
HD_F, HD_PP = 1866.6666666666667, (959.5, 539.5)


def _pixel_grid(w: int, h: int, step: int = 1) -> np.ndarray:
    yy, xx = np.mgrid[0:h:step, 0:w:step]
    return np.column_stack([xx.ravel(), yy.ravel()]).astype(float)


@pytest.mark.parametrize(
    ("dist", "f", "pp", "size"),
    [
        (Distortion(*REF), REF_F, REF_PP, (640, 480)),
        (Distortion(-0.3), HD_F, HD_PP, (1920, 1080)),
        (Distortion(0.1, 0.02, 0.001, -0.002), HD_F, HD_PP, (1920, 1080)),
    ],
)
def test_undistort_inverts_distort_over_the_frame(dist, f, pp, size):
    pts = _pixel_grid(*size, step=3)
    u = dist.undistort_points(pts, f, pp)
    assert np.all(np.isfinite(u))
    back = dist.distort_points(u, f, pp)
    assert np.max(np.abs(back - pts)) < 1e-3  # the brief's bound; actually ~1e-9
    assert np.max(np.abs(back - pts)) < 1e-6
    # and the other way round
    d = dist.distort_points(pts, f, pp)
    assert np.max(np.abs(dist.undistort_points(d, f, pp) - pts)) < 1e-6


def test_agrees_with_opencv():
    dist = Distortion(*REF)
    K = np.array([[REF_F, 0, REF_PP[0]], [0, REF_F, REF_PP[1]], [0, 0, 1.0]])
    pts = _pixel_grid(640, 480, step=7)
    # forward: cv2.projectPoints of the rays of the ideal pixels
    rays = np.column_stack([(pts - REF_PP) / REF_F, np.ones(len(pts))])
    proj, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist.coefficients)
    assert (
        np.max(np.abs(proj.reshape(-1, 2) - dist.distort_points(pts, REF_F, REF_PP)))
        < 1e-6
    )
    # inverse: OpenCV's few fixed-point iterations are close, ours is exact
    ocv = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, dist.coefficients, P=K)
    ours = dist.undistort_points(pts, REF_F, REF_PP)
    assert np.max(np.abs(ocv.reshape(-1, 2) - ours)) < 0.05


def test_reference_focal_fixes_the_pixel_map():
    given = Distortion(*REF, reference_focal_px=REF_F)
    tentative = Distortion(*REF)
    pts = _pixel_grid(640, 480, step=11)
    a = given.undistort_points(pts, 700.0, REF_PP)  # the tentative f is ignored
    b = tentative.undistort_points(pts, REF_F, REF_PP)
    assert np.max(np.abs(a - b)) < 1e-9
    c = tentative.undistort_points(pts, 700.0, REF_PP)
    assert np.max(np.abs(a - c)) > 1.0  # without a reference, f matters
    with pytest.raises(InputError):
        tentative.undistort_points(pts, None, REF_PP)


def test_with_reference_focal_is_the_same_map():
    d = Distortion(-0.2, 0.05, 0.001, -0.002, 0.01, reference_focal_px=1000.0)
    e = d.with_reference_focal(1866.0)
    pts = _pixel_grid(1920, 1080, step=17)
    assert (
        np.max(
            np.abs(
                d.distort_points(pts, None, HD_PP) - e.distort_points(pts, None, HD_PP)
            )
        )
        < 1e-9
    )
    assert e.k1 == pytest.approx(-0.2 * 1.866**2)


def test_parse_and_from_coefficients():
    d = Distortion.parse("-0.2659,-0.0414,0.0020,-0.0003,0.2419")
    assert d.coefficients == pytest.approx(REF)
    assert Distortion.parse("-0.1").coefficients == pytest.approx([-0.1, 0, 0, 0, 0])
    assert Distortion.parse("-0.1 0.02").k2 == 0.02
    assert Distortion.parse("-0.1,0.02@536.45").reference_focal_px == 536.45
    assert Distortion.parse("-0.1").reference_focal_px is None
    for bad in ("-0.1@x", "-0.1@-5"):
        with pytest.raises(InputError):
            Distortion.parse(bad)
    for bad in ("", "a,b", "1,2,3,4,5,6"):
        with pytest.raises(InputError):
            Distortion.parse(bad)
    assert Distortion.from_coefficients([0.1, 0, 0, 0]).k1 == 0.1
    assert Distortion.from_coefficients([0.1, 0, 0, 0, 0, 0, 0, 0]).k1 == 0.1
    with pytest.raises(InputError):
        Distortion.from_coefficients([0.1, 0, 0, 0, 0, 0.3, 0, 0])
    assert "k1 = -0.2659" in d.describe()


def test_undistort_map_applies_the_distortion_to_an_image():
    """remap(ideal, undistort_map) moves an ideal dot to its distorted position."""
    w, h, f = 320, 240, 300.0
    pp = ((w - 1) / 2, (h - 1) / 2)
    dist = Distortion(-0.3, reference_focal_px=f)
    ideal = np.zeros((h, w), np.float32)
    cv2.circle(ideal, (270 * 16, 200 * 16), 2 * 16, 1.0, -1, cv2.LINE_AA, shift=4)
    mx, my = dist.undistort_map(w, h, principal_point=pp)
    img = cv2.remap(ideal, mx, my, cv2.INTER_LINEAR)
    yy, xx = np.mgrid[0:h, 0:w]
    centroid = np.array([(img * xx).sum(), (img * yy).sum()]) / img.sum()
    expected = dist.distort_points(np.array([[270.0, 200.0]]), None, pp)[0]
    assert np.hypot(*(centroid - expected)) < 0.1  # a disc's centroid moves a bit
    assert np.hypot(*(centroid - [270, 200])) > 5  # it did move


def _random_lines(rng, dist, *, n_lines=16, n_pts=40, noise=0.2, size=(1920, 1080)):
    """Point sets of random straight lines (ideal), distorted, with noise."""
    w, h = size
    pp = ((w - 1) / 2, (h - 1) / 2)
    sets, truth = [], []
    while len(sets) < n_lines:
        a = rng.uniform(0, math.pi)
        p0 = rng.uniform([0.15 * w, 0.15 * h], [0.85 * w, 0.85 * h])
        t = np.linspace(-0.6 * w, 0.6 * w, n_pts)
        P = p0 + np.outer(t, [math.cos(a), math.sin(a)])
        D = dist.distort_points(P, None, pp)
        keep = (D[:, 0] > 0) & (D[:, 0] < w - 1) & (D[:, 1] > 0) & (D[:, 1] < h - 1)
        if keep.sum() < 10:
            continue
        truth.append(D[keep])
        sets.append(D[keep] + rng.normal(0, noise, (keep.sum(), 2)))
    return sets, truth, pp


@pytest.mark.parametrize("k1", [-0.3, -0.1, 0.1])
def test_plumb_line_recovers_k1_exactly_without_noise(k1):
    rng = np.random.default_rng(1)
    true = Distortion(k1, reference_focal_px=HD_F)
    _, sets, pp = _random_lines(rng, true)
    est = estimate_radial_distortion(sets, principal_point=pp, scale_px=HD_F)
    assert est.k1 == pytest.approx(k1, abs=1e-7)
    assert est.reference_focal_px == HD_F
    # A different normaliser gives the same pixel map.
    est2 = estimate_radial_distortion(sets, principal_point=pp, scale_px=1000.0)
    assert est2.with_reference_focal(HD_F).k1 == pytest.approx(k1, abs=1e-6)
    r = plumb_line_residuals(sets, est, principal_point=pp)
    assert np.max(np.abs(r)) < 1e-5


def test_plumb_line_k1k2():
    rng = np.random.default_rng(2)
    true = Distortion(-0.25, 0.08, reference_focal_px=HD_F)
    _, sets, pp = _random_lines(rng, true, n_lines=25)
    est = estimate_radial_distortion(
        sets, principal_point=pp, scale_px=HD_F, model=DistortionModel.K1K2
    )
    assert est.k1 == pytest.approx(-0.25, abs=1e-5)
    assert est.k2 == pytest.approx(0.08, abs=1e-4)


def test_plumb_line_standard_errors_monte_carlo():
    """Seeded Monte Carlo: the spread of k1 over noisy repeats matches the reported
    standard error within 15 %, and the estimate is unbiased."""
    rng = np.random.default_rng(3)
    true = Distortion(-0.1, reference_focal_px=HD_F)
    _, clean, pp = _random_lines(rng, true, n_lines=12, n_pts=30)
    k1s, stds = [], []
    for _ in range(300):
        noisy = [c + rng.normal(0, 0.3, c.shape) for c in clean]
        e = estimate_radial_distortion(noisy, principal_point=pp, scale_px=HD_F)
        k1s.append(e.k1)
        stds.append(e.std[0])
    k1s = np.array(k1s)
    spread = k1s.std(ddof=1)
    predicted = float(np.sqrt(np.mean(np.square(stds))))
    # first order in the noise: 3 % model allowance on the 300 trials' bounds
    assert within(spread / predicted, std_ratio_bounds(len(k1s)), allowance=0.03)
    assert abs(k1s.mean() - (-0.1)) < mean_bound(len(k1s), spread)
    # and the k1k2 model's standard errors too
    k, s = [], []
    for _ in range(150):
        noisy = [c + rng.normal(0, 0.3, c.shape) for c in clean]
        e = estimate_radial_distortion(
            noisy, principal_point=pp, scale_px=HD_F, model="k1k2"
        )
        k.append([e.k1, e.k2])
        s.append(e.std[:2])
    k, s = np.array(k), np.array(s)
    ratios = k.std(axis=0, ddof=1) / np.sqrt((s**2).mean(axis=0))
    assert all(within(r, std_ratio_bounds(len(k)), allowance=0.03) for r in ratios)


def test_plumb_line_rejects_curved_sets_and_wild_points():
    """A set that is not a physical straight line (a hand's curved edge) and a few
    wild points (a clip) are dropped; k1 is unaffected."""
    rng = np.random.default_rng(5)
    true = Distortion(-0.2, reference_focal_px=HD_F)
    sets, _, pp = _random_lines(rng, true, n_lines=14, noise=0.2)
    clean = estimate_radial_distortion(sets, principal_point=pp, scale_px=HD_F)
    t = np.linspace(0, math.pi / 2, 80)
    arc = np.column_stack([600 + 250 * np.cos(t), 300 + 250 * np.sin(t)])
    wild = [p.copy() for p in sets]
    wild[3][5:9] += 15.0
    dirty = [*wild, arc]
    plain = estimate_radial_distortion(
        dirty, principal_point=pp, scale_px=HD_F, reject_outliers=False
    )
    robust = estimate_radial_distortion(dirty, principal_point=pp, scale_px=HD_F)
    assert abs(plain.k1 - clean.k1) > 10 * clean.std[0]  # the clutter would bias it
    assert robust.k1 == pytest.approx(clean.k1, abs=2 * clean.std[0])
    # (the line with the wild points may go as a whole: 13 of 14 lines left)
    assert robust.std[0] == pytest.approx(clean.std[0], rel=0.25)


def test_radial_lines_do_not_observe_distortion():
    pp = (959.5, 539.5)
    sets = []
    for a in np.linspace(0, math.pi, 6, endpoint=False):
        t = np.linspace(50, 500, 20)
        sets.append(np.array(pp) + np.outer(t, [math.cos(a), math.sin(a)]))
    with pytest.raises(NotObservableError):
        estimate_radial_distortion(sets, principal_point=pp, scale_px=HD_F)
    with pytest.raises(NotObservableError):
        estimate_radial_distortion(sets[:1], principal_point=pp, scale_px=HD_F)
    rng = np.random.default_rng(4)
    noisy = [p + rng.normal(0, 0.3, p.shape) for p in sets]
    with pytest.raises(NotObservableError):
        estimate_radial_distortion(noisy, principal_point=pp, scale_px=HD_F)


def test_grid_point_sets_order():
    cols, rows = 9, 6
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2)
    r, c = grid_point_sets(g.astype(float), (cols, rows))
    assert len(r) == rows and len(c) == cols
    assert np.all(r[2][:, 1] == 2) and np.all(c[4][:, 0] == 4)


def test_fixed_point_solver_where_substitution_diverges():
    # F(f) = 1.6 f - 300: fixed point 500, slope 1.6 (f <- F(f) runs away)
    f, slope = solve_focal_fixed_point(lambda f: 1.6 * f - 300.0, 640.0)
    assert f == pytest.approx(500.0, rel=1e-9)
    assert slope == pytest.approx(1.6, rel=1e-6)
    # NaN beyond some f: the step is pulled back
    f, _ = solve_focal_fixed_point(
        lambda f: 1.6 * f - 300.0 if f < 700 else math.nan, 650.0
    )
    assert f == pytest.approx(500.0, rel=1e-9)
    with pytest.raises(NotObservableError):
        solve_focal_fixed_point(lambda f: f + 10.0, 500.0)


def test_focal_variance_from_distortion_is_linear_propagation():
    d = Distortion(-0.1, 0.02, std=(0.01, 0.005, 0, 0, 0), reference_focal_px=1000.0)
    var = focal_variance_from_distortion(lambda e: 500 + 100 * e.k1 + 40 * e.k2, d)
    assert var == pytest.approx(1.0 + 0.04, rel=1e-9)
    assert focal_variance_from_distortion(lambda e: 1.0, Distortion(-0.1)) == 0.0
    one_sided = focal_variance_from_distortion(
        lambda e: 500 + 100 * e.k1 + 40 * e.k2, d, focal_at_estimate=500 - 10 + 0.8
    )
    assert one_sided == pytest.approx(1.04, rel=1e-9)


@pytest.mark.parametrize("lam", [-0.45, -0.1, 0.2])
def test_division_model_round_trip_and_rescaling(lam):
    d = Distortion(lam, reference_focal_px=640.0, division=True)
    pp = (320.0, 240.0)
    rng = np.random.default_rng(3)
    ideal = rng.uniform([0, 0], [640, 480], size=(200, 2))
    dist = d.distort_points(ideal, principal_point=pp)
    ok = np.all(np.isfinite(dist), axis=1)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(
        d.undistort_points(dist[ok], principal_point=pp), ideal[ok], atol=1e-9
    )
    # x_u = x_d / (1 + lambda r_d^2), r_d normalised by the reference focal length
    x = (dist[ok] - pp) / 640.0
    want = x / (1 + lam * (x**2).sum(1, keepdims=True)) * 640.0 + pp
    np.testing.assert_allclose(ideal[ok], want, atol=1e-9)
    # the same pixel map written with another normaliser
    d2 = d.with_reference_focal(500.0)
    assert d2.division and d2.k1 == pytest.approx(lam * (500 / 640) ** 2)
    np.testing.assert_allclose(
        d2.undistort_points(dist[ok], principal_point=pp), ideal[ok], atol=1e-9
    )
    assert d.to_dict()["model"] == "division"
    assert "division" in d.describe()
    with pytest.raises(InputError):
        Distortion(lam, 0.1, division=True)


def test_plumb_line_division_recovers_lambda():
    lam = -0.35
    truth = Distortion(lam, reference_focal_px=600.0, division=True)
    pp = (320.0, 240.0)
    rng = np.random.default_rng(5)
    sets = []
    for _ in range(12):  # straight lines in the ideal image, distorted
        a = rng.uniform(0, np.pi)
        c = np.array(pp) + rng.uniform(-200, 200, 2)
        t = np.linspace(-250, 250, 40)[:, None]
        line = c + t * np.array([np.cos(a), np.sin(a)])
        line = line[(line[:, 0] > 0) & (line[:, 0] < 640) & (line[:, 1] > 0)]
        line = line[line[:, 1] < 480]
        pts = truth.distort_points(line, principal_point=pp)
        sets.append(pts + rng.normal(0, 0.05, pts.shape))
    est = estimate_radial_distortion(
        sets, principal_point=pp, scale_px=600.0, model="division"
    )
    assert est.division
    assert est.k1 == pytest.approx(lam, abs=4 * est.std[0])
    assert est.std[0] < 0.01
