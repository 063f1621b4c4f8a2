"""The flat field (ImageOptions.flat_field, calib/grid/flatfield.py): cos^4
vignetting on a colour photo no longer biases green's f; grey images are not
touched.

Seeded Monte Carlo, paired: each seed's photo with cos^4 vignetting and the same
seed's without (the same scene and noise draws), so the difference of their
relative errors is vignetting's effect alone; its mean is checked against 0 with
the tolerance from the trial count and the differences' own spread
(tests/mcstats.py, false alarms 1 in 1000, both sides), plus a stated model
allowance (:data:`RESIDUAL`).
"""

from __future__ import annotations

import functools

import numpy as np
from mcstats import mean_bound

from focalgrid.calib import CalibrationOptions, ImageOptions, calibrate
from focalgrid.calib.grid import backlight, flat_field
from focalgrid.calib.synth import CameraPipeline, camera_image

TRIALS = 8
LENS_MM = 18.0  # the widest design: the largest fall-off across the pattern


@functools.cache
def _design():
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern

    cam = blender_intrinsics(LENS_MM, 36.0, 640, 360).camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=LENS_MM, sensor_width_mm=36.0)
    )


@functools.cache
def _radiance():
    from focalgrid.calib.synth import design_radiance

    return design_radiance(_design(), ca_red=0.0015, ca_blue=0.0010, roll_deg=1.0)


def _photo(seed: int, **kw) -> np.ndarray:
    cam = _design().camera
    p = CameraPipeline(full_well_e=20000.0, read_noise_e=3.0, **kw)
    return camera_image(
        _radiance(),
        p,
        np.random.default_rng(seed),
        pp=cam.principal_point_px,
        f_px=cam.focal_length_px,
    )


def _rel(img, **image) -> float:
    d = _design()
    o = CalibrationOptions(
        angle_deg=d.alpha_deg,
        principal_point=d.camera.principal_point_px,
        image=ImageOptions(**image),
    )
    f = d.camera.focal_length_px
    return (calibrate(img, o).focal_length_px - f) / f


@functools.cache
def _paired(flat: bool) -> np.ndarray:
    """Per seed: the relative error under cos^4 vignetting less the one without,
    with the clipped ridge weights (a JPEG's: the weights whose ramp the flat
    field was made for; a lossless photo's signed weights have none)."""
    kw = {"flat_field": flat, "ridge_weights": "clipped"}
    return np.array(
        [
            _rel(_photo(s, vignetting="cos4"), **kw) - _rel(_photo(s), **kw)
            for s in range(TRIALS)
        ]
    )


def _within_zero(d: np.ndarray, allowance: float = 0.0) -> bool:
    return abs(float(d.mean())) <= mean_bound(len(d), float(d.std(ddof=1))) + allowance


#: The model allowance: the illumination is a degree-4 surface in x and y (in
#: log), which cannot follow cos^4 exactly at the 18 mm design's corners
#: (field angle 49°, cos^4 = 0.19); measured here -3 % of the uncorrected bias
#: (-1.5e-5 of f against +45e-5). The test claims at least 95 % of it removed.
RESIDUAL = 0.05


def test_cos4_vignetting_leaves_green_unbiased_with_the_flat_field():
    d = _paired(True)
    before = abs(float(_paired(False).mean()))
    assert _within_zero(d, RESIDUAL * before), (d.mean(), d.std(ddof=1), before)


def test_without_the_flat_field_the_same_trials_see_the_bias():
    # the check above can fail: the same trial count resolves the bias the flat
    # field removes (a magnification, f high)
    d = _paired(False)
    assert d.mean() > 0 and not _within_zero(d), (d.mean(), d.std(ddof=1))


def test_grey_images_do_not_take_the_flat_field():
    grey = np.ascontiguousarray(_photo(0, vignetting="cos4")[..., 1])
    d = _design()

    def cal(flat):
        return calibrate(
            grey,
            CalibrationOptions(
                angle_deg=d.alpha_deg,
                principal_point=d.camera.principal_point_px,
                image=ImageOptions(flat_field=flat),
            ),
        )

    a, b = cal(True), cal(False)
    assert a.focal_length_px == b.focal_length_px and a.std_px == b.std_px
    assert a.colour is None


def test_backlight_recovers_a_smooth_fall_off_under_the_strokes():
    # the photo without vignetting in linear light, times a known radial
    # fall-off: B follows the fall-off on the plate to within 3 % (its shape, up
    # to the one scale), and the flat-fielded plane is the unvignetted one
    from focalgrid.calib.core import srgb_to_linear

    clean = srgb_to_linear(_photo(1)[..., 1])
    H, W = clean.shape
    y, x = np.mgrid[0:H, 0:W]
    r2 = ((x - W / 2) ** 2 + (y - H / 2) ** 2) / (W / 2) ** 2
    v = (1.0 - 0.3 * r2).astype(np.float32)
    ratio = backlight(clean * v) / v
    inner = (r2 < 0.6) & (y > H // 8)  # (the top rows: the dark surround)
    lo, hi = np.percentile(ratio[inner], [1, 99])
    assert (hi - lo) / np.median(ratio[inner]) < 0.03, (lo, hi)
    # and without a fall-off B is flat
    flat_b = backlight(clean)
    lo, hi = np.percentile(flat_b[inner], [1, 99])
    assert hi - lo < 0.03, (lo, hi)
    out = flat_field(clean * v, srgb=False)
    assert out.shape == clean.shape and out.dtype == np.float32
    rel = out[inner] / np.maximum(clean[inner], 1e-3)
    plate = clean[inner] > 0.5
    assert np.ptp(np.percentile(rel[plate], [1, 99])) < 0.05
