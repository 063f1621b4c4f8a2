"""Reading a previous calibration's camera matrix and distortion (intrinsics_io)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera.readers import load_camera_file, parse_principal_point
from focalgrid.calib.core.errors import InputError


# A test-side helper (the product does not need it).
def distortion_from_file(path: str | Path):
    """The file's distortion as a :class:`~.distortion.Distortion`, normalised by
    the file's focal length (fx; OpenCV's definition), or None if it has none."""
    from focalgrid.calib.camera.distortion import Distortion

    K, dist, _ = load_camera_file(path)
    if dist is None:
        return None
    return Distortion.from_coefficients(dist, reference_focal_px=float(K[0, 0]))


K = np.array([[536.45, 0, 342.05], [0, 536.45, 235.98], [0, 0, 1.0]])
D = np.array([-0.2659, -0.0414, 0.0020, -0.0003, 0.2419])


@pytest.mark.parametrize("ext", ["yml", "yaml", "xml", "json"])
@pytest.mark.parametrize(
    ("kkey", "dkey"),
    [
        ("camera_matrix", "distortion_coefficients"),
        ("cameraMatrix", "dist_coeffs"),
        ("K", "D"),
    ],
)
def test_opencv_filestorage(tmp_path, ext, kkey, dkey):
    path = tmp_path / f"cam.{ext}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write(kkey, K)
    fs.write(dkey, D.reshape(1, 5))
    fs.release()
    k, d, size = load_camera_file(path)
    assert np.allclose(k, K) and np.allclose(d, D) and size == (640, 480)


def test_ros_camera_info_yaml(tmp_path):
    path = tmp_path / "ros.yaml"
    path.write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: left\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [536.45, 0, 342.05, 0, 536.45, 235.98, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n"
        "  data: [-0.2659, -0.0414, 0.0020, -0.0003, 0.2419]\n"
    )
    k, d, size = load_camera_file(path)
    assert np.allclose(k, K) and np.allclose(d, D) and size == (640, 480)


def test_plain_json_forms(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(
        json.dumps(
            {
                "camera_matrix": K.tolist(),
                "dist_coeffs": D.tolist(),
                "image_size": [640, 480],
            }
        )
    )
    k, d, size = load_camera_file(a)
    assert np.allclose(k, K) and np.allclose(d, D) and size == (640, 480)
    b = tmp_path / "b.json"
    b.write_text(json.dumps({"fx": 500, "fy": 500, "cx": 320.5, "cy": 240.25}))
    k, d, size = load_camera_file(b)
    assert k[0, 2] == 320.5 and k[1, 2] == 240.25 and d is None and size is None
    c = tmp_path / "c.json"
    c.write_text(json.dumps({"K": K.ravel().tolist(), "D": [0.1, 0, 0, 0]}))
    k, d, _ = load_camera_file(c)
    assert np.allclose(k, K) and np.allclose(d, [0.1, 0, 0, 0, 0])


def test_principal_point_and_distortion_helpers(tmp_path):
    path = tmp_path / "cam.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", D)
    fs.release()
    assert parse_principal_point(str(path)) == pytest.approx((342.05, 235.98))
    assert parse_principal_point("342.05, 235.98") == (342.05, 235.98)
    dist = distortion_from_file(path)
    assert dist.reference_focal_px == pytest.approx(536.45)
    assert dist.coefficients == pytest.approx(D)
    with pytest.raises(InputError):
        parse_principal_point("nowhere.yml")


def test_bad_files(tmp_path):
    with pytest.raises(InputError):
        load_camera_file(tmp_path / "missing.yml")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"foo": 1}))
    with pytest.raises(InputError):
        load_camera_file(bad)
    rational = tmp_path / "r.json"
    rational.write_text(
        json.dumps({"K": K.tolist(), "D": [0.1, 0, 0, 0, 0, 0.2, 0, 0]})
    )
    with pytest.raises(InputError):
        load_camera_file(rational)
    junk = tmp_path / "junk.yml"
    junk.write_text("this is : not [ a calibration")
    with pytest.raises(InputError):
        load_camera_file(junk)
