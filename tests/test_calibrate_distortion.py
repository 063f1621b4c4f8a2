"""The lens-distortion hook: ridge points are undistorted with the tentative f
before the lines are fitted. A synthetic image is warped with a known barrel
distortion; ignoring it biases f, passing it recovers f."""

import numpy as np
import pytest

from focalgrid.calib import synthetic as sy
from focalgrid.calib.calibrate import calibrate
from focalgrid.calib.camera import Camera
from focalgrid.calib.design import DesignParams, design_pattern

distortion = pytest.importorskip("focalgrid.calib.distortion")


class _Recorder:
    """An identity distortion that records the focal lengths it is called with."""

    def __init__(self):
        self.focals = []

    def undistort_points(self, points_px, focal_length_px, principal_point):
        self.focals.append(float(focal_length_px))
        return np.asarray(points_px, dtype=float)


def _warp(image, dist, f, pp):
    import cv2

    H, W = image.shape
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    src = dist.undistort_points(np.stack([xx.ravel(), yy.ravel()], 1), f, pp)
    src = np.nan_to_num(src, nan=-10.0).astype(np.float32)
    mx = src[:, 0].reshape(H, W)
    my = src[:, 1].reshape(H, W)
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderValue=30)


def test_identity_hook_is_called_with_the_settling_focal_length():
    cam = Camera(700.0, 800, 450)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    img = sy.render_design(d, noise=0.02, rng=np.random.default_rng(0)).image
    rec = _Recorder()
    a = calibrate(img, distortion=rec)
    b = calibrate(img, distortion=distortion.Distortion())  # identity, same path
    assert a.focal_length_px == pytest.approx(b.focal_length_px, rel=1e-9)
    # with a distortion the profiles are re-centred on the (possibly curved)
    # strokes; on straight strokes that agrees with the plain path within sigma
    c = calibrate(img)
    assert abs(a.focal_length_px - c.focal_length_px) < c.std_px
    assert rec.focals and rec.focals[-1] == pytest.approx(a.focal_length_px, rel=1e-6)


def test_known_barrel_distortion_is_removed():
    cam = Camera(700.0, 800, 450)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    ideal = sy.render_design(d, noise=0.0, edge_sigma_px=0.7).image
    dist = distortion.Distortion(k1=-0.08, k2=0.01)
    warped = _warp(
        ideal.astype(np.float32), dist, cam.focal_length_px, cam.principal_point_px
    )
    rng = np.random.default_rng(1)
    noisy = np.clip(warped + rng.normal(0, 0.02 * 255, warped.shape), 0, 255)
    img = noisy.round().astype(np.uint8)
    plain = calibrate(img)
    fixed = calibrate(img, distortion=dist)
    f = cam.focal_length_px
    assert abs(fixed.focal_length_px / f - 1) < 1e-3
    lo, hi = fixed.ci95_px
    assert lo <= f <= hi, (fixed.focal_length_px, fixed.std_px)
    # ignoring the distortion is clearly worse
    assert abs(plain.focal_length_px - f) > 3 * abs(fixed.focal_length_px - f)
