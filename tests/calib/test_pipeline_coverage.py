"""Which kappa rule gives honest intervals? A seeded Monte Carlo over synthetic
*images* (same design, independent noise): the default (the residual kappa
rescaled by renormalization's noise level, Student's t interval) and the residual
kappa alone must cover the truth about 95 % of the time with z-scores of unit
spread; the paper's half-width rule gives far too wide intervals on such images."""

import math

import numpy as np
import pytest
from mcstats import coverage_bounds, mean_bound, std_ratio_bounds, within

from focalgrid.calib import CalibrationOptions, FocalOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.estimate.kappa import KappaMethod
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

CAM = Camera(35.0 / 36.0 * 800, 800, 450)
TRIALS = 40


@pytest.mark.slow
def test_residual_kappa_is_honest_and_half_width_is_pessimistic():
    design = design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))
    z = {m.value: [] for m in KappaMethod}
    inside = []
    for seed in range(TRIALS):
        si = sy.render_design(
            design, noise=0.03, blur_px=0.6, rng=np.random.default_rng(1000 + seed)
        )
        cal = calibrate(si.image)
        assert cal.kappa_method is KappaMethod.RENORMALIZATION
        assert 2 * 3 <= cal.dof <= 2 * (max(cal.n_lines) - 2)
        lo, hi = cal.ci95_px
        inside.append(lo <= CAM.focal_length_px <= hi)
        err = cal.focal_length_px - CAM.focal_length_px
        z["renormalization"].append(err / cal.std_px)
        res = calibrate(
            si.image, CalibrationOptions(focal=FocalOptions(kappa_method="residual"))
        )
        assert res.focal_length_px == pytest.approx(cal.focal_length_px, rel=1e-9)
        for method in ("residual", "half-width"):
            # V[f] is proportional to kappa (same lines, same weights up to scale)
            std = res.std_px * math.sqrt(res.kappa_estimates[method] / res.kappa)
            z[method].append(err / std)
    # 40 trials: the coverage alone cannot show an interval too wide (40/40 is
    # likely enough), so the z-scores' spread is checked from below as well.
    coverage = np.mean(inside)
    assert within(coverage, coverage_bounds(TRIALS)), (coverage, z["renormalization"])
    for method in ("renormalization", "residual"):
        zm = np.array(z[method])
        # t intervals on ~2(N - 2) dof: z has spread sqrt(dof / (dof - 2)) ~ 1.03,
        # within the sampling bounds of 40 draws
        assert within(zm.std(ddof=1), std_ratio_bounds(TRIALS)), (method, zm.std())
        assert abs(zm.mean()) < mean_bound(TRIALS)
    zr = np.array(z["residual"])
    zh = np.array(z["half-width"])
    assert within(np.mean(np.abs(zr) <= 1.96), coverage_bounds(TRIALS))
    # half-width: always covers, but the interval is many times too wide
    assert np.all(np.abs(zh) <= 1.96)
    assert zh.std() < 0.3
