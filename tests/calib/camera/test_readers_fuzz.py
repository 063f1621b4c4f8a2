"""Property-based fuzzing of every camera-file reader (issue 25): whatever a file
holds (OpenCV FileStorage YAML and XML, ROS camera_info, plain and focalgrid
JSON, COLMAP cameras.txt, a Kalibr camchain, the Blender camera JSON, or no
format at all), ``read_camera_file`` either returns a camera whose matrix is
finite with positive focal lengths (and whose image size is whole positive
pixels) or raises InputError: never another exception."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hostile import fuzz_settings, hostile_numbers
from hypothesis import given
from hypothesis import strategies as st

from focalgrid.calib.camera.camerafile import BLENDER_SCHEMA, CAMERA_SCHEMA
from focalgrid.calib.camera.readers import read_camera_file
from focalgrid.calib.core import InputError

FUZZ = fuzz_settings(150)

#: Numbers as hostile files hold them.
numbers = hostile_numbers(10**30, [0, -0.0, 1e308, -1e308, 5e-324, 640, 480, 500.0, 1])
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=10),
        st.dictionaries(st.text(max_size=6), inner, max_size=5),
    ),
    max_leaves=30,
)
matrices = st.one_of(
    st.lists(st.lists(numbers, min_size=3, max_size=3), min_size=3, max_size=3),
    st.lists(numbers, min_size=0, max_size=12),
    values,
)
K_KEYS = ["camera_matrix", "K", "mtx", "intrinsics", "cameraMatrix"]
D_KEYS = ["dist_coeffs", "distortion_coefficients", "D", "distCoeffs"]
SIZE_KEYS = ["image_size", "imageSize", "resolution", "size"]


def _check(path) -> None:
    try:
        cf = read_camera_file(path)
    except InputError:
        return
    K = np.asarray(cf.K, dtype=float)
    assert K.shape == (3, 3) and np.all(np.isfinite(K))
    assert K[0, 0] > 0 and K[1, 1] > 0
    if cf.dist is not None:
        assert np.all(np.isfinite(cf.dist)) and cf.dist.shape == (5,)
    if cf.image_size is not None:
        assert all(isinstance(v, int) and v >= 1 for v in cf.image_size)
    if cf.uncertainty is not None:
        assert np.all(np.isfinite(cf.uncertainty.covariance))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("camera-fuzz")


def _write(folder, name: str, text: str):
    path = folder / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


@FUZZ
@given(
    k_key=st.sampled_from(K_KEYS),
    k=matrices,
    d_key=st.sampled_from(D_KEYS),
    d=st.one_of(st.lists(numbers, max_size=9), values),
    size_key=st.sampled_from(SIZE_KEYS),
    size=st.one_of(st.lists(numbers, max_size=3), values),
    extra=st.dictionaries(
        st.sampled_from(
            [
                "fx",
                "fy",
                "cx",
                "cy",
                "k1",
                "width",
                "height",
                "camera",
                "covariance",
                "distortion_model",
                "schema",
                "dof",
            ]
        ),
        values,
        max_size=4,
    ),
)
def test_json_camera_files(folder, k_key, k, d_key, d, size_key, size, extra):
    data = {k_key: k, d_key: d, size_key: size, **extra}
    _check(_write(folder, "camera.json", json.dumps(data)))


@FUZZ
@given(
    fx=values,
    cx=values,
    cy=values,
    cov=st.one_of(
        values,
        st.fixed_dictionaries(
            {
                "parameters": st.one_of(
                    st.lists(
                        st.sampled_from(["f", "cx", "cy", "k1", "zz"]), max_size=5
                    ),
                    values,
                ),
                "matrix": matrices,
                "dof": values,
            }
        ),
    ),
)
def test_focalgrid_json_with_covariance(folder, fx, cx, cy, cov):
    data = {"schema": CAMERA_SCHEMA, "fx": fx, "cx": cx, "cy": cy, "covariance": cov}
    _check(_write(folder, "fg.json", json.dumps(data)))


def _yaml_value(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return ".nan"
    if isinstance(v, float) and math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    return json.dumps(v)


yaml_values = st.one_of(
    scalars.map(_yaml_value),
    st.lists(numbers, max_size=10).map(
        lambda v: "[" + ", ".join(map(_yaml_value, v)) + "]"
    ),
    st.text(max_size=20).filter(lambda t: "\n" not in t),
)


@FUZZ
@given(
    key=st.sampled_from([*K_KEYS, *D_KEYS, "image_width", "fx", "cx"]),
    rows=st.one_of(st.integers(-2, 5), st.just(3)),
    cols=st.one_of(st.integers(-2, 5), st.just(3)),
    dt=st.sampled_from(["d", "f", "i", "u", "x", ""]),
    data=st.lists(numbers, max_size=12),
    others=st.dictionaries(
        st.sampled_from(
            [
                "image_width",
                "image_height",
                "image_size",
                "distortion_coefficients",
                "intrinsics_covariance",
                "covariance_dof",
                "std_deviations_intrinsics",
            ]
        ),
        yaml_values,
        max_size=4,
    ),
)
def test_opencv_filestorage_yaml(folder, key, rows, cols, dt, data, others):
    body = (
        f"{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: {dt}\n"
        f"   data: [{', '.join(map(_yaml_value, data))}]\n"
    )
    text = "%YAML:1.0\n---\n" + body + "".join(f"{k}: {v}\n" for k, v in others.items())
    _check(_write(folder, "camera.yml", text))


@FUZZ
@given(
    fields=st.dictionaries(
        st.sampled_from(
            [
                "image_width",
                "image_height",
                "camera_matrix",
                "distortion_coefficients",
                "distortion_model",
            ]
        ),
        yaml_values,
        max_size=5,
    ),
    data=st.lists(numbers, max_size=12),
)
def test_ros_camera_info(folder, fields, data):
    text = "".join(f"{k}: {v}\n" for k, v in fields.items())
    text += "camera_matrix:\n  rows: 3\n  cols: 3\n  data: ["
    text += ", ".join(map(_yaml_value, data)) + "]\n"
    _check(_write(folder, "ros.yaml", text))


@FUZZ
@given(
    intrinsics=yaml_values,
    resolution=yaml_values,
    model=st.sampled_from(["radtan", "none", "equidistant", "pinhole", "x"]),
    camera_model=st.sampled_from(["pinhole", "omni", "1"]),
    coeffs=yaml_values,
    n_cams=st.integers(1, 2),
)
def test_kalibr_camchain(
    folder, intrinsics, resolution, model, camera_model, coeffs, n_cams
):
    text = ""
    for c in range(n_cams):
        text += (
            f"cam{c}:\n  camera_model: {camera_model}\n  intrinsics: {intrinsics}\n"
            f"  distortion_model: {model}\n  distortion_coeffs: {coeffs}\n"
            f"  resolution: {resolution}\n"
        )
    _check(_write(folder, "camchain.yaml", text))


@FUZZ
@given(
    model=st.sampled_from(
        [
            "SIMPLE_PINHOLE",
            "PINHOLE",
            "SIMPLE_RADIAL",
            "RADIAL",
            "OPENCV",
            "FULL_OPENCV",
            "FOV",
            "X",
        ]
    ),
    w=st.one_of(st.integers(-5, 10**6), st.text(max_size=5)),
    h=st.integers(-5, 10**7),
    params=st.lists(st.one_of(numbers.map(str), st.text(max_size=4)), max_size=13),
)
def test_colmap_cameras(folder, model, w, h, params):
    line = " ".join(["1", model, str(w), str(h), *params])
    _check(_write(folder, "cameras.txt", "# cameras\n" + line + "\n"))


@FUZZ
@given(
    data=st.dictionaries(
        st.sampled_from(
            [
                "resolution",
                "lens_mm",
                "sensor_width_mm",
                "sensor_fit",
                "pixel_aspect",
                "shift_x",
                "resolution_percentage",
                "dist_coeffs",
                "sensor_height_mm",
            ]
        ),
        values,
        max_size=9,
    )
)
def test_blender_camera_json(folder, data):
    _check(
        _write(folder, "blender.json", json.dumps({"schema": BLENDER_SCHEMA, **data}))
    )


@FUZZ
@given(text=st.text(max_size=400))
def test_any_text(folder, text):
    _check(_write(folder, "any.yml", text))


@FUZZ
@given(depth=st.integers(1, 400), opener=st.sampled_from(["[", '{"a":', "- "]))
def test_nesting(folder, depth, opener):
    if opener == "- ":
        text = "".join(" " * i + "- \n" for i in range(depth))
    else:
        closer = "]" if opener == "[" else "}"
        text = opener * depth + "1" + closer * depth
    _check(_write(folder, "nested.json", text))
