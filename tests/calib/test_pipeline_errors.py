"""Every user error gives one line on stderr and exit status 2, never a traceback;
random input never raises anything but the project's own error type."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.core.errors import (
    FocalgridError,
    InputError,
    NotObservableError,
    PatternNotFoundError,
)
from focalgrid.calib.pattern.design import DesignParams, design_pattern, pose_matrix
from focalgrid.calib.synth import synthetic as sy
from focalgrid.cli import main

W, H = 640, 480
CAM = Camera(700.0, W, H)


def _design():
    return design_pattern(DesignParams(camera=CAM, stroke_width_px=3.0))


def _write(tmp_path, img, name="img.png"):
    import cv2

    p = tmp_path / name
    cv2.imwrite(str(p), img)
    return str(p)


def _cli_error(capsys, argv, words):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0].lower(), lines[0]
    return lines[0]


def _strokes_image(families, *, beta_deg=None):
    d = _design()
    T = d.T_cam_plate if beta_deg is None else pose_matrix(math.radians(beta_deg), 500)
    polys = d.stroke_polygons()
    chosen = []
    for k, n in enumerate(families):
        chosen += polys[k][:: max(1, len(polys[k]) // max(n, 1))][:n]
    return sy.render_polygons(
        CAM,
        T,
        [(0.9, [d.plate.corners()])],
        analytic=[(0.05, chosen)],
        noise=0.01,
    )


def test_unreadable_missing_and_garbage_files(tmp_path, capsys):
    garbage = tmp_path / "x.png"
    garbage.write_bytes(b"\x89PNG not really" * 10)
    _cli_error(capsys, ["calibrate", str(garbage)], ["not an image"])
    _cli_error(capsys, ["calibrate", str(tmp_path / "none.png")], ["no such"])
    empty = tmp_path / "e.jpg"
    empty.write_bytes(b"")
    _cli_error(capsys, ["calibrate", str(empty)], ["empty"])
    tiny = _write(tmp_path, np.full((40, 300), 128, np.uint8), "tiny.png")
    _cli_error(capsys, ["calibrate", tiny], ["64"])


def test_no_pattern(tmp_path, capsys):
    flat = _write(tmp_path, np.full((H, W), 200, np.uint8))
    _cli_error(capsys, ["calibrate", flat], [])
    rng = np.random.default_rng(0)
    noise = _write(tmp_path, rng.integers(0, 255, (H, W), dtype=np.uint8), "n.png")
    _cli_error(capsys, ["calibrate", noise], [])
    with pytest.raises(PatternNotFoundError):
        calibrate(np.full((H, W), 200, np.uint8))


def test_only_one_family(tmp_path, capsys):
    img = _write(tmp_path, _strokes_image([15, 0]))
    msg = _cli_error(capsys, ["calibrate", img], ["family"])
    assert "one family" in msg or "second" in msg


def test_fewer_than_three_lines_in_a_family(tmp_path, capsys):
    img = _write(tmp_path, _strokes_image([12, 2]))
    _cli_error(capsys, ["calibrate", img], ["3"])


def test_fronto_parallel_pattern_is_not_observable(tmp_path, capsys):
    img = _write(tmp_path, _strokes_image([12, 12], beta_deg=0.0))
    msg = _cli_error(capsys, ["calibrate", img], ["not observable"])
    assert "parallel" in msg or "infinity" in msg
    with pytest.raises(NotObservableError):
        calibrate(_strokes_image([12, 12], beta_deg=0.0))


@pytest.mark.parametrize("angle", ["0", "180", "-10", "200", "nan"])
def test_angle_outside_range(tmp_path, capsys, angle):
    img = _write(tmp_path, _strokes_image([12, 12]))
    _cli_error(capsys, ["calibrate", img, f"--angle={angle}"], ["angle"])


def test_bad_parameters_raise_input_error():
    img = _strokes_image([12, 12])
    with pytest.raises(InputError):
        calibrate(img, CalibrationOptions(confidence=1.5))
    with pytest.raises(InputError):
        calibrate(img, CalibrationOptions(principal_point=(1.0, float("nan"))))
    with pytest.raises(InputError):
        calibrate(
            img, CalibrationOptions(detection=DetectionOptions(target="hexagons"))
        )
    with pytest.raises(InputError):
        calibrate(12345)


_dtypes = st.sampled_from(
    [np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_]
)


@settings(
    max_examples=40,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    h=st.integers(0, 300),
    w=st.integers(0, 300),
    channels=st.sampled_from([0, 1, 2, 3, 4, 5]),
    dtype=_dtypes,
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["noise", "flat", "lines", "nan"]),
)
def test_fuzz_arrays_only_raise_focalgrid_errors(h, w, channels, dtype, seed, kind):
    rng = np.random.default_rng(seed)
    shape = (h, w) if channels == 0 else (h, w, channels)
    if kind == "noise":
        arr = rng.uniform(0, 1, shape)
    elif kind == "flat":
        arr = np.full(shape, rng.uniform(0, 1))
    elif kind == "nan":
        arr = np.full(shape, np.nan)
    else:
        arr = np.ones(shape)
        for _ in range(rng.integers(1, 12)):
            if h and w:
                r = rng.integers(0, h)
                arr[r : r + 2] = 0.0
                c = rng.integers(0, w)
                arr[:, c : c + 2] = 0.0
    if dtype in (np.uint8, np.uint16, np.int32):
        arr = np.nan_to_num(arr * np.iinfo(dtype).max / 2).astype(dtype)
    else:
        arr = arr.astype(dtype)
    try:
        calibrate(arr)
    except FocalgridError:
        pass


@settings(max_examples=25, deadline=None, database=None, derandomize=True)
@given(
    data=st.binary(min_size=0, max_size=2000),
    suffix=st.sampled_from([".png", ".jpg", ".tif", ".exr", ".bmp", ""]),
)
def test_fuzz_garbage_files_only_raise_focalgrid_errors(tmp_path_factory, data, suffix):
    p = tmp_path_factory.mktemp("fuzz") / f"g{suffix}"
    p.write_bytes(data)
    with pytest.raises(FocalgridError):
        calibrate(p)
