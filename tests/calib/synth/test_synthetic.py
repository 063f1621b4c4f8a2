"""calib/synth/synthetic.py: the paper's model geometry (the families' directions,
the tilt for an angle theta, the roll), the model grid's image (each family
concurrent at its vanishing point), noisy line fits with the noise they were
given, the rendered design and checkerboard against their own truth, and the
analytic edge model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcstats import mean_bound

from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

CAM = Camera(800.0, 640, 480, (321.0, 238.0))
ALPHA = math.radians(66.42182152)


def _line(seg: np.ndarray) -> np.ndarray:
    """The unit-normal homogeneous line through a segment's two ends."""
    h = np.cross(np.append(seg[0], 1.0), np.append(seg[1], 1.0))
    return h / np.hypot(h[0], h[1])


@pytest.mark.parametrize("beta_deg", [20.0, 49.1, 70.0])
def test_family_directions(beta_deg):
    beta = math.radians(beta_deg)
    d = sy.family_directions(ALPHA, beta)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-15)
    assert math.acos(d[0] @ d[1]) == pytest.approx(ALPHA, rel=1e-12)
    _, _, normal = sy.plate_axes(beta)
    np.testing.assert_allclose(d @ normal, 0.0, atol=1e-15)  # in the plate
    assert math.acos(-normal[2]) == pytest.approx(beta, rel=1e-12)
    # both families at the same angle with the optical axis
    cos_theta = math.cos(ALPHA / 2) * math.sin(beta)
    np.testing.assert_allclose(d[:, 2], cos_theta, rtol=1e-12)


@pytest.mark.parametrize("theta_deg", [40.0, 50.76847951, 80.0])
def test_beta_for_theta_gives_that_theta(theta_deg):
    beta = sy.beta_for_theta(ALPHA, math.radians(theta_deg))
    d = sy.family_directions(ALPHA, beta)
    np.testing.assert_allclose(np.degrees(np.arccos(d[:, 2])), theta_deg, rtol=1e-10)


def test_beta_for_an_unreachable_theta_is_edge_on():
    """theta is at least alpha / 2 (the plate edge-on, beta = 90 degrees): a
    smaller theta gives that nearest pose."""
    beta = sy.beta_for_theta(ALPHA, math.radians(30.0))
    assert beta == pytest.approx(math.pi / 2)
    d = sy.family_directions(ALPHA, beta)
    np.testing.assert_allclose(np.arccos(d[:, 2]), ALPHA / 2, rtol=1e-12)


def test_roll_turns_the_image_about_the_principal_point():
    X = np.random.default_rng(0).uniform([-300, -200, 500], [300, 200, 2000], (20, 3))
    roll = math.radians(17.0)
    R = sy.roll_matrix(roll)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    pp = np.array(CAM.principal_point_px)
    turned = (CAM.project(X) - pp) @ R[:2, :2].T + pp
    np.testing.assert_allclose(CAM.project(X @ R.T), turned, atol=1e-9)
    # positive roll: x turns towards +y, clockwise on a y-down screen
    assert R[1, 0] > 0


def test_the_model_grids_families_meet_at_their_vanishing_points():
    beta = math.radians(49.1)
    segs = sy.lattice_segments(
        CAM, alpha_rad=ALPHA, beta_rad=beta, n_lines=7, spacing=40.0,
        length=300.0, distance=1000.0, roll_rad=0.1,
    )  # fmt: skip
    dirs = sy.family_directions(ALPHA, beta) @ sy.roll_matrix(0.1).T
    for fam, d in zip(segs, dirs, strict=True):
        assert fam.shape == (7, 2, 2)
        vp = CAM.project(d)
        for seg in fam:
            assert abs(_line(seg) @ np.append(vp, 1.0)) < 1e-6
    # the middle lines of the two families cross at the plate centre's image
    mid = np.cross(_line(segs[0][3]), _line(segs[1][3]))
    np.testing.assert_allclose(mid[:2] / mid[2], CAM.principal_point_px, atol=1e-9)


def test_simulated_fits_carry_the_noise_they_were_given():
    segs = sy.lattice_segments(
        CAM, alpha_rad=ALPHA, beta_rad=math.radians(49.1), n_lines=5,
        spacing=40.0, length=300.0, distance=1000.0,
    )  # fmt: skip
    eps, rho, trials = 0.8, 0.5, 400
    sim = sy.simulate_line_fits(
        segs, epsilon_px=eps, density=rho, trials=trials,
        rng=np.random.default_rng(1),
    )  # fmt: skip
    assert sim.kappa == pytest.approx(eps**2 / rho)
    fam = sim.families[0]
    assert fam.midpoints.shape == (trials, 5, 2)
    # normal residuals: eps^2 / 2 per axis; each trial's mean over its n - 2
    # degrees of freedom is sigma^2 chi^2_dof / dof
    n = [max(3, round(rho * np.linalg.norm(b - a))) for f in segs for a, b in f]
    dof = sum(k - 2 for k in n)
    sigma2 = eps**2 / 2
    spread = sigma2 * math.sqrt(2 / dof)
    assert abs(sim.residual_ms.mean() - sigma2) < mean_bound(trials, spread)
    # the fitted directions scatter about the true ones, the lengths are n / rho
    true_d = segs[0][:, 1] - segs[0][:, 0]
    true_d /= np.linalg.norm(true_d, axis=1)[:, None]
    cos = np.abs(np.einsum("tni,ni->tn", fam.directions, true_d))
    assert np.all(cos > 1 - 1e-4)
    np.testing.assert_allclose(fam.lengths[0], np.array(n[:5]) / rho)


