"""A colour camera's pipeline (calib/synth/camera.py): OpenCV's Bayer names, the
channels' sites, the lens and motion steps, the noise, the chain's seeding."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.calib.synth.camera import (
    BAYER_ORDERS,
    DEMOSAICS,
    CameraPipeline,
    RollingShutter,
    bayer_code,
    camera_from_render,
    camera_image,
    cfa_masks,
    lateral_ca,
    parse_camera,
    random_camera,
    rolling_shutter,
    vignetting_gain,
)
from focalgrid.calib.synth.degrade import Degradation, degrade, trial_rng

RGB = np.array([200, 100, 30])


def _mosaic(order: str, shape=(32, 32), rgb=RGB, dtype=np.uint8) -> np.ndarray:
    """A flat colour field as the sensor ``order`` samples it."""
    m = np.zeros(shape, dtype)
    for k, ch in enumerate(order):
        dy, dx = divmod(k, 2)
        m[dy::2, dx::2] = rgb["RGB".index(ch)]
    return m


@pytest.mark.parametrize("demosaic", DEMOSAICS)
@pytest.mark.parametrize("order", BAYER_ORDERS)
def test_bayer_codes_name_the_sensor_order(order, demosaic):
    # a flat colour comes back as itself only through the right code (the test
    # fails for OpenCV's sensor-named codes read literally: RGGB -> BG)
    bgr = cv2.cvtColor(_mosaic(order), bayer_code(order, demosaic))
    assert tuple(bgr[16, 16][::-1]) == tuple(RGB)
    wrong = {"RGGB": "BGGR", "BGGR": "RGGB", "GRBG": "GBRG", "GBRG": "GRBG"}[order]
    other = cv2.cvtColor(_mosaic(order), bayer_code(wrong, demosaic))
    assert tuple(other[16, 16][::-1]) != tuple(RGB)


def test_sixteen_bit_except_vng():
    m = _mosaic("RGGB", dtype=np.uint16, rgb=RGB * 256)
    for demosaic in ("bilinear", "ea"):
        out = cv2.cvtColor(m, bayer_code("RGGB", demosaic))
        assert tuple(out[16, 16][::-1] // 256) == tuple(RGB)
    with pytest.raises(cv2.error):
        cv2.cvtColor(m, bayer_code("RGGB", "vng"))


def test_unknown_names():
    with pytest.raises(InputError):
        bayer_code("RGBG")
    with pytest.raises(InputError):
        bayer_code("RGGB", "ahd")
    with pytest.raises(InputError):
        CameraPipeline(bayer="rggb")


@pytest.mark.parametrize("order", BAYER_ORDERS)
def test_channel_sites(order):
    m = cfa_masks((6, 8), order)
    assert np.all(m.sum(axis=0) == 1)  # one filter per pixel
    assert m[1].mean() == 0.5 and m[0].mean() == m[2].mean() == 0.25
    assert m["RGB".index(order[0]), 0, 0] and m["RGB".index(order[3]), 1, 1]
    # every demosaic keeps the raw samples at their own sites (inside a 1 px border)
    raw = np.random.default_rng(3).integers(0, 255, (32, 32)).astype(np.uint8)
    m = cfa_masks(raw.shape, order)
    for demosaic in DEMOSAICS:
        bgr = cv2.cvtColor(raw, bayer_code(order, demosaic))
        for c in range(3):
            own = m[c][2:-2, 2:-2]
            plane = bgr[..., 2 - c][2:-2, 2:-2]
            assert np.array_equal(plane[own], raw[2:-2, 2:-2][own]), (demosaic, c)


def test_lateral_ca_magnifies_red_and_blue_about_the_principal_point():
    h, w = 200, 300
    pp = (149.5, 99.5)
    img = np.zeros((h, w, 3), np.float32)
    cv2.circle(img, (240, 160), 4, (1.0, 1.0, 1.0), -1, lineType=cv2.LINE_AA)
    out = lateral_ca(img, 0.01, -0.02, pp)
    assert np.array_equal(out[..., 1], img[..., 1])  # green is never resampled

    def centroid(p):
        y, x = np.mgrid[0:h, 0:w]
        return np.array([(p * x).sum(), (p * y).sum()]) / p.sum()

    c0 = centroid(img[..., 1])
    for k, a in ((0, 0.01), (2, -0.02)):
        expect = np.asarray(pp) + (1 + a) * (c0 - pp)
        # (bilinear resampling of a 4 px disc: exact to a few hundredths)
        assert np.allclose(centroid(out[..., k]), expect, atol=0.03)


def test_vignetting():
    pp = (49.5, 29.5)
    g = vignetting_gain((60, 100), pp, model="cos4", f_px=100.0)
    r2 = 49.5**2 + 29.5**2
    assert g[0, 0] == pytest.approx(1 / (1 + r2 / 1e4) ** 2, rel=1e-5)
    assert g.max() <= 1 and g[29, 49] == pytest.approx(1, abs=1e-3)
    p = vignetting_gain((60, 100), pp, model="poly", poly=(-0.3, 0.0))
    assert p[0, 0] == pytest.approx(0.7, abs=1e-6) and p[29, 49] > 0.999
    with pytest.raises(InputError):
        vignetting_gain((60, 100), pp, model="cos4")


def test_rolling_shutter():
    img = np.random.default_rng(0).random((64, 80)).astype(np.float32)
    pp, f = (39.5, 31.5), 100.0
    assert np.array_equal(rolling_shutter(img, RollingShutter(0.03), f, pp), img)
    # a pan (about y) during the readout shifts each row by f * omega * t(y)
    rs = RollingShutter(0.03, (0.0, 0.5, 0.0))
    out = rolling_shutter(np.tile(np.arange(80, dtype=np.float32), (64, 1)), rs, f, pp)
    t_top = -0.5 * 0.03
    # the top row sees the camera turned by omega t: x samples move by f tan(w t)
    shift = out[0, 40] - 40
    assert shift == pytest.approx(f * math.tan(0.5 * t_top), abs=0.05)
    assert out[32, 40] == pytest.approx(40, abs=0.05)


def test_noise_is_poisson_gaussian():
    p = CameraPipeline(full_well_e=1000.0, read_noise_e=5.0, gamma=None, out_bits=16)
    flat = np.full((200, 200, 3), 0.5, np.float32)
    out = camera_image(flat, p, np.random.default_rng(0), pp=(99.5, 99.5))
    v = out[..., 1].astype(float) / 65535
    # electrons: 500 +- sqrt(500 + 25); in signal units / 1000
    assert v.mean() == pytest.approx(0.5, abs=0.002)
    assert v.std() == pytest.approx(math.sqrt(500 + 25) / 1000, rel=0.03)


def test_one_seed_one_image():
    p = CameraPipeline(bayer="GBRG", demosaic="vng", full_well_e=5000.0, read_noise_e=2)
    rgb = np.random.default_rng(1).random((64, 64, 3)).astype(np.float32)
    a = camera_image(rgb, p, np.random.default_rng(7), pp=(31.5, 31.5))
    b = camera_image(rgb, p, np.random.default_rng(7), pp=(31.5, 31.5))
    c = camera_image(rgb, p, np.random.default_rng(8), pp=(31.5, 31.5))
    assert a.dtype == np.uint8 and a.shape == (64, 64, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    ideal = camera_image(
        np.full((8, 8, 3), 0.2, np.float32), CameraPipeline(), None, pp=(3.5, 3.5)
    )
    srgb = round(255 * (1.055 * 0.2 ** (1 / 2.4) - 0.055))
    assert np.all(ideal == srgb)  # no noise needs no generator


def test_white_balance_makes_the_backlight_neutral():
    p = CameraPipeline(backlight_rgb=(1.0, 0.9, 0.7), bayer="RGGB", gamma=None)
    grey = np.full((32, 32), 0.5, np.float32)
    out = camera_from_render(grey, p, None, pp=(15.5, 15.5), linear=True)
    assert np.all(np.abs(out[8:-8, 8:-8].astype(int) - 115) <= 1)


def test_sharpening_on_luma_keeps_chroma():
    rgb = np.zeros((40, 40, 3), np.float32)
    rgb[:, 20:] = (0.8, 0.5, 0.2)
    p = CameraPipeline(sharpen_sigma=1.0, sharpen_amount=1.0, sharpen_on="luma")
    out = camera_image(rgb, p, None, pp=(19.5, 19.5), f_px=50.0).astype(int)
    q = CameraPipeline(sharpen_sigma=1.0, sharpen_amount=1.0)
    rgb_sharp = camera_image(rgb, q, None, pp=(19.5, 19.5)).astype(int)
    # both overshoot at the edge; on luma every channel moves by the same amount
    d = out[20, 21] - camera_image(rgb, CameraPipeline(), None, pp=(19.5, 19.5))[20, 21]
    assert np.ptp(d) <= 1 and d[0] > 0
    assert rgb_sharp[20, 21, 2] > out[20, 21, 2]  # red boosted in proportion


def test_jpeg_and_its_sampling():
    rgb = np.random.default_rng(2).random((64, 64, 3)).astype(np.float32)
    a = camera_image(rgb, CameraPipeline(jpeg_quality=90), None, pp=(31.5, 31.5))
    b = camera_image(
        rgb, CameraPipeline(jpeg_quality=90, jpeg_sampling="444"), None, pp=(31.5, 31.5)
    )
    ref = camera_image(rgb, CameraPipeline(), None, pp=(31.5, 31.5)).astype(int)
    assert np.abs(b.astype(int) - ref).mean() < np.abs(a.astype(int) - ref).mean()
    with pytest.raises(InputError):
        CameraPipeline(jpeg_quality=90, out_bits=16)


def test_parse_camera():
    d = parse_camera("default")
    assert d.bayer == "RGGB" and d.ca_red == 0.0015 and d.jpeg_quality is None
    p = parse_camera("phone,demosaic=vng,backlight_rgb=1:0.9:0.8,jpeg_quality=85")
    assert p.demosaic == "vng" and p.backlight_rgb == (1.0, 0.9, 0.8)
    assert p.jpeg_quality == 85 and p.sharpens
    assert parse_camera("bayer=none").bayer is None  # overrides on "default"
    assert parse_camera("ideal") == CameraPipeline()
    for bad in ("nope", "default,zoom=2", "default,ca_red=x", "default,bayer"):
        with pytest.raises(InputError):
            parse_camera(bad)
    assert CameraPipeline.from_dict(p.to_dict()) == p


def test_random_cameras_stay_in_their_ranges():
    rng = np.random.default_rng(5)
    cams = [random_camera(rng) for _ in range(40)]
    assert {c.bayer for c in cams} == set(BAYER_ORDERS)
    assert {c.demosaic for c in cams} == set(DEMOSAICS)
    for c in cams:
        assert 0.0005 <= abs(c.ca_red) <= 0.002 and 0.0005 <= abs(c.ca_blue) <= 0.002
        assert 1000 <= c.full_well_e <= 50000
        assert c.ccm is None and c.rolling is None
    assert random_camera(rng, demosaic="ea").demosaic == "ea"


def test_degrade_with_a_camera():
    img = np.full((64, 96), 128, np.uint8)
    d = Degradation(camera=CameraPipeline(bayer="RGGB", full_well_e=2000.0))
    out = degrade(img, d, trial_rng(1, "x"), focal_px=100.0)
    assert out.shape == (64, 96, 3) and out.dtype == np.uint8
    assert "camera" not in Degradation(noise_frac=0.01).to_dict()  # cache keys kept
    assert d.to_dict()["camera"]["bayer"] == "RGGB"
    assert "RGGB/bilinear" in d.label()
    with pytest.raises(InputError):
        Degradation(noise_frac=0.01, camera=CameraPipeline())


def test_jpeg_bytes_is_the_file_camera_image_decodes():
    from focalgrid.calib.synth import jpeg_bytes

    rgb = np.random.default_rng(3).random((48, 64, 3)).astype(np.float32)
    p = CameraPipeline(jpeg_quality=88)
    decoded = camera_image(rgb, p, None, pp=(31.5, 23.5))
    raw = camera_image(rgb, CameraPipeline(), None, pp=(31.5, 23.5))
    buf = np.frombuffer(jpeg_bytes(raw, p), np.uint8)
    assert np.array_equal(cv2.imdecode(buf, cv2.IMREAD_COLOR), decoded)
    with pytest.raises(InputError):
        jpeg_bytes(raw, CameraPipeline())
