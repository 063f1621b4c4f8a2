"""Camera files out and in (calib/camera/writers.py): round trips for every format,
and each file read by a reader that is not focalgrid's (cv2.FileStorage, a
cameras.txt parser written from COLMAP's documentation and pycolmap when it is
installed, a strict YAML reader checked against ROS's camera_info fields)."""

from __future__ import annotations

import json
import math
import re

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.camerafile import (
    BLENDER_SCHEMA,
    CAMERA_SCHEMA,
    PARAMETERS,
    CameraModel,
    CameraUncertainty,
)
from focalgrid.calib.camera.distortion import Distortion
from focalgrid.calib.camera.model import blender_intrinsics
from focalgrid.calib.camera.readers import (
    parse_simple_yaml,
    read_camera,
    read_camera_file,
)
from focalgrid.calib.camera.writers import (
    FORMATS,
    Export,
    blender_settings,
    check_exports,
    colmap_model,
    equivalent_35mm,
    format_camera,
    write_exports,
)
from focalgrid.calib.core.errors import InputError

NAMES = {
    "opencv": "camera.yml",
    "ros": "camera_info.yaml",
    "colmap": "cameras.txt",
    "kalibr": "camchain.yaml",
    "json": "camera.json",
    "blender": "blender_camera.json",
}


def _model(kind: str, size=(1920, 1080)) -> CameraModel:
    w, h = size
    f = 1866.6774981137435
    cx, cy = (w - 1) / 2 + 12.375, (h - 1) / 2 - 7.125
    fy = f
    dist = {
        "pinhole": None,
        "k1": [-0.0123456789, 0, 0, 0, 0],
        "k1k2": [-0.21, 0.0414, 0, 0, 0],
        "tangential": [-0.21, 0.0414, 0.0020, -0.0003, 0],
        "full": [-0.2659, -0.0414, 0.0020, -0.0003, 0.2419],
        "nonsquare": [-0.21, 0.0414, 0.0020, -0.0003, 0],
    }[kind]
    if kind == "nonsquare":
        fy = f * 1.0123
    cov = np.diag([0.04, 1.5, 1.2, 1e-6, 1e-5, 1e-8, 1e-8, 1e-4])
    return CameraModel(
        np.array([[f, 0, cx], [0, fy, cy], [0, 0, 1]]),
        None if dist is None else np.array(dist, dtype=float),
        size,
        CameraUncertainty(cov, 11.0, "test"),
        (f - 0.4, f + 0.4),
        0.95,
        ("f", "k1") if kind != "pinhole" else ("f",),
    )


KINDS = ["pinhole", "k1", "k1k2", "tangential", "full", "nonsquare"]
SIZES = [(1920, 1080), (1080, 1920)]


def _export(model, fmt, folder):
    path = folder / NAMES[fmt]
    write_exports(model, [Export(fmt, path)])
    return path


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1e-300, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("size", SIZES, ids=["landscape", "portrait"])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(tmp_path, fmt, kind, size):
    model = _model(kind, size)
    if fmt == "kalibr" and kind == "full":
        # one line that names the way out: focalgrid lens --fix-k3
        with pytest.raises(InputError, match=r"no k3.*lens --fix-k3 \(k3 = 0\)"):
            _export(model, fmt, tmp_path)
        return
    path = _export(model, fmt, tmp_path)
    cf = read_camera_file(path)
    assert _rel(cf.K, model.K) <= 1e-9
    assert cf.image_size == model.image_size
    if model.dist is None and fmt in ("ros", "kalibr"):
        # their distortion vector is not optional: a pinhole is all zeros
        assert cf.dist is not None and not np.any(cf.dist)
    elif model.dist is None:
        assert cf.dist is None
    else:
        assert _rel(cf.dist, model.dist) <= 1e-9
    back = read_camera(path)
    assert _rel(back.K, model.K) <= 1e-9


@pytest.mark.parametrize("fmt", ["opencv", "json"])
def test_covariance_and_interval_come_back(tmp_path, fmt):
    model = _model("full")
    cf = read_camera_file(_export(model, fmt, tmp_path))
    assert np.allclose(cf.uncertainty.cov, model.uncertainty.cov, rtol=1e-12)
    assert cf.uncertainty.dof == 11.0
    if fmt == "json":
        back = read_camera(tmp_path / NAMES[fmt])
        assert back.interval_px == model.interval_px and back.confidence == 0.95
        assert back.estimated == ("f", "k1")


