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


def _jpeg_file(tmp_path, q: int, sampling: str = "420"):
    """A photo with lateral CA written as a JPEG file by the camera, and its array."""
    from focalgrid.calib.synth import jpeg_bytes

    p = CameraPipeline(jpeg_quality=q, jpeg_sampling=sampling)
    img = _photo(True, 5)
    path = tmp_path / f"photo{q}_{sampling}.jpg"
    path.write_bytes(jpeg_bytes(img, p))
    return path


def test_a_subsampled_jpeg_file_carries_the_chroma_allowance(tmp_path):
    from focalgrid.calib.colour import CHROMA_LEAK_FLOOR, CHROMA_LEAK_PER_SCALE

    path = _jpeg_file(tmp_path, 85)
    from_file = calibrate(str(path), _options())
    from_array = calibrate(cv2.imread(str(path), cv2.IMREAD_COLOR), _options())
    rep = from_file.colour
    assert rep.jpeg["subsampling"] == "4:2:0"
    scale = rep.jpeg["chroma_quantisation_scale"]
    assert scale == pytest.approx(0.3, abs=0.01)  # IJG quality 85: 200 - 2q %
    ca = sum(abs(m.scale) for m in rep.lateral_ca.values())
    # the CA is seen (through 4:2:0 chroma at 640x360 it reads low: ~0.17 % of
    # the 0.25 % rendered)
    assert 0.5 * (A_R + A_B) < ca < 1.2 * (A_R + A_B)
    expected = (CHROMA_LEAK_FLOOR + CHROMA_LEAK_PER_SCALE * scale) * ca
    assert rep.chroma_std == pytest.approx(expected, rel=1e-9)
    # the same pixels: the same f, σ widened by the allowance in quadrature
    assert from_file.focal_length_px == from_array.focal_length_px
    assert from_array.colour.chroma_std == 0.0
    f = from_file.focal_length_px
    assert from_file.std_px == pytest.approx(
        np.hypot(from_array.std_px, f * expected), rel=1e-6
    )
    lo, hi = from_file.ci_px
    assert hi - lo > from_array.ci_px[1] - from_array.ci_px[0]


def test_no_allowance_for_full_chroma_or_luma(tmp_path):
    full = calibrate(str(_jpeg_file(tmp_path, 95, "444")), _options())
    assert full.colour.jpeg["subsampling"] == "4:4:4"
    assert full.colour.chroma_std == 0.0
    luma = calibrate(str(_jpeg_file(tmp_path, 85)), _options(channel="luma"))
    assert luma.colour.chroma_std == 0.0


def test_ridge_weights_follow_the_photos_history(tmp_path):
    # a lossless colour photo: signed weights; the same scene as a JPEG file, or
    # its pixels as an array: clipped; auto on a lossless photo is "signed" itself
    lossless = _photo(True, 6)
    auto = calibrate(lossless, _options())
    assert auto.colour.ridge_weights == "signed"
    signed = calibrate(lossless, _options(ridge_weights="signed"))
    assert auto.focal_length_px == signed.focal_length_px
    clipped = calibrate(lossless, _options(ridge_weights="clipped"))
    assert clipped.colour.ridge_weights == "clipped"
    assert clipped.focal_length_px != auto.focal_length_px
    path = _jpeg_file(tmp_path, 90)
    assert calibrate(str(path), _options()).colour.ridge_weights == "clipped"
    decoded = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert calibrate(decoded, _options()).colour.ridge_weights == "clipped"
    # luma: the grey path as always
    assert calibrate(lossless, _options(channel="luma")).colour.ridge_weights == (
        "clipped"
    )


def test_grey_images_keep_the_clipped_weights_bit_for_bit():
    grey = np.ascontiguousarray(_photo(True, 7)[..., 1])
    auto = calibrate(grey, _options())
    clipped = calibrate(grey, _options(ridge_weights="clipped"))
    assert auto.colour is None
    assert auto.focal_length_px == clipped.focal_length_px
    assert auto.std_px == clipped.std_px


def test_a_sharpened_vng_photo_carries_the_sites_allowance():
    # sharpened after a VNG demosaic: the raw green sites carry part of red's and
    # blue's magnification; the report measures the demosaic's green against the
    # rebuilt one and finds the mask, and the interval widens by their product
    kw = {"bayer": "RGGB", "demosaic": "vng", "sharpen_sigma": 1.2}
    sharp = calibrate(_photo(True, 8, sharpen_amount=0.6, **kw), _options())
    rep = sharp.colour
    assert rep.green_sites["used"] == "green from its own sites"
    assert 0.2 < rep.sharpening_amount < 1.5
    assert rep.sites_std > 0
    f = sharp.focal_length_px
    lines_only = np.sqrt(sharp.std_px**2 - (f * rep.sites_std) ** 2)
    assert sharp.std_px > 1.5 * lines_only
    # the truth inside the widened interval
    f0 = _design().camera.focal_length_px
    assert sharp.ci_px[0] <= f0 <= sharp.ci_px[1]


def test_no_sites_allowance_without_a_mask():
    kw = {"bayer": "RGGB", "demosaic": "bilinear"}
    plain = calibrate(_photo(True, 9, **kw), _options())
    assert plain.colour.green_sites["used"] == "green from its own sites"
    assert plain.colour.sites_std == 0.0 and plain.colour.sharpening_amount == 0.0


def test_the_larger_ca_rule_widens_sigma_when_its_choice_is_a_guess():
    from focalgrid.calib.colour import _larger_ca_rule
    from focalgrid.calib.grid import Magnification

    def m(scale, std=5e-6):
        return Magnification(scale, std, (0.0, 0.0), 20, 0.01)

    # red and blue on the same side: the green farther from them is clear
    clear = {"r": m(150e-5), "b": m(100e-5), "g0": m(-6e-5), "g1": m(12e-5)}
    corr, std, _, _ = _larger_ca_rule(dict(clear))
    assert corr == pytest.approx(-6e-5) and std == pytest.approx(5e-6)
    # red and blue of opposite signs, both candidates equally far: a guess
    guess = {"r": m(-88.85e-5), "b": m(33.24e-5), "g0": m(-6.42e-5), "g1": m(12.15e-5)}
    corr, std, _, _ = _larger_ca_rule(dict(guess))
    assert abs(corr) > 0
    assert std == pytest.approx(np.hypot(5e-6, (12.15e-5 + 6.42e-5) / 2))
