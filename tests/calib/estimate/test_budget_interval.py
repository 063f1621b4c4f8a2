"""The two things that make the calibrator's interval honest on clean images:

- the stroke-centre correction (a centroid finds the midpoint of a stroke's image,
  not the image of its centre line), checked on the design's exact geometry and on
  noise-free synthetic images;
- renormalization's noise level (the lines' scatter about their vanishing point)
  rescaling a wrong kappa, with Student's t on Satterthwaite's degrees of freedom,
  checked by a seeded line-level Monte Carlo.
"""

import math

import numpy as np
import pytest
from mcstats import coverage_bounds, within
from scipy.stats import t as student_t

from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.estimate.focal import (
    family_variance_shares,
    renormalized_std,
    satterthwaite_dof,
)
from focalgrid.calib.grid.detection import (
    centroid_corrected,
    perpendicular_vanishing_points,
)
from focalgrid.calib.grid.lines import RidgeLine
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy


def _h(p):
    return np.array([p[0], p[1], 1.0])


def _meet(l1, l2):
    x = np.cross(l1, l2)
    return x[:2] / x[2]


def _exact_midpoint_lines(design, samples=25):
    """Per stroke: the midpoints between the images of its two edges along the
    normals of its centre line's image (what an ideal centroid finds), as a
    RidgeLine with the measured width and taper, and the centre line's image."""
    out = []
    for fam in design.families:
        fam_out = []
        for s in fam.strokes:
            P = design.to_image(s.polygon())
            c = design.to_image(np.array([s.p0_mm, s.p1_mm]))
            e_minus = np.cross(_h(P[0]), _h(P[1]))
            e_plus = np.cross(_h(P[3]), _h(P[2]))
            d = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
            n = np.array([-d[1], d[0]])
            mids, widths = [], []
            for u in np.linspace(0.05, 0.95, samples):
                q = c[0] + u * (c[1] - c[0])
                ln = np.cross(_h(q), _h(q + n))
                a, b = _meet(ln, e_minus), _meet(ln, e_plus)
                mids.append((a + b) / 2)
                widths.append(np.linalg.norm(a - b))
            mids, widths = np.array(mids), np.array(widths)
            mid = mids.mean(axis=0)
            s_along = (mids - mid) @ d
            slope = np.sum(s_along * (widths - widths.mean())) / np.sum(s_along**2)
            rough = RidgeLine(
                midpoint=mid,
                direction=d,
                length=1.0,
                extent=mids[[0, -1]],
                points=mids,
                index=np.arange(samples),
                residuals=np.zeros(samples),
                width_px=float(widths.mean()),
                density=1.0,
                width_slope=float(slope),
            )
            fam_out.append((rough.refit(mids), np.cross(_h(c[0]), _h(c[1]))))
        out.append(fam_out)
    return out


def _distances(line: RidgeLine, centre) -> np.ndarray:
    """Distances of the fitted line's two ends from the centre line's image (the
    refit keeps the image's points, so the fit itself is what is measured)."""
    ends = np.asarray(line.extent, dtype=float)
    return np.abs(ends @ centre[:2] + centre[2]) / np.linalg.norm(centre[:2])


@pytest.mark.parametrize("lens_mm,stroke_px", [(18.0, 4.0), (35.0, 4.0), (18.0, 8.0)])
def test_centre_correction_is_exact_on_the_designs_geometry(lens_mm, stroke_px):
    cam = Camera(lens_mm / 36.0 * 1920, 1920, 1080)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=stroke_px))
    R = design.T_cam_plate[:3, :3]
    # the true vanishing points' N-vectors (unit 3-D directions)
    m = []
    for fam in design.families:
        v = R[:, :2] @ fam.direction
        m.append(v / np.linalg.norm(v) * np.sign(v[2]))
    vperp = perpendicular_vanishing_points(
        m[0], m[1], cam.focal_length_px, cam.principal_point_px
    )
    before, after = [], []
    for fam, v in zip(_exact_midpoint_lines(design), vperp, strict=True):
        for line, centre in fam:
            before.append(_distances(line, centre).max())
            after.append(_distances(centroid_corrected([line], v)[0], centre).max())
    before, after = np.array(before), np.array(after)
    # the midpoints are off by up to w^2 / (4 D): thousandths of a pixel
    assert before.max() > 1e-3 * (stroke_px / 4.0) ** 2
    assert after.max() < 1e-5, after.max()


def test_centre_correction_removes_the_bias_on_noise_free_images():
    cam = Camera(18.0 / 36.0 * 960, 960, 540)
    design = design_pattern(DesignParams(camera=cam, stroke_width_px=6.0))
    si = sy.render_design(design, noise=0.0, supersample=8)
    off = calibrate(
        si.image,
        CalibrationOptions(detection=DetectionOptions(centroid_correction=False)),
    )
    on = calibrate(si.image)
    e_off = off.focal_length_px - cam.focal_length_px
    e_on = on.focal_length_px - cam.focal_length_px
    assert e_off > 2 * off.std_px  # the bias: f too long
    assert abs(e_on) < 0.4 * abs(e_off), (e_on, e_off)
    assert abs(e_on) < 1.5 * on.std_px


ALPHA = math.radians(66.42182152)


def _trials(kappa_factor: float, *, trials: int, seed: int, n_lines: int = 11):
    est, cam = sy.optimal_grid_trials(
        trials=trials, seed=seed, kappa_factor=kappa_factor, n_lines=n_lines
    )
    assert np.all(est.converged)
    std, levels, dof = renormalized_std(est, np.array([n_lines, n_lines]), ALPHA)
    return est, levels, std, dof, cam


@pytest.mark.parametrize("kappa_factor", [0.25, 4.0])
def test_noise_level_rescales_a_wrong_kappa_and_t_interval_covers(kappa_factor):
    est, levels, std, dof, cam = _trials(kappa_factor, trials=3000, seed=7)
    # c N / (N - 2) is unbiased for the true / assumed variance ratio
    assert np.mean(levels) == pytest.approx(1.0 / kappa_factor, rel=0.05)
    # the raw interval is off by the factor, the rescaled one is not
    err = est.focal_length_px - cam.focal_length_px
    raw = np.mean(np.abs(err) <= 1.96 * est.std_px)
    assert (raw > 0.995) if kappa_factor > 1 else (raw < 0.75)  # ~0.67
    n = 11
    assert np.all((dof >= n - 2 - 1e-9) & (dof <= 2 * (n - 2) + 1e-9))
    q = student_t.ppf(0.975, dof)
    coverage = np.mean(np.abs(err) <= q * std)
    assert within(coverage, coverage_bounds(len(err))), coverage
    # with the normal quantile the estimated sigma would under-cover
    assert np.mean(np.abs(err) <= 1.96 * std) < coverage


def test_satterthwaite_dof_limits():
    est, levels, _, dof, _ = _trials(1.0, trials=200, seed=3)
    shares = family_variance_shares(est, ALPHA)
    np.testing.assert_allclose(shares.sum(axis=-1), 1.0)
    # both families share V[f] about equally at the optimal pose: ~2 (N - 2)
    assert np.median(dof) > 1.7 * 9
    # one family carrying all of V[f] leaves its own N - 2
    one = satterthwaite_dof(
        est, np.stack([levels[:, 0], 0 * levels[:, 1]], -1), 11, ALPHA
    )
    np.testing.assert_allclose(one, 9.0)
