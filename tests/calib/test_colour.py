"""Colour photos through calibrate() (calib/colour.py, docs/colour.md): luma's
lateral-CA bias, green unbiased, green from its own sites, --channel, f per
channel, and grey images exactly as before.

The Monte Carlo tests pair each seed's photo with lateral CA against the same
seed's photo without it (the same noise draws), so the render's own
deterministic error cancels; the tolerance is :func:`mcstats.mean_bound` of the
paired differences' spread over the trial count (false-alarm rate 1e-3), plus a
stated model allowance where the quantity is a first-order prediction.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest
from mcstats import mean_bound

from focalgrid.calib import CalibrationOptions, ImageOptions, calibrate
from focalgrid.calib.core import to_grey
from focalgrid.calib.synth import BAYER_ORDERS, CameraPipeline, camera_image

A_R, A_B = 0.0015, 0.0010  # red and blue 0.15 % and 0.10 % larger than green
TRIALS = 10


@functools.cache
def _design():
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern

    cam = blender_intrinsics(35.0, 36.0, 640, 360).camera()
    return design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))


@functools.cache
def _radiance(ca: bool):
    from focalgrid.calib.synth import design_radiance

    a = (A_R, A_B) if ca else (0.0, 0.0)
    return design_radiance(_design(), ca_red=a[0], ca_blue=a[1], roll_deg=1.0)


def _photo(ca: bool, seed: int, **kw) -> np.ndarray:
    cam = _design().camera
    p = CameraPipeline(full_well_e=20000.0, read_noise_e=3.0, **kw)
    return camera_image(
        _radiance(ca),
        p,
        np.random.default_rng(seed),
        pp=cam.principal_point_px,
        f_px=cam.focal_length_px,
    )


def _options(**image) -> CalibrationOptions:
    d = _design()
    return CalibrationOptions(
        angle_deg=d.alpha_deg,
        principal_point=d.camera.principal_point_px,
        image=ImageOptions(**image),
    )


def _rel(img, **image) -> float:
    f = _design().camera.focal_length_px
    return (calibrate(img, _options(**image)).focal_length_px - f) / f


def _paired(mosaic: dict | None, **image) -> np.ndarray:
    """Per seed: the relative error with CA less the one without (same noise)."""
    out = []
    for s in range(TRIALS):
        kw = {} if mosaic is None else {"bayer": BAYER_ORDERS[s % 4], **mosaic}
        out.append(
            _rel(_photo(True, s, **kw), **image) - _rel(_photo(False, s, **kw), **image)
        )
    return np.array(out)


def _within(d: np.ndarray, expected: float, allowance: float = 0.0) -> bool:
    bound = mean_bound(len(d), float(d.std(ddof=1))) + allowance
    return abs(float(d.mean()) - expected) <= bound


def test_luma_is_biased_by_the_luma_weights_and_green_is_not():
    luma = _paired(None, channel="luma")
    predicted = 0.299 * A_R + 0.114 * A_B
    # the luma formula is first order (white balance, the sRGB curve): 3 % of it
    assert _within(luma, predicted, 0.03 * predicted), (luma.mean(), predicted)
    assert not _within(luma, 0.0)  # the bias is there, far beyond the noise
    green = _paired(None)
    assert _within(green, 0.0), green.mean()


@pytest.mark.parametrize("demosaic", ["bilinear", "ea"])
def test_green_is_unbiased_through_bilinear_and_edge_aware(demosaic):
    d = _paired({"demosaic": demosaic})
    assert _within(d, 0.0), d.mean()


def test_vng_contaminates_green_and_its_own_sites_clean_it():
    raw = _paired({"demosaic": "vng"}, green_sites=False)
    fixed = _paired({"demosaic": "vng"})
    assert not _within(raw, 0.0) and raw.mean() > 0  # VNG mixes R and B into G
    assert _within(fixed, 0.0), fixed.mean()


def test_equal_channels_are_the_grey_path_bit_for_bit():
    bgr = _photo(True, 3)
    eq = cv2.cvtColor(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    a = calibrate(eq, _options())
    b = calibrate(to_grey(eq), _options())  # today's luma of the same array
    assert a.to_dict() == b.to_dict() and a.colour is None
    assert "focal_length_px_by_channel" not in a.to_dict()
    # luma asked for on a colour photo: today's f, with the colour report
    c = calibrate(bgr, _options(channel="luma"))
    assert c.focal_length_px == calibrate(to_grey(bgr), _options()).focal_length_px
    assert c.colour.channel == "luma"


def test_channels_and_f_per_channel():
    cam = _design().camera
    f = cam.focal_length_px
    bgr = _photo(True, 4, bayer="GRBG", demosaic="ea")
    g = calibrate(bgr, _options())
    d = g.to_dict()
    assert d["channel"] == "g" and d["focal_length_px"] == g.focal_length_px
    by, sd = d["focal_length_px_by_channel"], d["std_px_by_channel"]
    assert by["g"] == g.focal_length_px and sd["g"] == g.std_px
    for c, a in (("r", A_R), ("b", A_B)):
        assert abs(by[c] - f * (1 + a)) <= 4 * sd[c], (c, by[c], f * (1 + a))
        ca = d["lateral_ca"][c]
        assert abs(ca["scale"] - a) <= 0.05 * a + 4 * ca["std"], (c, ca)
        assert ca["corner_px"] == pytest.approx(ca["scale"] * g.colour.corner_px)
    assert d["colour"]["green_sites"]["orders"] == ["GRBG", "GBRG"]
    # --channel r: red fitted fully, its truth f (1 + a_r)
    r = calibrate(bgr, _options(channel="r"))
    assert r.colour.channel == "r"
    assert abs(r.focal_length_px - f * (1 + A_R)) <= 4 * r.std_px
    gb = r.colour.focal_length_px_by_channel["g"]
    assert abs(gb - f) <= 4 * r.colour.std_px_by_channel["g"]
    assert (
        abs(r.colour.lateral_ca["r"].scale - A_R)
        <= 0.05 * A_R + 4 * r.colour.lateral_ca["r"].std
    )


def test_the_shared_real_photos_are_grey_and_take_the_grey_path():
    """OpenCV's sample photos (../shared/data/opencv-left) are one-plane JPEGs:
    the colour path leaves them, and their three-plane copies, to the grey path."""
    from pathlib import Path

    from focalgrid.calib.core import read_image
    from focalgrid.calib.grid import colour_view

    photos = sorted(
        (Path(__file__).resolve().parents[2].parent / "shared/data/opencv-left").glob(
            "left*.jpg"
        )
    )
    if not photos:
        pytest.skip("the shared photos are not here")
    for p in photos:
        img = read_image(p)
        assert img.ndim == 2
        grey, colour = colour_view(p)
        assert colour is None and np.array_equal(grey, to_grey(img))
        bgr = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        assert colour_view(bgr)[1] is None
