"""The lens-distortion hook: ridge points are undistorted with the tentative f
before the lines are fitted. A synthetic image is warped with a known barrel
distortion; ignoring it biases f, passing it recovers f."""

import numpy as np
import pytest

from focalgrid.calib import CalibrationOptions, DetectionOptions, LensOptions, calibrate
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
from focalgrid.calib.synth import synthetic as sy

distortion = pytest.importorskip("focalgrid.calib.camera.distortion")


class _Recorder:
    """An identity distortion that records the focal lengths it is called with."""

    def __init__(self):
        self.focals = []

    def undistort_points(self, points_px, focal_length_px, principal_point):
        self.focals.append(float(focal_length_px))
        return np.asarray(points_px, dtype=float)


def _warp(image, dist, f, pp):
    import cv2

    H, W = image.shape
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    src = dist.undistort_points(np.stack([xx.ravel(), yy.ravel()], 1), f, pp)
    src = np.nan_to_num(src, nan=-10.0).astype(np.float32)
    mx = src[:, 0].reshape(H, W)
    my = src[:, 1].reshape(H, W)
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderValue=30)


def test_identity_hook_is_called_with_the_settling_focal_length():
    cam = Camera(700.0, 800, 450)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    img = sy.render_design(d, noise=0.02, rng=np.random.default_rng(0)).image
    rec = _Recorder()
    a = calibrate(img, CalibrationOptions(lens=LensOptions(distortion=rec)))
    b = calibrate(
        img, CalibrationOptions(lens=LensOptions(distortion=distortion.Distortion()))
    )  # identity, same path
    assert a.focal_length_px == pytest.approx(b.focal_length_px, rel=1e-9)
    # with a distortion the profiles are re-centred on the (possibly curved)
    # strokes, while the plain path settles its straight lines first
    # (calib/grid/fixed_point.py): the two sample other places of the strokes, and so
    # differ by their sampling scatter, sd 0.82 sigma over 20 seeds of this
    # image (largest 1.47); 2.5 sigma is three of those sd
    c = calibrate(img)
    assert abs(a.focal_length_px - c.focal_length_px) < 2.5 * c.std_px
    assert rec.focals and rec.focals[-1] == pytest.approx(a.focal_length_px, rel=1e-6)


def test_known_barrel_distortion_is_removed():
    cam = Camera(700.0, 800, 450)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    ideal = sy.render_design(d, noise=0.0, edge_sigma_px=0.7).image
    dist = distortion.Distortion(k1=-0.08, k2=0.01)
    warped = _warp(
        ideal.astype(np.float32), dist, cam.focal_length_px, cam.principal_point_px
    )
    rng = np.random.default_rng(1)
    noisy = np.clip(warped + rng.normal(0, 0.02 * 255, warped.shape), 0, 255)
    img = noisy.round().astype(np.uint8)
    plain = calibrate(img)
    fixed = calibrate(img, CalibrationOptions(lens=LensOptions(distortion=dist)))
    f = cam.focal_length_px
    assert abs(fixed.focal_length_px / f - 1) < 1e-3
    lo, hi = fixed.ci95_px
    assert lo <= f <= hi, (fixed.focal_length_px, fixed.std_px)
    # ignoring the distortion is clearly worse
    assert abs(plain.focal_length_px - f) > 3 * abs(fixed.focal_length_px - f)


@pytest.fixture(scope="module")
def barrel_png(tmp_path_factory):
    """A 960x540 render of the design with k1 = -0.15 (f = 700 px), saved as PNG."""
    import cv2

    cam = Camera(700.0, 960, 540)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    ideal = sy.render_design(d, noise=0.0, edge_sigma_px=0.7).image
    dist = distortion.Distortion(k1=-0.15, reference_focal_px=700.0)
    warped = _warp(ideal.astype(np.float32), dist, 700.0, cam.principal_point_px)
    rng = np.random.default_rng(3)
    noisy = np.clip(warped + rng.normal(0, 0.02 * 255, warped.shape), 0, 255)
    path = tmp_path_factory.mktemp("barrel") / "barrel.png"
    cv2.imwrite(str(path), noisy.round().astype(np.uint8))
    return path, cam, dist


