"""Which kappa rule gives honest intervals? A seeded Monte Carlo over synthetic
*images* (same design, independent noise): the residual-based kappa (the default)
must cover the truth about 95 % of the time with z-scores of unit spread; the
paper's half-width rule gives far too wide intervals on such images."""

import math

import numpy as np

from focalgrid.calib import synthetic as sy
from focalgrid.calib.calibrate import calibrate
from focalgrid.calib.camera import Camera
from focalgrid.calib.design import DesignParams, design_pattern
from focalgrid.calib.kappa import KappaMethod

CAM = Camera(35.0 / 36.0 * 800, 800, 450)
TRIALS = 40


def test_residual_kappa_is_honest_and_half_width_is_pessimistic():
    design = design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))
    z = {m.value: [] for m in KappaMethod}
    for seed in range(TRIALS):
        si = sy.render_design(
            design, noise=0.03, blur_px=0.6, rng=np.random.default_rng(1000 + seed)
        )
        cal = calibrate(si.image)
        assert cal.kappa_method is KappaMethod.RESIDUAL
        for method, kappa in cal.kappa_estimates.items():
            # V[f] is proportional to kappa (same lines, same weights up to scale)
            std = cal.std_px * math.sqrt(kappa / cal.kappa)
            z[method].append((cal.focal_length_px - CAM.focal_length_px) / std)
    zr = np.array(z["residual"])
    zh = np.array(z["half-width"])
    coverage = np.mean(np.abs(zr) <= 1.96)
    assert 0.85 <= coverage <= 1.0, (coverage, zr)
    assert 0.7 < zr.std() < 1.4, zr.std()
    assert abs(zr.mean()) < 0.6
    # half-width: always covers, but the interval is many times too wide
    assert np.all(np.abs(zh) <= 1.96)
    assert zh.std() < 0.3
