"""Blender's Movie Clip tracking camera as plain numbers (calib/camera/tracking.py):
the principal point's convention, which distortion model a camera becomes and
with which coefficients, the division fits, the round trips, the refusals.

The model checks evaluate Blender's (libmv's) distortion formulas as written in
Blender's source, in its pixel convention (from the frame's bottom-left corner, y
up), against OpenCV's own ``cv2.projectPoints`` on the same points: a check of
the mappings without Blender. ``tests/addon/test_clip.py`` checks them with
Blender's own Movie Distortion node.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from focalgrid.calib.camera import (
    CameraModel,
    Distortion,
    TrackingCamera,
    blender_division,
    blender_principal_point,
    focalgrid_division,
    opencv_principal_point,
    read_camera_file,
    write_tracking_camera,
)
from focalgrid.calib.core import InputError

W, H, F = 640, 480, 520.0
PP = ((W - 1) / 2 + 48.3, (H - 1) / 2 - 41.4)  # off-centre: the y flip shows


def _model(dist=None, *, division=False, fy=F, size=(W, H)):
    K = np.array([[F, 0, PP[0]], [0, fy, PP[1]], [0, 0, 1.0]])
    return CameraModel(K, dist, size, division=division)


def _grid(n=9):
    xs = np.linspace(-0.5, W - 0.5, n)
    ys = np.linspace(-0.5, H - 0.5, n)
    return np.array([(x, y) for y in ys for x in xs])


def _opencv(pts_ideal, dist):
    """OpenCV's distorted pixels of ideal pixels (cv2.projectPoints)."""
    K = np.array([[F, 0, PP[0]], [0, F, PP[1]], [0, 0, 1.0]])
    xyz = np.column_stack(
        [
            (pts_ideal[:, 0] - PP[0]) / F,
            (pts_ideal[:, 1] - PP[1]) / F,
            np.ones(len(pts_ideal)),
        ]
    )
    out, _ = cv2.projectPoints(
        xyz, np.zeros(3), np.zeros(3), K, np.asarray(dist, float)
    )
    return out.reshape(-1, 2)


def _blender_distort(cam: TrackingCamera, pts_cv: np.ndarray) -> np.ndarray:
    """libmv's distortion of ideal pixels, in Blender's pixels (x from the left
    edge, y up from the bottom edge), as Blender's source writes the models;
    returned in OpenCV's pixels for comparison."""
    h = cam.image_size[1]
    xb = pts_cv[:, 0] + 0.5
    yb = h - pts_cv[:, 1] - 0.5
    ppx, ppy = cam.principal_point_px
    f = cam.focal_length_px
    x, y = (xb - ppx) / f, (yb - ppy) / f
    c = cam.coefficient
    r2 = x * x + y * y
    if cam.distortion_model == "POLYNOMIAL":
        s = 1 + c("k1") * r2 + c("k2") * r2**2 + c("k3") * r2**3
        xd, yd = x * s, y * s
    elif cam.distortion_model == "BROWN":
        k1, k2, k3, k4 = (c(f"brown_k{i}") for i in range(1, 5))
        p1, p2 = c("brown_p1"), c("brown_p2")
        s = 1 + ((((k4 * r2 + k3) * r2 + k2) * r2 + k1) * r2)
        xd = x * s + p1 * (r2 + 2 * x * x) + 2 * p2 * x * y
        yd = y * s + p2 * (r2 + 2 * y * y) + 2 * p1 * x * y
    else:  # DIVISION: in the undistorted radius
        s = 1 + c("division_k1") * r2 + c("division_k2") * r2**2
        xd, yd = x / s, y / s
    xb_d, yb_d = xd * f + ppx, yd * f + ppy
    return np.column_stack([xb_d - 0.5, h - yb_d - 0.5])


def test_principal_point_convention_and_its_inverse():
    assert blender_principal_point((319.5, 239.5), 480) == (320.0, 240.0)  # centre
    xb, yb = blender_principal_point(PP, H)
    assert (xb, yb) == pytest.approx((PP[0] + 0.5, H - PP[1] - 0.5))
    assert yb == pytest.approx(281.4)  # 41.4 px above the centre: y up
    assert opencv_principal_point((xb, yb), H) == pytest.approx(PP)


