"""Several views of one print (calib/estimate/sharedpattern.py, fuse_views): the
print's angle error is one error in every view. A line-level Monte Carlo (each
trial one print, its angle drawn from its tolerance, three views of it):

- camera rolls: the joint interval covers 95 % (both sides checked) when the
  angle is shared, its pattern part is the views' own (not shrunk by sqrt(3)),
  and treating it as independent per view (one_print=False) under-covers;
- three tilts with ``estimate_angle``: f and the angle both covered at 95 %
  with their joint covariance, and the angle's interval narrower than the prior;
- rolls with ``estimate_angle``: refused, saying why.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from mcstats import coverage_bounds

from focalgrid.calib.camera import Camera
from focalgrid.calib.core import NotObservableError
from focalgrid.calib.estimate import (
    ALPHA_STAR,
    BETA_STAR_DEG,
    ViewObservation,
    estimate_focal,
    fuse_views,
)
from focalgrid.calib.estimate.focal import LineSet
from focalgrid.calib.synth.synthetic import lattice_segments, simulate_line_fits

CAM = Camera(1000.0, 1280, 960)
#: the print's angle tolerance: 1 mrad (0.057 deg), its f part about 0.33 % at
#: beta*, ten times the lines' part here
SIGMA_ALPHA = 1e-3


def _views(rng, alpha_true, poses, trials, *, eps=1.0, angle_std=SIGMA_ALPHA):
    """Per trial, the views (tilt deg, roll deg) of a print whose angle is
    alpha_true[t] (lines' noise ``eps`` px), solved with the design's angle and
    carrying its tolerance ``angle_std``."""
    per_trial = [[] for _ in range(trials)]
    for beta, roll in poses:
        fits = []
        for t in range(trials):
            segs = lattice_segments(
                CAM,
                alpha_rad=float(alpha_true[t]),
                beta_rad=math.radians(beta),
                n_lines=11,
                spacing=40.0,
                length=400.0,
                distance=1000.0,
                roll_rad=math.radians(roll),
            )
            sim = simulate_line_fits(
                segs, epsilon_px=eps, density=0.5, trials=1, rng=rng
            )
            fits.append(sim)
        for t, sim in enumerate(fits):
            fams = tuple(
                LineSet(f.midpoints[0], f.directions[0], f.lengths[0])
                for f in sim.families
            )
            est = estimate_focal(
                fams,
                angle_rad=ALPHA_STAR,
                principal_point=CAM.principal_point_px,
                kappa=sim.kappa,
                initial_focal_px=CAM.focal_length_px,
            )
            per_trial[t].append(
                ViewObservation.from_estimate(
                    est,
                    CAM.principal_point_px,
                    ALPHA_STAR,
                    angle_std_rad=angle_std,
                    label=f"{beta}/{roll}",
                )
            )
    return per_trial


def _inside(lo, hi, v) -> bool:
    return lo <= v <= hi


def test_rolls_share_the_prints_error_and_do_not_shrink_it():
    trials = 300
    rng = np.random.default_rng(2323)
    alpha_true = ALPHA_STAR + rng.normal(0, SIGMA_ALPHA, trials)
    poses = [(BETA_STAR_DEG, r) for r in (0.0, 25.0, -40.0)]
    views = _views(rng, alpha_true, poses, trials)
    f = CAM.focal_length_px
    shared = independent = 0
    for t in range(trials):
        j = fuse_views(views[t])
        shared += _inside(*j.ci95_px, f)
        ji = fuse_views(views[t], one_print=False)
        independent += _inside(*ji.ci95_px, f)
        if t == 0:
            # never shrunk: the joint pattern part is each view's own
            own = [
                abs(
                    f
                    * math.sin(ALPHA_STAR)
                    * SIGMA_ALPHA
                    / (
                        2 * v.m[0][2] * v.m[1][2]
                        - math.cos(ALPHA_STAR) * (v.m[0][2] ** 2 + v.m[1][2] ** 2)
                    )
                )
                for v in views[t]
            ]
            assert j.std_pattern_px == pytest.approx(np.mean(own), rel=0.01)
    lo, hi = coverage_bounds(trials, 0.95)
    assert lo <= shared / trials <= hi, shared / trials
    assert independent / trials < lo, independent / trials


def test_three_tilts_estimate_f_and_the_angle():
    """Prints within the default tolerance (0.3 % x/y: 0.158 deg), lines a
    fifth as noisy as above (a sharp photo)."""
    trials = 250
    rng = np.random.default_rng(777)
    tol = math.sin(ALPHA_STAR) * 0.003
    alpha_true = ALPHA_STAR + rng.normal(0, tol, trials)
    poses = [(35.0, 0.0), (BETA_STAR_DEG, 0.0), (60.0, 0.0)]
    views = _views(rng, alpha_true, poses, trials, eps=0.2, angle_std=tol)
    f = CAM.focal_length_px
    f_in = a_in = 0
    narrower = 0
    for t in range(trials):
        j = fuse_views(views[t], estimate_angle=True)
        assert j.pattern.estimated and j.std_pattern_px == 0.0
        f_in += _inside(*j.ci95_px, f)
        a_in += _inside(*j.angle_ci95_deg, math.degrees(alpha_true[t]))
        narrower += j.pattern.angle_std_deg < math.degrees(tol)
    lo, hi = coverage_bounds(trials, 0.95)
    assert lo <= f_in / trials <= hi, f_in / trials
    assert lo <= a_in / trials <= hi, a_in / trials
    assert narrower == trials


def test_rolls_cannot_estimate_the_angle():
    rng = np.random.default_rng(5)
    views = _views(rng, [ALPHA_STAR], [(BETA_STAR_DEG, r) for r in (0, 30, 60)], 1)[0]
    with pytest.raises(NotObservableError, match="rolling the camera") as exc:
        fuse_views(views, estimate_angle=True)
    assert re.search(r"tilts 49\.\d, 49\.\d, 49\.\d deg", str(exc.value))
    with pytest.raises(NotObservableError, match="at least 2"):
        fuse_views(views[:1], estimate_angle=True)


def test_an_exact_print_is_as_before():
    """Views without a tolerance: the same joint f and sigma as without the
    shared unknown at all (the library's default)."""
    rng = np.random.default_rng(9)
    views = _views(rng, [ALPHA_STAR], [(BETA_STAR_DEG, r) for r in (0, 30)], 1)[0]
    exact = [replace(v, angle_std_rad=0.0) for v in views]
    j = fuse_views(exact)
    assert not j.pattern.shared and j.std_pattern_px == 0.0
    assert j.pattern.angle_deg == pytest.approx(math.degrees(ALPHA_STAR), abs=1e-12)