def _cli_json(capsys, *args):
    import json

    from focalgrid.cli import main

    rc = main(["calibrate", *map(str, args), "--json"])
    captured = capsys.readouterr()
    return rc, (json.loads(captured.out) if rc == 0 else captured.err)


def test_cli_estimates_distortion_by_default(barrel_png, capsys, tmp_path):
    import cv2

    path, cam, _ = barrel_png
    overlay = tmp_path / "o.png"
    rc, out = _cli_json(capsys, path, "--overlay", overlay)
    assert rc == 0, out
    assert out["distortion_option"].startswith("estimated")
    assert out["distortion"]["estimated"]
    assert out["std_distortion_px"] > 0
    lo, hi = out["ci_px"]
    assert lo <= cam.focal_length_px <= hi
    assert out["distortion"]["k1"] == pytest.approx(-0.15, rel=0.1)  # s = f
    assert out["principal_point_source"].startswith("the image centre")
    pic = cv2.imread(str(overlay))
    assert pic is not None and pic.shape == (540, 960, 3)
    # pinhole on request: clearly off, and its interval says nothing else
    rc, plain = _cli_json(capsys, path, "--no-estimate-distortion")
    assert rc == 0 and plain["distortion"] is None
    assert abs(plain["focal_length_px"] - cam.focal_length_px) > 5 * abs(
        out["focal_length_px"] - cam.focal_length_px
    )


def test_cli_given_distortion_and_camera_file(barrel_png, capsys, tmp_path):
    import json

    path, cam, _ = barrel_png
    cx, cy = cam.principal_point_px
    rc, given = _cli_json(capsys, path, "--distortion=-0.15@700")
    assert rc == 0, given
    assert given["distortion_option"] == "given (--distortion)"
    assert given["std_distortion_px"] == 0
    assert abs(given["focal_length_px"] - 700.0) <= 1.96 * given["std_px"]
    cam_file = tmp_path / "cam.json"
    cam_file.write_text(
        json.dumps(
            {
                "camera_matrix": [[700.0, 0, cx], [0, 700.0, cy], [0, 0, 1]],
                "dist_coeffs": [-0.15, 0, 0, 0, 0],
            }
        )
    )
    rc, from_file = _cli_json(capsys, path, "--camera-file", cam_file)
    assert rc == 0, from_file
    assert from_file["focal_length_px"] == pytest.approx(given["focal_length_px"])
    assert from_file["principal_point_source"].startswith("--camera-file")
    rc, pp_file = _cli_json(
        capsys, path, "--principal-point", cam_file, "--distortion=-0.15@700"
    )
    assert rc == 0 and pp_file["principal_point_px"] == [cx, cy]
    rc, err = _cli_json(capsys, path, "--distortion=-0.15", "--estimate-distortion")
    assert rc == 2 and "exclude" in err
    rc, err = _cli_json(capsys, path, "--principal-point", "nope")
    assert rc == 2 and "principal-point" in err


def test_estimated_distortion_on_an_undistorted_image_is_harmless():
    """On a render without distortion k1 comes out ~0 and sigma_f barely grows."""
    cam = Camera(700.0, 800, 450)
    d = design_pattern(DesignParams(camera=cam, stroke_width_px=3.0))
    img = sy.render_design(d, noise=0.02, rng=np.random.default_rng(5)).image
    plain = calibrate(img)
    est = calibrate(img, CalibrationOptions(lens=LensOptions(estimate="k1")))
    k1 = est.distortion.with_reference_focal(700.0)
    assert abs(k1.k1) < 4 * k1.std[0] + 1e-3
    assert est.std_px < 2.0 * plain.std_px
    assert abs(est.focal_length_px - 700.0) <= 1.96 * est.std_px