def test_a_pinhole_and_radial_terms_become_polynomial():
    cam = TrackingCamera.from_model(_model(), sensor_width_mm=36.0)
    assert cam.distortion_model == "POLYNOMIAL"
    assert cam.rna_values()["k1"] == 0.0
    assert cam.focal_length_mm == pytest.approx(F * 36 / W)
    dist = [-0.12, 0.025, 0.0, 0.0, -0.004]
    cam = TrackingCamera.from_model(_model(dist), sensor_width_mm=36.0)
    assert cam.distortion_model == "POLYNOMIAL"
    assert [cam.coefficient(n) for n in ("k1", "k2", "k3")] == dist[:2] + dist[4:]
    assert cam.principal_point_px == pytest.approx((368.3, 281.4))
    ideal = _grid()
    got = _blender_distort(cam, ideal)
    assert np.abs(got - _opencv(ideal, dist)).max() < 1e-9


def test_tangential_terms_become_brown_with_p1_p2_swapped_and_one_negated():
    dist = [-0.12, 0.025, 0.0035, -0.0025, -0.004]
    cam = TrackingCamera.from_model(_model(dist))
    assert cam.distortion_model == "BROWN"
    assert cam.coefficient("brown_p1") == dist[3]  # OpenCV's p2
    assert cam.coefficient("brown_p2") == -dist[2]  # minus OpenCV's p1
    assert cam.coefficient("brown_k4") == 0.0
    ideal = _grid()
    err = np.abs(_blender_distort(cam, ideal) - _opencv(ideal, dist)).max()
    assert err < 1e-9
    # the other sign/order candidates are visibly wrong (pixels, not 1e-9)
    for p1b, p2b in ((dist[2], dist[3]), (dist[3], dist[2]), (-dist[3], dist[2])):
        coef = {**cam.coefficients, "brown_p1": p1b, "brown_p2": p2b}
        wrong = TrackingCamera(cam.image_size, F, cam.principal_point_px, "BROWN", coef)
        assert np.abs(_blender_distort(wrong, ideal) - _opencv(ideal, dist)).max() > 0.5


def test_a_principal_point_not_flipped_is_pixels_off():
    dist = [-0.12, 0.025, 0.0, 0.0, -0.004]
    cam = TrackingCamera.from_model(_model(dist))
    flipped = TrackingCamera(
        cam.image_size, F, (PP[0] + 0.5, PP[1] + 0.5), "POLYNOMIAL", cam.coefficients
    )
    ideal = _grid()
    # same model about the wrong centre, compared after removing the centre move
    moved = _blender_distort(flipped, ideal) - _opencv(ideal, dist)
    assert np.abs(moved - moved.mean(axis=0)).max() > 1.0


@pytest.mark.parametrize(
    ("lam", "size", "f", "pp", "max_px"),
    [
        (-0.09, (640, 480), 520.0, PP, 0.03),
        (0.05, (800, 450), 610.0, (337.8, 257.7), 0.01),
        (-0.3, (640, 480), 500.0, (319.5, 239.5), 0.5),
    ],
)
def test_division_fit_and_its_reverse(lam, size, f, pp, max_px):
    """Blender's division (in r_u) fitted to focalgrid's (in r_d): the fit's
    error is what it says, measured here independently on the frame's corners and
    edges; the reverse fit gives lambda back."""
    fit = blender_division(lam, f, pp, size)
    assert 0 < fit.max_error_px < max_px
    assert fit.rms_error_px <= fit.max_error_px
    k1, k2 = fit.coefficients
    assert k1 == pytest.approx(-lam, rel=0.1)  # first order: -lambda
    truth = Distortion(lam, division=True, reference_focal_px=f)
    w, h = size
    border = np.array(
        [(x, y) for x in np.linspace(-0.5, w - 0.5, 33) for y in (-0.5, h - 0.5)]
        + [(x, y) for y in np.linspace(-0.5, h - 0.5, 33) for x in (-0.5, w - 0.5)]
    )
    ideal = truth.undistort_points(border, None, pp)
    r = np.hypot(*(ideal - np.asarray(pp)).T) / f
    back = ideal - np.asarray(pp)
    back = back / (1 + k1 * r**2 + k2 * r**4)[:, None] + np.asarray(pp)
    err = np.hypot(*(back - border).T).max()
    assert err <= fit.max_error_px + 1e-6
    rev = focalgrid_division(k1, k2, f, pp, size)
    assert rev.coefficients[0] == pytest.approx(lam, rel=1e-3, abs=1e-6)
    assert rev.max_error_px == pytest.approx(fit.max_error_px, rel=0.2)


