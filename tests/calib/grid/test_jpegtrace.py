"""A colour image's JPEG history from its pixels (calib/grid/jpegtrace.py): the
block grid of every JPEG quality a camera writes is found, cropped or not, and
no lossless image (noisy or noiseless, 8 or 16 bit) is taken for one; the
thresholds' margins on both sides are the module's (TRACE_THRESHOLD)."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from focalgrid.calib.grid import TRACE_THRESHOLD, jpeg_trace, was_jpeg
from focalgrid.calib.synth import CameraPipeline, camera_image


@functools.cache
def _radiance():
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern
    from focalgrid.calib.synth import design_radiance

    cam = blender_intrinsics(35.0, 36.0, 640, 360).camera()
    d = design_pattern(DesignParams(camera=cam, lens_mm=35.0, sensor_width_mm=36.0))
    return design_radiance(d, ca_red=0.0015, ca_blue=0.001, roll_deg=1.0), cam


def _photo(seed: int, **kw) -> np.ndarray:
    rgb, cam = _radiance()
    return camera_image(
        rgb,
        CameraPipeline(**kw),
        np.random.default_rng(seed),
        pp=cam.principal_point_px,
        f_px=cam.focal_length_px,
    )


def _planes(bgr):
    return tuple(np.ascontiguousarray(bgr[..., i]) for i in range(3))


@pytest.mark.parametrize("quality", [75, 85, 92, 97])
@pytest.mark.parametrize("crop", [(0, 0), (3, 5)])
def test_a_jpeg_is_found_cropped_or_not(quality, crop):
    bgr = _photo(quality, full_well_e=8000.0, read_noise_e=3.0, jpeg_quality=quality)
    planes = _planes(bgr[crop[0] :, crop[1] :])
    assert jpeg_trace(planes) > 2 * TRACE_THRESHOLD
    assert was_jpeg(planes)


def test_a_noiseless_jpeg_of_quality_99_is_found():
    assert was_jpeg(_planes(_photo(0, jpeg_quality=99)))


@pytest.mark.parametrize(
    "kw",
    [
        {"full_well_e": 1500.0, "read_noise_e": 4.0},
        {"full_well_e": 40000.0, "read_noise_e": 1.0},
        {"full_well_e": 40000.0, "read_noise_e": 1.0, "out_bits": 16},
        {"bayer": "RGGB", "demosaic": "vng", "full_well_e": 20000.0},
        {},  # noiseless: only the 8-bit rounding
        {"out_bits": 16},
    ],
)
def test_no_lossless_image_is_taken_for_a_jpeg(kw):
    trace = jpeg_trace(_planes(_photo(1, **kw)))
    assert trace < TRACE_THRESHOLD / 2
    assert not was_jpeg(_planes(_photo(1, **kw)))


def test_a_jpeg_saved_again_as_png_keeps_its_trace(tmp_path):
    bgr = _photo(2, full_well_e=8000.0, jpeg_quality=90)
    path = tmp_path / "again.png"
    cv2.imwrite(str(path), bgr)
    assert was_jpeg(_planes(cv2.imread(str(path), cv2.IMREAD_COLOR)))


def test_small_float_and_grey_inputs_give_no_trace():
    bgr = _photo(3, jpeg_quality=80)
    assert jpeg_trace(_planes(bgr[:100, :100])) == 0.0  # below the crop
    f = bgr.astype(np.float32) / 255
    assert jpeg_trace(_planes(f)) == 0.0