def test_opencv_yaml_read_by_filestorage(tmp_path):
    model = _model("full")
    path = _export(model, "opencv", tmp_path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    assert np.array_equal(fs.getNode("camera_matrix").mat(), model.K)
    assert np.array_equal(
        fs.getNode("distortion_coefficients").mat().ravel(), model.dist
    )
    assert fs.getNode("image_width").real() == 1920
    assert fs.getNode("image_height").real() == 1080
    assert fs.getNode("focal_std_px").real() == pytest.approx(0.2)
    iv = fs.getNode("focal_interval_px").mat().ravel()
    assert tuple(iv) == model.interval_px
    assert fs.getNode("focal_confidence").real() == 0.95
    assert fs.getNode("intrinsics_covariance").mat().shape == (8, 8)
    fs.release()


# --- COLMAP: a parser written from COLMAP's documentation --------------------
# "Camera list with one line of data per camera: CAMERA_ID, MODEL, WIDTH,
# HEIGHT, PARAMS[]" and the parameter lists of src/colmap/sensor/models.h.
COLMAP_DOC_PARAMS = {
    "SIMPLE_PINHOLE": "f, cx, cy",
    "PINHOLE": "fx, fy, cx, cy",
    "SIMPLE_RADIAL": "f, cx, cy, k",
    "RADIAL": "f, cx, cy, k1, k2",
    "OPENCV": "fx, fy, cx, cy, k1, k2, p1, p2",
    "FULL_OPENCV": "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6",
}


def _doc_colmap(text: str) -> dict:
    rows = [r.split() for r in text.splitlines() if r.strip() and r[0] != "#"]
    assert len(rows) == 1
    cam_id, model, w, h, *params = rows[0]
    names = [n.strip() for n in COLMAP_DOC_PARAMS[model].split(",")]
    assert len(params) == len(names)
    return {
        "id": int(cam_id),
        "model": model,
        "size": (int(w), int(h)),
        **dict(zip(names, map(float, params), strict=True)),
    }


def _colmap_project(p: dict, X: np.ndarray) -> np.ndarray:
    """COLMAP's ImgFromCam for the models above (its documented distortion)."""
    u, v = X[:, 0] / X[:, 2], X[:, 1] / X[:, 2]
    fx = p.get("fx", p.get("f"))
    fy = p.get("fy", fx)
    k1 = p.get("k1", p.get("k", 0.0))
    k2, p1, p2 = p.get("k2", 0.0), p.get("p1", 0.0), p.get("p2", 0.0)
    k3, k4, k5, k6 = (p.get(k, 0.0) for k in ("k3", "k4", "k5", "k6"))
    r2 = u * u + v * v
    radial = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (
        1 + k4 * r2 + k5 * r2**2 + k6 * r2**3
    )
    du = u * (radial - 1) + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
    dv = v * (radial - 1) + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
    return np.stack([fx * (u + du) + p["cx"], fy * (v + dv) + p["cy"]], axis=1)


POINTS = np.array([[0.1, -0.2, 1.0], [-0.3, 0.25, 2.0], [0.05, 0.4, 1.5], [0, 0, 1.0]])


@pytest.mark.parametrize("kind", KINDS)
def test_colmap_by_its_documented_format(tmp_path, kind):
    model = _model(kind)
    p = _doc_colmap(_export(model, "colmap", tmp_path).read_text())
    expected = {
        "pinhole": "SIMPLE_PINHOLE",
        "k1": "SIMPLE_RADIAL",
        "k1k2": "RADIAL",
        "tangential": "OPENCV",
        "full": "FULL_OPENCV",
        "nonsquare": "OPENCV",
    }[kind]
    assert p["model"] == expected == colmap_model(model)
    assert p["size"] == (1920, 1080)
    # COLMAP's pixel centres are at +0.5: its cx is OpenCV's + 0.5 ...
    assert p["cx"] - 0.5 == pytest.approx(model.cx, abs=1e-9)
    assert p["cy"] - 0.5 == pytest.approx(model.cy, abs=1e-9)
    # ... and so is every projected point (OpenCV's projectPoints as reference)
    ref, _ = cv2.projectPoints(
        POINTS, np.zeros(3), np.zeros(3), model.K, model.coefficients
    )
    assert np.allclose(_colmap_project(p, POINTS) - 0.5, ref.reshape(-1, 2), atol=1e-6)


def test_colmap_read_by_pycolmap(tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    for kind in KINDS:
        model = _model(kind)
        folder = tmp_path / kind
        folder.mkdir()
        _export(model, "colmap", folder)
        (folder / "images.txt").write_text("")
        (folder / "points3D.txt").write_text("")
        cam = pycolmap.Reconstruction(str(folder)).cameras[1]
        assert cam.model.name == colmap_model(model)
        assert (cam.width, cam.height) == (1920, 1080)
        ref, _ = cv2.projectPoints(
            POINTS, np.zeros(3), np.zeros(3), model.K, model.coefficients
        )
        uv = np.asarray(cam.img_from_cam(POINTS))
        assert np.allclose(uv - 0.5, ref.reshape(-1, 2), atol=1e-6), kind


# --- ROS: a strict reader of the YAML written, against camera_info's fields ---
CAMERA_INFO_FIELDS = {
    "image_width": int,
    "image_height": int,
    "camera_name": str,
    "camera_matrix": (3, 3),
    "distortion_model": str,
    "distortion_coefficients": (1, 5),
    "rectification_matrix": (3, 3),
    "projection_matrix": (3, 4),
}


def _strict_yaml(text: str) -> dict:
    """Two-level block maps, JSON-compatible flow sequences, plain scalars; any
    other line fails the test."""
    out: dict = {}
    key = None
    for line in text.splitlines():
        if not line.strip():
            continue
        m = re.fullmatch(r"([a-z_]+): ?(.*)", line)
        n = re.fullmatch(r"  ([a-z_]+): (.+)", line)
        assert m or n, line
        if m:
            key, value = m.groups()
            out[key] = {} if value == "" else value
        else:
            sub, value = n.groups()
            out[key][sub] = json.loads(value)
    for k, v in out.items():
        if isinstance(v, str) and re.fullmatch(r"-?\d+", v):
            out[k] = int(v)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_ros_camera_info_fields(tmp_path, kind):
    model = _model(kind)
    y = _strict_yaml(_export(model, "ros", tmp_path).read_text())
    assert set(y) == set(CAMERA_INFO_FIELDS)
    for name, kind_ in CAMERA_INFO_FIELDS.items():
        if isinstance(kind_, tuple):
            assert (y[name]["rows"], y[name]["cols"]) == kind_
            assert len(y[name]["data"]) == kind_[0] * kind_[1]
        else:
            assert isinstance(y[name], kind_), name
    assert (y["image_width"], y["image_height"]) == (1920, 1080)
    assert y["distortion_model"] == "plumb_bob"
    K = np.reshape(y["camera_matrix"]["data"], (3, 3))
    assert _rel(K, model.K) <= 1e-12
    assert np.array_equal(y["distortion_coefficients"]["data"], model.coefficients)
    assert np.array_equal(
        np.reshape(y["rectification_matrix"]["data"], (3, 3)), np.eye(3)
    )
    P = np.reshape(y["projection_matrix"]["data"], (3, 4))
    assert np.array_equal(P[:, :3], model.K) and not np.any(P[:, 3])


# --- Kalibr -------------------------------------------------------------------
def test_kalibr_camchain_as_kalibr_writes_it(tmp_path):
    path = tmp_path / "camchain-imucam.yaml"
    path.write_text(
        "cam0:\n"
        "  T_cam_imu:\n"
        "  - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]\n"
        "  - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]\n"
        "  - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]\n"
        "  - [0.0, 0.0, 0.0, 1.0]\n"
        "  cam_overlaps: [1]\n"
        "  camera_model: pinhole\n"
        "  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n"
        "  distortion_model: radtan\n"
        "  intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
        "  resolution: [752, 480]\n"
        "  rostopic: /cam0/image_raw  # the left camera\n"
    )
    cf = read_camera_file(path)
    assert cf.K[0, 0] == 458.654 and cf.K[1, 1] == 457.296
    assert (cf.K[0, 2], cf.K[1, 2]) == (367.215, 248.375)
    assert cf.image_size == (752, 480)
    assert np.array_equal(
        cf.dist, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0]
    )
    y = parse_simple_yaml(path.read_text())
    assert len(y["cam0"]["T_cam_imu"]) == 4


def test_kalibr_yaml_outside_the_subset_is_an_error(tmp_path):
    with pytest.raises(InputError):
        parse_simple_yaml("cam0:\n  intrinsics: &a [1, 2]\n")
    with pytest.raises(InputError):
        parse_simple_yaml("cam0:\n  - name: x\n    intrinsics: [1]\n")
    two = tmp_path / "two.yaml"
    text = format_camera(_model("k1"), "kalibr")
    two.write_text(text + text.replace("cam0", "cam1"))
    with pytest.raises(InputError, match="2 cameras"):
        read_camera_file(two)


# --- Blender --------------------------------------------------------------------
def test_blender_settings_of_a_shifted_portrait_camera():
    """Blender's camera -> K -> the exported settings -> the same K."""
    bi = blender_intrinsics(
        50.0, 36.0, 1080, 1920, sensor_fit="AUTO", shift_x=0.1, shift_y=-0.05
    )
    K = np.array([[bi.fx, 0, bi.cx], [0, bi.fy, bi.cy], [0, 0, 1]])
    s = blender_settings(CameraModel(K, None, (1080, 1920)))
    assert s["schema"] == BLENDER_SCHEMA
    # AUTO with a 36 mm sensor on a portrait frame: the 36 mm span the height
    assert s["sensor_fit"] == "VERTICAL" and s["sensor_height_mm"] == 36.0
    assert s["lens_mm"] == pytest.approx(50.0, rel=1e-12)
    assert s["shift_x"] == pytest.approx(0.1, abs=1e-12)
    assert s["shift_y"] == pytest.approx(-0.05, abs=1e-12)
    back = blender_intrinsics(
        s["lens_mm"],
        s["sensor_width_mm"],
        *s["resolution"],
        sensor_height_mm=s["sensor_height_mm"],
        sensor_fit=s["sensor_fit"],
        shift_x=s["shift_x"],
        shift_y=s["shift_y"],
    )
    assert (back.fx, back.cx, back.cy) == pytest.approx((bi.fx, bi.cx, bi.cy))


def test_blender_with_a_known_sensor_width_fits_horizontally():
    m = _model("k1", (1080, 1920))
    m = CameraModel(m.K, m.dist, m.image_size, sensor_width_mm=23.5)
    s = blender_settings(m)
    assert s["sensor_fit"] == "HORIZONTAL" and s["sensor_width_mm"] == 23.5
    assert s["lens_mm"] == pytest.approx(m.fx * 23.5 / 1080, rel=1e-12)


@pytest.mark.parametrize("fmt", ["json", "blender"])
def test_the_sensor_width_comes_back(tmp_path, fmt):
    m = _model("k1", (1080, 1920))
    m = CameraModel(m.K, m.dist, m.image_size, sensor_width_mm=23.5)
    assert read_camera(_export(m, fmt, tmp_path)).sensor_width_mm == 23.5


def test_35mm_equivalent():
    # a 36 x 24 mm frame at 6000 x 4000 px: f_mm = f_px * 36 / 6000
    assert equivalent_35mm(50.0 * 6000 / 36, (6000, 4000)) == pytest.approx(50.0)


# --- JSON and what only it holds -------------------------------------------------
def test_json_schema_and_the_division_model(tmp_path):
    m = _model("k1")
    div = CameraModel(m.K, np.array([-0.2, 0, 0, 0, 0]), m.image_size, division=True)
    for fmt in ("opencv", "ros", "colmap", "kalibr", "blender"):
        with pytest.raises(InputError, match="division"):
            format_camera(div, fmt)
    path = _export(div, "json", tmp_path)
    data = json.loads(path.read_text())
    assert data["schema"] == CAMERA_SCHEMA and data["distortion_model"] == "division"
    from focalgrid.calib.photo import DistortionSetup, PhotoSetup, photo_options

    o = photo_options(PhotoSetup(DistortionSetup.CAMERA_FILE, camera_file=path))
    assert o.lens.distortion.division and o.lens.distortion.k1 == -0.2


def test_json_keys(tmp_path):
    data = json.loads(_export(_model("full"), "json", tmp_path).read_text())
    assert set(data) >= {
        "schema",
        "camera_matrix",
        "dist_coeffs",
        "image_size",
        "focal_length_px",
        "std_px",
        "interval_px",
        "confidence",
        "estimated",
        "covariance",
        "focal_35mm_equivalent_mm",
    }
    assert data["covariance"]["parameters"] == list(PARAMETERS)


# --- from a calibration -------------------------------------------------------------
def test_from_calibration_carries_f_sigma_and_interval():
    from types import SimpleNamespace

    d = Distortion(-0.1, std=(0.01, 0, 0, 0, 0))  # estimated, no reference f
    cal = SimpleNamespace(
        focal_length_px=1000.0,
        principal_point_px=(319.5, 239.5),
        std_px=2.0,
        ci_px=(996.0, 1004.0),
        confidence=0.95,
        dof=math.inf,
        image_size=(640, 480),
        distortion=d,
        sensor_width_mm=None,
    )
    m = CameraModel.from_calibration(cal)
    assert m.fx == m.fy == 1000.0 and (m.cx, m.cy) == (319.5, 239.5)
    assert m.std_px == 2.0 and m.interval_px == (996.0, 1004.0)
    assert m.estimated == ("f", "k1")
    assert m.dist[0] == -0.1 and m.uncertainty.cov[3, 3] == pytest.approx(1e-4)


# --- what goes wrong ----------------------------------------------------------------
def test_check_exports(tmp_path):
    ok = check_exports([f"json={tmp_path / 'a.json'}", f"COLMAP={tmp_path / 'c.txt'}"])
    assert [e.format for e in ok] == ["json", "colmap"]
    for bad, why in [
        ("json", "FORMAT=PATH"),
        ("nope=x.txt", "unknown format"),
        (f"json={tmp_path / 'no' / 'a.json'}", "does not exist"),
        (f"json={tmp_path}", "is a folder"),
    ]:
        with pytest.raises(InputError, match=why):
            check_exports([bad])
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is not a folder"):
        check_exports([f"json={tmp_path / 'file' / 'a.json'}"])
    with pytest.raises(InputError, match="twice"):
        check_exports([f"json={tmp_path / 'a'}", f"ros={tmp_path / 'a'}"])


def test_an_unwritable_path(tmp_path, monkeypatch):
    import os

    real = os.access
    locked = tmp_path / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda p, m: real(p, m) and p != locked)
    with pytest.raises(InputError, match="not writable"):
        check_exports([f"ros={tmp_path / 'ok.yaml'}", f"ros={locked / 'c.yaml'}"])


def test_a_camera_one_format_cannot_hold_writes_nothing(tmp_path):
    exports = [
        Export("json", tmp_path / "a.json"),
        Export("kalibr", tmp_path / "k.yaml"),
    ]
    with pytest.raises(InputError, match="k3"):
        write_exports(_model("full"), exports)
    assert list(tmp_path.iterdir()) == []


def test_unknown_and_malformed_files(tmp_path):
    for name, text, why in [
        ("a.txt", "just some words\n", "cannot read"),
        ("c.txt", "1 FISHEYE 640 480 500 320 240 0.1\n", "not supported"),
        ("d.txt", "1 PINHOLE 640 480 500 320\n", "4 parameters"),
        (
            "e.txt",
            "1 PINHOLE 640 480 1 1 1 1\n2 PINHOLE 640 480 1 1 1 1\n",
            "2 cameras",
        ),
        ("b.json", json.dumps({"schema": BLENDER_SCHEMA, "lens_mm": 50}), "incomplete"),
    ]:
        (tmp_path / name).write_text(text)
        with pytest.raises(InputError, match=why):
            read_camera_file(tmp_path / name)
