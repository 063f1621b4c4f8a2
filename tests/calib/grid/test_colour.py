"""A colour photo's planes (calib/grid/colour.py): the demosaic's green sites,
green from its own sites, the other planes' offsets from the lines."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from focalgrid.calib.grid.colour import (
    channel_offsets,
    colour_view,
    fit_magnification,
    green_phase,
    regreen,
)
from focalgrid.calib.synth import BAYER_ORDERS, DEMOSAICS, CameraPipeline, camera_image


@functools.cache
def _design():
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern

    cam = blender_intrinsics(35.0, 36.0, 640, 360).camera()
    return design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))


@functools.cache
def _radiance(ca_red=0.0, ca_blue=0.0):
    from focalgrid.calib.synth import design_radiance

    return design_radiance(_design(), ca_red=ca_red, ca_blue=ca_blue, roll_deg=1.0)


def _photo(seed=0, ca=(0.0, 0.0), **kw):
    d = _design()
    p = CameraPipeline(full_well_e=20000.0, read_noise_e=3.0, **kw)
    return camera_image(
        _radiance(*ca),
        p,
        np.random.default_rng(seed),
        pp=d.camera.principal_point_px,
        f_px=d.camera.focal_length_px,
    )


@pytest.mark.parametrize("demosaic", DEMOSAICS)
def test_green_phase_is_found_on_lossless_images(demosaic):
    for k, order in enumerate(BAYER_ORDERS):
        for extra in (
            {},
            {"out_bits": 16},
            {"sharpen_sigma": 1.0, "sharpen_amount": 0.7},
        ):
            bgr = _photo(k, (0.0015, 0.001), bayer=order, demosaic=demosaic, **extra)
            ph = green_phase(*cv2.split(bgr))
            assert ph.phase == (0 if order[0] == "G" else 1), (order, extra, ph)
            assert ph.ratio >= 1.5


def test_green_phase_abstains_without_a_mosaic_and_is_never_wrong_on_jpeg():
    ph = green_phase(*cv2.split(_photo(1, (0.0015, 0.001))))
    assert ph.phase is None and ph.ratio < 1.2
    wrong = 0
    for k, order in enumerate(BAYER_ORDERS):
        for demosaic in DEMOSAICS:
            bgr = _photo(
                k, (0.0015, 0.001), bayer=order, demosaic=demosaic, jpeg_quality=90
            )
            ph = green_phase(*cv2.split(bgr))
            wrong += ph.phase is not None and ph.phase != (0 if order[0] == "G" else 1)
    assert wrong == 0


def test_regreen_keeps_the_own_sites_and_interpolates_the_rest():
    g = np.random.default_rng(0).random((16, 20)).astype(np.float32)
    for phase in (0, 1):
        out = regreen(g, phase)
        y, x = np.mgrid[0:16, 0:20]
        own = (x + y) % 2 == phase
        assert np.array_equal(out[own], g[own])
        i, j = 5, 6 + (phase == (5 + 6) % 2)
        assert out[i, j] == pytest.approx(
            (g[i - 1, j] + g[i + 1, j] + g[i, j - 1] + g[i, j + 1]) / 4, rel=1e-6
        )
    # bilinear demosaic's green is already that interpolation
    raw = np.random.default_rng(1).integers(0, 255, (32, 32)).astype(np.uint8)
    from focalgrid.calib.synth import bayer_code

    g2 = cv2.cvtColor(raw, bayer_code("RGGB", "bilinear"))[..., 1].astype(np.float32)
    assert np.allclose(regreen(g2, 1)[2:-2, 2:-2], g2[2:-2, 2:-2], atol=0.51)


def test_offsets_recover_the_magnification():
    from focalgrid.calib import CalibrationOptions, calibrate

    d = _design()
    a_r, a_b = 0.0015, -0.0012
    bgr = _photo(2, (a_r, a_b))  # no mosaic: the planes are exact renders
    grey, colour = colour_view(bgr)
    assert colour.channel == "g" and not colour.regreened
    cal = calibrate(
        grey,
        CalibrationOptions(
            angle_deg=d.alpha_deg, principal_point=d.camera.principal_point_px
        ),
    )
    assert cal.colour is None  # a grey array: the grey path
    # green's lines, fitted again to have their ridge points
    from focalgrid.calib.grid import detect_grid_lines

    det = detect_grid_lines(grey)
    lines = [ln for fam in det.families for ln in fam]
    off = channel_offsets(
        grey,
        [colour.plane("r"), colour.plane("b"), grey],
        lines,
        d.camera.principal_point_px,
    )
    mags = [
        fit_magnification(off.offsets[k], off.rho, off.normal, off.counts)
        for k in range(3)
    ]
    assert mags[2].scale == 0 and mags[2].std == 0  # green against itself
    for m, a in zip(mags[:2], (a_r, a_b), strict=False):
        # within 3 % of a and 4 of its own standard errors
        assert abs(m.scale - a) <= 0.03 * abs(a) + 4 * m.std, (m, a)
        assert m.std < 0.05 * abs(a) and m.n_lines >= 10


def test_grey_and_near_grey_images_take_the_grey_path():
    from focalgrid.calib.core import to_grey

    bgr = _photo(3)
    g8 = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    eq = cv2.cvtColor(g8, cv2.COLOR_GRAY2BGR)
    for img in (g8, eq):
        grey, colour = colour_view(img)
        assert colour is None and np.array_equal(grey, to_grey(img))
    near = eq.astype(np.int16)
    near[..., 0] += 2
    near[..., 2] -= 2
    near = np.clip(near, 0, 255).astype(np.uint8)
    grey, colour = colour_view(near)
    assert colour is None and np.array_equal(grey, to_grey(near))
    near[100, 100, 2] = min(255, int(near[100, 100, 1]) + 3)  # one pixel: colour
    assert colour_view(near)[1] is not None
    grey, colour = colour_view(eq, "g")  # asked for: green of an equal image
    assert colour.channel == "g" and np.array_equal(grey, to_grey(eq[..., 1]))
    assert colour_view(g8, "r")[1] is None  # one plane: every channel is the image


def test_both_regreens_are_regreen_of_either_quincunx_bit_for_bit():
    """The larger-CA rule's two greens, made with one mean and one copy
    (colour._both_regreens), are regreen(g, 0) and regreen(g, 1) exactly."""
    from focalgrid.calib.colour import _both_regreens

    for shape in ((16, 20), (17, 23)):
        g = np.random.default_rng(2).random(shape).astype(np.float32)
        make0, make1 = _both_regreens(g)  # made in this order, as measured
        g0 = make0()
        g1 = make1()
        assert np.array_equal(g0.view(np.uint32), regreen(g, 0).view(np.uint32))
        assert np.array_equal(g1.view(np.uint32), regreen(g, 1).view(np.uint32))
