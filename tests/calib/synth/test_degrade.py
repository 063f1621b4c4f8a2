"""The study's image degradations (calib/synth/degrade.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from focalgrid.calib.core.errors import InputError
from focalgrid.calib.synth.degrade import (
    Degradation,
    degrade,
    gradient_field,
    to_grey_float,
    trial_rng,
)


def _edge_image(h: int = 120, w: int = 160) -> np.ndarray:
    img = np.full((h, w), 200, np.uint8)
    img[:, w // 2 :] = 40
    return img


def test_clean_is_identity_and_grey_conversion():
    img = _edge_image()
    out = degrade(img, Degradation(), trial_rng(0, 1))
    assert out.dtype == np.uint8 and np.array_equal(out, img)
    bgr = np.dstack([img, img, img])
    assert np.allclose(to_grey_float(bgr), img)


def test_noise_std_and_seeding():
    img = np.full((200, 200), 128, np.uint8)
    d = Degradation(noise_frac=0.03)
    a = degrade(img, d, trial_rng(7, "noise", 3)).astype(float)
    b = degrade(img, d, trial_rng(7, "noise", 3)).astype(float)
    c = degrade(img, d, trial_rng(7, "noise", 4)).astype(float)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    # std of N(0, 7.65) rounded to integers: sqrt(7.65^2 + 1/12)
    expected = math.hypot(0.03 * 255, math.sqrt(1 / 12))
    assert a.std() == pytest.approx(expected, rel=0.03)
    assert a.mean() == pytest.approx(128, abs=0.1)


def test_blur_widens_the_edge_and_keeps_levels():
    img = _edge_image()
    out = degrade(img, Degradation(blur_px=2.0), trial_rng(0)).astype(float)
    row = out[60]
    assert row[5] == pytest.approx(200, abs=1) and row[-5] == pytest.approx(40, abs=1)
    # a Gaussian of sigma 2 turns a step into a ramp about 4 sigma wide
    ramp = np.count_nonzero((row > 50) & (row < 190))
    assert 5 <= ramp <= 12


def test_jpeg_changes_more_at_lower_quality():
    rng = np.random.default_rng(1)
    img = np.clip(_edge_image() + rng.normal(0, 10, (120, 160)), 0, 255).astype(
        np.uint8
    )
    err = {}
    for q in (95, 60):
        out = degrade(img, Degradation(jpeg_quality=q), trial_rng(0))
        err[q] = float(np.abs(out.astype(float) - img).mean())
    assert 0 < err[95] < err[60]


def test_gradient_field_and_random_direction():
    g = gradient_field((50, 80), 0.3, 0.0)
    assert g[:, 0] == pytest.approx(1.0) and g[:, -1] == pytest.approx(0.7)
    img = np.full((50, 80), 200, np.uint8)
    outs = [
        degrade(img, Degradation(gradient_frac=0.3), trial_rng(0, k)) for k in range(3)
    ]
    for out in outs:
        assert out.max() == pytest.approx(200, abs=1)
        assert out.min() == pytest.approx(140, abs=1)
    assert not np.array_equal(outs[0], outs[1])


def test_labels_and_validation():
    d = Degradation(noise_frac=0.01, blur_px=1.0, jpeg_quality=75)
    assert d.label() == "blur 1 px + noise 1 % + JPEG 75"
    assert Degradation().label() == "clean"
    for bad in (
        dict(noise_frac=-0.1),
        dict(blur_px=float("nan")),
        dict(jpeg_quality=0),
        dict(gradient_frac=1.0),
    ):
        with pytest.raises(InputError):
            Degradation(**bad)
