"""calib.lensrender: a wide supersampled pinhole image remapped through OpenCV's
k1, k2 is the image of the distorting lens: the wide frame covers what the
distorted frame sees, points land where the forward model puts them, and the
calibrator recovers f and k1 from the result (synthetic images, no Blender)."""

from __future__ import annotations

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, LensOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import InputError
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth.lensrender import LensModel, apply_lens, source_frame
from focalgrid.calib.synth.synthetic import render_design

W, H = 960, 540
F = 35.0 / 36.0 * W
PP = (0.5 * (W - 1) + 12.0, 0.5 * (H - 1) - 7.0)  # off-centre, as a lens shift


@pytest.mark.parametrize(("k1", "k2"), [(-0.2, 0.05), (0.1, -0.02), (0.0, 0.0)])
def test_source_frame_covers_what_the_lens_sees(k1, k2):
    lens = LensModel(k1, k2, supersample=2)
    src = source_frame((W, H), F, PP, lens)
    assert src.focal_length_px == pytest.approx(2 * F)
    assert src.principal_point_px == ((src.width_px - 1) / 2, (src.height_px - 1) / 2)
    t = np.linspace(0.0, 1.0, 501)[:, None]
    x0, x1, y0, y1 = -0.5, W - 0.5, -0.5, H - 0.5
    border = np.concatenate(
        [np.hstack([x0 + t * (x1 - x0), np.full_like(t, y)]) for y in (y0, y1)]
        + [np.hstack([np.full_like(t, x), y0 + t * (y1 - y0)]) for x in (x0, x1)]
    )
    ideal = lens.distortion(F).undistort_points(border, None, PP)
    in_src = np.asarray(src.principal_point_px) + 2 * (ideal - PP)
    assert np.all(in_src >= 0)
    assert np.all(in_src <= [src.width_px - 1, src.height_px - 1])
    # Tight: the margin is a few pixels, not a guess (the border decides).
    need = 2 * np.abs(in_src - src.principal_point_px).max(axis=0)
    assert np.all([src.width_px, src.height_px] - need < 12)
    pinhole = source_frame((W, H), F, PP, LensModel(0.0, 0.0, supersample=2))
    # barrel sees more than the pinhole frame, pincushion less
    assert np.sign(src.width_px - pinhole.width_px) == -np.sign(k1)
    assert np.sign(src.height_px - pinhole.height_px) == -np.sign(k1)


def test_a_folding_lens_and_bad_settings_are_refused():
    with pytest.raises(InputError, match="fold"):
        source_frame((W, H), F, PP, LensModel(-0.9, 0.0))
    for bad in ({"k1": float("nan")}, {"k1": 2.0}, {"k1": 0.1, "supersample": 5}):
        with pytest.raises(InputError):
            LensModel(**bad)


def _blobs(src, points, sigma=1.5):
    """Gaussian dots (uint16, linear) at wide-render positions ``points``."""
    yy, xx = np.mgrid[0 : src.height_px, 0 : src.width_px].astype(float)
    img = np.zeros((src.height_px, src.width_px))
    for x, y in points:
        img += np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return np.round(60000 * img).astype(np.uint16)


@pytest.mark.parametrize("k1", [-0.2, 0.1])
def test_points_land_where_the_forward_model_puts_them(k1):
    lens = LensModel(k1, -k1 / 4, supersample=2)
    src = source_frame((W, H), F, PP, lens)
    rng = np.random.default_rng(3)
    ideal = np.column_stack([rng.uniform(40, W - 40, 12), rng.uniform(40, H - 40, 12)])
    where = lens.distortion(F).distort_points(ideal, None, PP)
    keep = np.all((where > 15) & (where < [W - 15, H - 15]), axis=1)
    cs = np.asarray(src.principal_point_px)
    wide = _blobs(src, cs + 2 * (ideal[keep] - PP))
    out = apply_lens(wide, (W, H), F, PP, lens, src, linear=False).astype(float)
    for x, y in where[keep]:
        x0, y0 = round(x), round(y)
        patch = out[y0 - 6 : y0 + 7, x0 - 6 : x0 + 7]
        gy, gx = np.mgrid[y0 - 6 : y0 + 7, x0 - 6 : x0 + 7]
        c = np.array([(gx * patch).sum(), (gy * patch).sum()]) / patch.sum()
        assert np.hypot(*(c - [x, y])) < 0.03  # ~1/30 px: the remap is exact
    # The wrong sign of k1 would put them elsewhere (the test can fail).
    assert np.abs(where[keep] - ideal[keep]).max() > 3


def test_linear_light_averaging_keeps_flat_grey_levels():
    lens = LensModel(-0.1, 0.0, supersample=2)
    src = source_frame((64, 48), 60.0, (31.5, 23.5), lens)
    wide = np.full((src.height_px, src.width_px, 3), 187, np.uint8)
    out = apply_lens(wide, (64, 48), 60.0, (31.5, 23.5), lens, src)
    assert out.shape == (48, 64, 3) and out.dtype == np.uint8
    assert np.all(out == 187)
    with pytest.raises(InputError, match="expected"):
        apply_lens(wide[1:], (64, 48), 60.0, (31.5, 23.5), lens, src)


@pytest.mark.slow
@pytest.mark.parametrize(("k1", "k2"), [(-0.2, 0.05), (-0.1, 0.02), (0.1, -0.02)])
def test_calibrator_recovers_f_and_k1_through_the_lens(k1, k2):
    """The optimal design, rendered exactly in the wide frame (supersampled 2x),
    through the lens: f within 0.05 % and inside its interval, k1 within 5 %."""
    cam = Camera(F, W, H, PP)
    design = design_pattern(DesignParams(camera=cam))
    lens = LensModel(k1, k2, supersample=2)
    src = source_frame((W, H), F, PP, lens)
    wide_cam = Camera(
        src.focal_length_px, src.width_px, src.height_px, src.principal_point_px
    )
    rng = np.random.default_rng(7)
    wide = render_design(
        design, camera=wide_cam, supersample=2, noise=0.01, rng=rng
    ).image
    img = apply_lens(wide, (W, H), F, PP, lens, src)
    cal = calibrate(
        img,
        CalibrationOptions(
            angle_deg=design.alpha_deg,
            principal_point=PP,
            lens=LensOptions(estimate="k1k2"),
        ),
    )
    lo, hi = cal.ci_px
    assert abs(cal.focal_length_px - F) / F < 5e-4
    assert lo <= F <= hi
    k = cal.distortion.with_reference_focal(F)
    assert k.k1 == pytest.approx(k1, rel=0.05)