def test_the_division_model_becomes_division_with_the_fits_error():
    lam = -0.09
    cam = TrackingCamera.from_model(_model([lam, 0, 0, 0, 0], division=True))
    assert cam.distortion_model == "DIVISION"
    assert 0 < cam.model_error_px < 0.03
    truth = Distortion(lam, division=True, reference_focal_px=F)
    ideal = _grid()
    got = _blender_distort(cam, ideal)
    ok = np.all(np.isfinite(truth.distort_points(ideal, None, PP)), axis=1)
    err = np.hypot(*(got - truth.distort_points(ideal, None, PP))[ok].T).max()
    assert err < cam.model_error_px * 1.2
    with pytest.raises(InputError, match="folds over"):
        TrackingCamera.from_model(_model([-3.0, 0, 0, 0, 0], division=True))


def test_values_in_the_order_blender_needs_them():
    cam = TrackingCamera.from_model(_model([0.01, 0, 0.001, 0, 0]), sensor_width_mm=24)
    names = list(cam.rna_values())
    assert names.index("sensor_width") < names.index("focal_length_pixels")
    assert names[4] == "distortion_model"
    values = cam.rna_values()
    assert values["k1"] == 0.0 and values["division_k1"] == 0.0  # not stale
    assert values["brown_k1"] == 0.01 and values["brown_p2"] == -0.001


def test_refusals():
    with pytest.raises(InputError, match="non-square"):
        TrackingCamera.from_model(_model(fy=F * 1.1))
    with pytest.raises(InputError, match="image size"):
        TrackingCamera.from_model(CameraModel(np.eye(3)))
    cam = TrackingCamera((W, H), F, (320, 240), "NUKE", {"nuke_k1": 0.1})
    with pytest.raises(InputError, match="NUKE"):
        cam.to_model()
    cam = TrackingCamera((W, H), F, (320, 240), "BROWN", {"brown_k4": 0.1})
    with pytest.raises(InputError, match="k4"):
        cam.to_model()
    cam = TrackingCamera((W, H), F, (320, 240), pixel_aspect=1.2)
    with pytest.raises(InputError, match="pixel aspect"):
        write_tracking_camera(cam)
    with pytest.raises(InputError, match="unknown distortion model"):
        TrackingCamera((W, H), F, (320, 240), "FISHEYE")


@pytest.mark.parametrize(
    ("dist", "division", "fmt"),
    [
        (None, False, "opencv"),
        ([-0.12, 0.025, 0.0, 0.0, -0.004], False, "opencv"),
        ([-0.12, 0.025, 0.0035, -0.0025, -0.004], False, "ros"),
        ([-0.09, 0, 0, 0, 0], True, "json"),
    ],
)
def test_written_tracking_camera_reads_back(tmp_path, dist, division, fmt):
    """A tracking camera (as Blender holds it: float32) written, then read by
    ``--camera-file``'s reader: the same K and distortion."""
    f32 = np.float32
    cam = TrackingCamera.from_model(_model(dist, division=division), sensor_width_mm=35)
    blender = TrackingCamera(
        cam.image_size,
        float(f32(cam.focal_length_px)),
        tuple(float(f32(v)) for v in cam.principal_point_px),
        cam.distortion_model,
        {k: float(f32(v)) for k, v in cam.coefficients.items()},
        sensor_width_mm=35.0,
    )
    path = tmp_path / "camera.txt"
    path.write_text(write_tracking_camera(blender, fmt))
    cf = read_camera_file(path)
    assert cf.image_size == (W, H)
    assert cf.K[0, 0] == pytest.approx(F, abs=1e-4)
    assert cf.principal_point == pytest.approx(PP, abs=1e-4)
    if dist is None:
        assert cf.dist is None or not np.any(cf.dist)
        return
    assert cf.division == division
    assert cf.dist[:5] == pytest.approx(
        np.asarray(dist), abs=1e-6 if not division else 1e-5
    )
    if division:
        assert 0 < blender.export_error_px() < 0.03
    else:
        assert blender.export_error_px() == 0.0


def test_the_division_model_needs_json():
    cam = TrackingCamera.from_model(_model([-0.09, 0, 0, 0, 0], division=True))
    with pytest.raises(InputError, match="division"):
        write_tracking_camera(cam, "opencv")