@pytest.mark.blender
def test_blender_photo_calibration_distortion_option(
    focalgrid_addon, barrel_png, tmp_path
):
    """The panel's photo calibration (focalgrid.calibrate_image): by default k1 is
    estimated; given coefficients are used; a camera file's distortion, principal
    point and covariance are used; 'None' is a pinhole."""
    import json

    import bpy

    path, cam, _ = barrel_png
    cam_file = tmp_path / "camera.json"
    cx, cy = cam.principal_point_px
    cam_file.write_text(
        json.dumps(
            {
                "camera_matrix": [[700.0, 0, cx], [0, 700.0, cy], [0, 0, 1]],
                "dist_coeffs": [-0.15, 0, 0, 0, 0],
                "covariance": {
                    "parameters": ["cx", "cy", "k1"],
                    "matrix": [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-6]],
                    "dof": 11,
                },
            }
        )
    )
    assert bpy.ops.focalgrid.calibrate_image(
        filepath=str(path), lens_distortion="CAMERA_FILE", camera_file=str(cam_file)
    ) == {"FINISHED"}
    got = json.loads(sc_json := bpy.context.scene.focalgrid.result_json)
    assert got["calibration"]["std_camera_px"] > 0, sc_json
    lo, hi = got["ci_px"]
    assert lo <= cam.focal_length_px <= hi, got["message"]
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"camera_matrix": [[700, 0, 1], [0, 700, 1], [0, 0, 1]], '
        '"image_size": [64, 48]}'
    )
    with pytest.raises(RuntimeError, match="64x48"):
        bpy.ops.focalgrid.calibrate_image(
            filepath=str(path), lens_distortion="CAMERA_FILE", camera_file=str(bad)
        )
    sc = bpy.context.scene
    sc.focalgrid.alpha_deg = 66.42182152
    out = {}
    modes = (
        ("ESTIMATE", ""),
        ("ESTIMATE_DIVISION", ""),
        ("GIVEN", "-0.15@700"),
        ("NONE", ""),
    )
    for mode, coef in modes:
        assert bpy.ops.focalgrid.calibrate_image(
            filepath=str(path), lens_distortion=mode, distortion_coefficients=coef
        ) == {"FINISHED"}
        out[mode] = json.loads(sc.focalgrid.result_json)
    est = out["ESTIMATE"]["calibration"]
    assert est["distortion"]["estimated"] and "k1" in out["ESTIMATE"]["message"]
    assert "conditional on the principal point" in out["ESTIMATE"]["message"]
    for mode in ("ESTIMATE", "GIVEN"):
        lo, hi = out[mode]["ci_px"]
        assert lo <= cam.focal_length_px <= hi, (mode, out[mode]["message"])
    assert out["NONE"]["calibration"]["distortion"] is None
    div = out["ESTIMATE_DIVISION"]["calibration"]
    assert div["distortion"]["model"] == "division" and div["distortion"]["estimated"]
    # a division model fitted to OpenCV-model (polynomial) distortion: close only
    assert div["focal_length_px"] == pytest.approx(cam.focal_length_px, rel=0.01)
    with pytest.raises(RuntimeError, match="distortion"):
        bpy.ops.focalgrid.calibrate_image(filepath=str(path), lens_distortion="GIVEN")


def test_distortion_option_errors(barrel_png):
    from focalgrid.calib.core.errors import InputError, PatternNotFoundError

    path, _, dist = barrel_png
    with pytest.raises(InputError, match="not both"):
        calibrate(
            path, CalibrationOptions(lens=LensOptions(distortion=dist, estimate="k1"))
        )
    with pytest.raises(InputError):
        calibrate(path, CalibrationOptions(lens=LensOptions(estimate="k9")))
    with pytest.raises(InputError, match="3x3"):
        calibrate(path, CalibrationOptions(detection=DetectionOptions(board="2x2")))
    with pytest.raises(InputError, match="COLSxROWS"):
        calibrate(
            path, CalibrationOptions(detection=DetectionOptions(board="nine by six"))
        )
    with pytest.raises(PatternNotFoundError, match="9x6"):
        calibrate(
            path, CalibrationOptions(detection=DetectionOptions(board=(9, 6)))
        )  # a stroke grid, not a checkerboard