@pytest.fixture(scope="module")
def design():
    return design_pattern(DesignParams(camera=Camera(500.0, 480, 270)))


def test_render_design_strokes_on_the_true_lines(design):
    si = sy.render_design(design)
    assert si.image.shape == (270, 480) and si.image.dtype == np.uint8
    assert si.camera == design.camera and si.angle_deg == design.alpha_deg
    for fam, vp in zip(si.segments, si.vanishing_points_px, strict=True):
        assert len(fam) == design.lines_per_family
        for seg in fam:
            assert abs(_line(seg) @ np.append(vp, 1.0)) < 1e-6 * np.linalg.norm(vp)
            mid = np.round(seg.mean(axis=0)).astype(int)
            assert si.image[mid[1], mid[0]] < 128  # dark on its centre line
    # the plate is near white (0.92), strokes near black (0.06)
    assert np.percentile(si.image, 90) == pytest.approx(0.92 * 255, abs=2)
    assert si.image.min() <= round(0.06 * 255) + 2


def test_render_noise_is_seeded_and_of_the_given_size(design):
    a = sy.render_design(design, noise=0.02, rng=np.random.default_rng(3)).image
    b = sy.render_design(design, noise=0.02, rng=np.random.default_rng(3)).image
    c = sy.render_design(design, noise=0.02, rng=np.random.default_rng(4)).image
    clean = sy.render_design(design).image
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    mid = (clean > 10) & (clean < 245)  # no clipping
    d = a[mid].astype(float) - clean[mid]
    assert np.std(d) == pytest.approx(0.02 * 255, rel=0.05)
    deep = sy.render_design(design, bit_depth=16).image
    assert deep.dtype == np.uint16
    assert np.max(np.abs(deep / 257.0 - clean)) <= 0.51


def test_checkerboard_polygons():
    cells, corners = sy.checkerboard_polygons(5, 7, 10.0, angle_deg=60.0)
    assert len(cells) == math.ceil(5 * 7 / 2)
    assert corners.shape == (4, 6, 2)
    e1, e2 = cells[0][1] - cells[0][0], cells[0][3] - cells[0][0]
    assert np.linalg.norm(e1) == pytest.approx(10.0)
    assert math.degrees(math.acos(e1 @ e2 / 100.0)) == pytest.approx(60.0)
    # every inner corner is a vertex of two dark cells; the board is centred
    verts = np.concatenate(cells)
    for c in corners.reshape(-1, 2):
        assert np.sum(np.linalg.norm(verts - c, axis=1) < 1e-9) == 2
    np.testing.assert_allclose(corners.reshape(-1, 2).mean(axis=0), 0.0, atol=1e-12)


def test_render_checkerboard_corner_lines_meet_at_the_vanishing_points():
    si = sy.render_checkerboard(CAM, rows=6, cols=8, board_yaw_deg=20.0)
    assert [len(f) for f in si.segments] == [5, 7]
    for fam, vp in zip(si.segments, si.vanishing_points_px, strict=True):
        for seg in fam:
            assert abs(_line(seg) @ np.append(vp, 1.0)) < 1e-6 * np.linalg.norm(vp)


def test_analytic_polygon_edges():
    """A square painted at 0.2 on 1.0: the value inside, 1 far outside, the mean
    at an edge's middle (the blurred half-plane is 1/2 there), and the ink the
    square's area (edges symmetric; corners lose a little)."""
    img = np.ones((100, 120), np.float32)
    sq = np.array([[30.0, 20.0], [90.0, 20.0], [90.0, 80.0], [30.0, 80.0]])
    sy.paint_polygons_analytic(img, [sq], 0.2, sigma_px=0.8)
    assert img[50, 60] == pytest.approx(0.2, abs=1e-6)
    assert img[5, 5] == 1.0
    assert img[50, 30] == pytest.approx(0.6, abs=1e-6)  # x = 30 is the edge
    assert np.sum(1.0 - img) / 0.8 == pytest.approx(60 * 60, rel=1e-3)
    # the orientation of the vertices does not matter
    other = np.ones_like(img)
    sy.paint_polygons_analytic(other, [sq[::-1]], 0.2, sigma_px=0.8)
    np.testing.assert_allclose(other, img, atol=1e-6)
