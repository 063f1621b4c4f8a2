"""The lens calibration (``focalgrid lens``), camera files with a covariance, and its
propagation into the single-view interval (issue 7)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcstats import std_ratio_bounds, within

from focalgrid.calib import CalibrationOptions, DetectionOptions, LensOptions, calibrate
from focalgrid.calib.camera.camerafile import PARAMETERS, CameraUncertainty
from focalgrid.calib.camera.distortion import Distortion
from focalgrid.calib.camera.readers import read_camera_file
from focalgrid.calib.checkerboard.lens_calibration import (
    _object_points,
    calibrate_lens_corners,
)
from focalgrid.calib.core.errors import InputError
from focalgrid.cli import main

DATA = Path(__file__).resolve().parents[4] / "shared" / "data" / "opencv-left"
needs_data = pytest.mark.skipif(
    not DATA.is_dir(), reason="the sample photos (../shared/data) are not here"
)

K_TRUE = np.array([[800.0, 0, 330.0], [0, 800.0, 245.0], [0, 0, 1]])
D_TRUE = np.array([-0.25, 0.05, 0.001, -0.0005, 0.0])
THETA_TRUE = np.r_[800.0, 330.0, 245.0, D_TRUE]


def _views(rng, n: int = 8) -> list[np.ndarray]:
    """Ideal corners of a 9x6 board in n random poses inside a 640x480 frame."""
    import cv2

    obj = _object_points((9, 6)).astype(float)
    out = []
    while len(out) < n:
        rv = rng.normal(0, 0.35, 3)
        tv = np.array(
            [-4 + rng.normal(0, 1.5), -2.5 + rng.normal(0, 1), rng.uniform(12, 20)]
        )
        p, _ = cv2.projectPoints(obj, rv, tv, K_TRUE, D_TRUE)
        p = p.reshape(-1, 2)
        if p.min() > 5 and p[:, 0].max() < 635 and p[:, 1].max() < 475:
            out.append(p)
    return out


def test_lens_calibration_recovers_a_known_lens():
    rng = np.random.default_rng(11)
    views = _views(rng)
    cal = calibrate_lens_corners(
        [v + rng.normal(0, 0.1, v.shape) for v in views], (640, 480), (9, 6)
    )
    z = (cal.parameters - THETA_TRUE) / cal.std()
    assert np.all(np.abs(z) < 4), z
    # OpenCV's RMS is of the 2-D distances: sigma sqrt(2)
    assert cal.rms_px == pytest.approx(0.1 * math.sqrt(2), rel=0.2)
    assert cal.covariance.shape == (8, 8) and cal.leave_one_out.shape == (8, 8)
    d = cal.to_dict()
    assert d["covariance"]["parameters"] == list(PARAMETERS)
    assert d["covariance"]["dof"] == 7


def test_fix_k3_holds_k3_at_zero_outside_both_covariances(tmp_path):
    """``fix_k3`` (CALIB_FIX_K3): k3 = 0 exactly, no variance, one more residual
    degree of freedom; the lens (whose k3 is 0) still recovered; and the camera
    now fits Kalibr's radtan, read back as written."""
    from focalgrid.calib.camera.camerafile import CameraModel
    from focalgrid.calib.camera.writers import format_camera

    rng = np.random.default_rng(11)
    noisy = [v + rng.normal(0, 0.1, v.shape) for v in _views(rng)]
    free = calibrate_lens_corners(noisy, (640, 480), (9, 6))
    fixed = calibrate_lens_corners(noisy, (640, 480), (9, 6), fix_k3=True)
    k = PARAMETERS.index("k3")
    assert free.parameters[k] != 0 and fixed.parameters[k] == 0.0
    assert np.all(fixed.leave_one_out[:, k] == 0.0)
    for c in (fixed.covariance, fixed.formal_covariance):
        assert not np.any(c[k]) and not np.any(c[:, k])
        assert np.all(np.diag(c)[:k] > 0)
    z = (fixed.parameters - THETA_TRUE)[:k] / fixed.std()[:k]
    assert np.all(np.abs(z) < 4), z
    # k1 and k3 are strongly correlated: held k3 makes k1 far better determined
    assert fixed.std("formal")[3] < 0.5 * free.std("formal")[3]
    d, d_free = fixed.to_dict(), free.to_dict()
    assert d["fixed"] == ["k3"] and d_free["fixed"] == []
    assert d["formal_covariance"]["dof"] == d_free["formal_covariance"]["dof"] + 1
    model = CameraModel.from_lens(fixed)
    with pytest.raises(InputError, match="--fix-k3"):
        format_camera(CameraModel.from_lens(free), "kalibr")
    path = tmp_path / "camchain.yaml"
    path.write_text(format_camera(model, "kalibr"))
    cf = read_camera_file(path)
    np.testing.assert_array_equal(cf.K, fixed.camera_matrix)
    np.testing.assert_array_equal(cf.dist, fixed.dist_coeffs)
    assert cf.image_size == (640, 480)


@pytest.mark.slow
@pytest.mark.parametrize("fix_k3", [False, True], ids=["k3", "fix-k3"])
def test_lens_covariances_match_the_monte_carlo_spread(fix_k3):
    """Seeded Monte Carlo (20 noise draws on fixed poses): the formal standard
    deviations match the spread of the estimates; the jackknife's do not
    understate it (they may overstate it: Efron-Stein). With k3 held, for the
    seven parameters left free."""
    rng = np.random.default_rng(5)
    views = _views(rng)
    est, jack, formal = [], [], []
    for _ in range(20):
        cal = calibrate_lens_corners(
            [v + rng.normal(0, 0.1, v.shape) for v in views],
            (640, 480),
            (9, 6),
            fix_k3=fix_k3,
        )
        est.append(cal.parameters)
        jack.append(cal.std() ** 2)
        formal.append(cal.std("formal") ** 2)
    free = slice(0, PARAMETERS.index("k3") if fix_k3 else len(PARAMETERS))
    spread = np.std(est, axis=0, ddof=1)[free]
    r_formal = np.sqrt(np.mean(formal, axis=0))[free] / spread
    r_jack = np.sqrt(np.mean(jack, axis=0))[free] / spread
    # predicted / observed spread over 20 draws: the observed spread's own sampling
    # bounds, inverted. The jackknife may overstate (Efron-Stein), so its upper
    # bound is wider by the jackknife's known excess (up to 1.5x here).
    lo, hi = (1 / b for b in reversed(std_ratio_bounds(len(est))))
    assert np.all([within(r, (lo, hi)) for r in r_formal]), r_formal
    assert np.all([within(r, (lo, 1.5 * hi)) for r in r_jack]), r_jack


def test_lens_calibration_bad_input():
    rng = np.random.default_rng(2)
    views = _views(rng, 4)
    with pytest.raises(InputError, match="at least 4"):
        calibrate_lens_corners(views[:3], (640, 480), (9, 6))
    with pytest.raises(InputError, match="54 finite corners"):
        calibrate_lens_corners([v[:50] for v in views], (640, 480), (9, 6))


def _camera_json(tmp_path, cov=None, names=PARAMETERS, **extra) -> Path:
    data = {
        "camera_matrix": [[700.0, 0, 479.5], [0, 700.0, 269.5], [0, 0, 1]],
        "dist_coeffs": [-0.15, 0, 0, 0, 0],
        "image_size": [960, 540],
        **extra,
    }
    if cov is not None:
        data["covariance"] = {
            "parameters": list(names),
            "matrix": np.asarray(cov).tolist(),
            "dof": 9,
            "method": "test",
        }
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    return path


def test_camera_file_covariance_is_read(tmp_path):
    cov = np.diag([4.0, 1.0, 1.0, 1e-4])
    cf = read_camera_file(_camera_json(tmp_path, cov, ("f", "cx", "cy", "k1")))
    u = cf.uncertainty
    assert u.dof == 9 and u.method == "test"
    assert u.std()[:4] == pytest.approx([2.0, 1.0, 1.0, 0.01])
    assert np.all(u.std()[4:] == 0)
    only_pp = u.restricted(("cx", "cy"))
    assert only_pp.std()[1:3] == pytest.approx([1.0, 1.0]) and only_pp.std()[0] == 0
    # OpenCV's calibrateCameraExtended standard deviations (fx, fy, cx, cy, k...)
    std = read_camera_file(
        _camera_json(
            tmp_path, std_deviations_intrinsics=[0, 0.9, 1.1, 1.2, 0.01, 0.1, 0, 0, 0]
        )
    ).uncertainty
    assert std.std()[:4] == pytest.approx([0.9, 1.1, 1.2, 0.01])
    assert "correlations unknown" in std.method
    assert read_camera_file(_camera_json(tmp_path)).uncertainty is None


@pytest.mark.parametrize(
    ("cov", "names", "match"),
    [
        (np.diag([1.0, -1.0]), ("cx", "cy"), "semi-definite"),
        ([[1.0, 2.0], [2.0, 1.0]], ("cx", "cy"), "semi-definite"),
        (np.eye(3), ("cx", "cy"), "2x2"),
        (np.eye(2), ("cx", "zz"), "parameters"),
        (np.eye(2), ("cx", "cx"), "parameters"),
        ([[1.0, float("nan")], [0.0, 1.0]], ("cx", "cy"), "finite"),
    ],
)
def test_camera_file_bad_covariance(tmp_path, cov, names, match):
    with pytest.raises(InputError, match=match):
        read_camera_file(_camera_json(tmp_path, cov, names))


def test_camera_file_yaml_covariance(tmp_path):
    import cv2

    path = tmp_path / "camera.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K_TRUE)
    fs.write("distortion_coefficients", D_TRUE.reshape(1, 5))
    fs.write("intrinsics_covariance", np.diag(np.arange(1.0, 9.0)))
    fs.write("covariance_dof", 11)
    fs.release()
    u = read_camera_file(path).uncertainty
    assert u.dof == 11 and u.std() == pytest.approx(np.sqrt(np.arange(1.0, 9.0)))


@needs_data
def test_lens_cli_on_the_sample_photos(tmp_path, capsys):
    """``focalgrid lens`` reproduces the photos' reference calibration (README of
    ../shared/data/opencv-left) and writes a camera file with the jackknife
    covariance; ``calibrate --camera-file`` propagates it."""
    out = tmp_path / "cam.json"
    photos = sorted(str(p) for p in DATA.glob("left*.jpg"))
    assert main(["lens", *photos, "--board", "9x6", "-o", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "jackknife" in text and "left02" in text  # its 1.2 px RMS is flagged
    cf = read_camera_file(out)
    assert cf.K[0, 0] == pytest.approx(536.45, abs=0.01)
    assert cf.principal_point == pytest.approx((342.05, 235.98), abs=0.01)
    assert cf.dist == pytest.approx(
        [-0.2659, -0.0414, 0.0020, -0.0003, 0.2419], abs=2e-4
    )
    u = cf.uncertainty
    assert u.dof == 11 and "jackknife over 12 views" in u.method
    formal = np.array(json.loads(out.read_text())["formal_covariance"]["matrix"])
    # OpenCV's own standard deviations (calibrateCameraExtended): f 0.99 px
    assert math.sqrt(formal[0, 0]) == pytest.approx(0.99, abs=0.01)
    # the views disagree more than the formal covariance says (p1: 2.9x)
    assert u.std()[5] > 2 * math.sqrt(formal[5, 5])

    cmd = ["calibrate", str(DATA / "left06.jpg"), "--board", "9x6", "--angle", "90"]
    rc = main([*cmd, "--camera-file", str(out), "--json"])
    got = json.loads(capsys.readouterr().out)
    assert rc == 0 and got["camera_uncertainty"].startswith("jackknife")
    # (since issue 13 the corners' part is the row/column jackknife, larger here)
    assert got["std_camera_px"] > 0 and got["std_lines_px"] > 0
    # (since issue 23 a photo's print carries its default tolerance too)
    assert got["std_pattern_px"] > 0 and got["pattern"]["source"] == "default"
    assert got["std_px"] == pytest.approx(
        math.hypot(got["std_lines_px"], got["std_camera_px"], got["std_pattern_px"]),
        rel=1e-9,
    )
    assert got["ci95_px"][0] <= 536.45 <= got["ci95_px"][1]
    rc = main([*cmd, "--camera-file", str(out), "--json", "--no-camera-uncertainty"])
    exact = json.loads(capsys.readouterr().out)
    assert exact["std_camera_px"] == 0 and exact["camera_uncertainty"] is None
    assert exact["focal_length_px"] == pytest.approx(got["focal_length_px"], abs=1e-9)


@needs_data
def test_principal_point_file_uncertainty_with_estimated_distortion(tmp_path, capsys):
    """``--principal-point FILE`` with a covariance: with k1 estimated (the CLI's
    default for photos) this lens is refused since issue 13 (one view of the
    board does not pin its distortion down), naming what to supply; with the
    distortion given, only the principal point's rows apply and f itself does not
    move."""
    cam = _camera_json(
        tmp_path,
        np.diag([4.0, 1.0, 1.0, 1e-4]),
        ("f", "cx", "cy", "k1"),
        camera_matrix=[[536.45, 0, 342.05], [0, 536.45, 235.98], [0, 0, 1]],
    )
    cmd = ["calibrate", str(DATA / "left08.jpg"), "--board", "9x6", "--angle", "90"]
    assert main([*cmd, "--principal-point", str(cam), "--json"]) == 2
    err = capsys.readouterr().err
    assert "--camera-file" in err and "--distortion" in err
    cmd += ["--distortion", "-0.2659,-0.0414,0.0020,-0.0003,0.2419@536.45"]
    assert main([*cmd, "--principal-point", str(cam), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert main([*cmd, "--principal-point", "342.05,235.98", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert got["distortion_source"] == "given"
    assert got["focal_length_px"] == pytest.approx(plain["focal_length_px"], abs=1e-9)
    # left08's f barely depends on the principal point (about 1 px per px)
    assert 0.1 < got["std_camera_px"] < 5.0
    assert got["std_px"] ** 2 == pytest.approx(
        plain["std_px"] ** 2 + got["std_camera_px"] ** 2, rel=1e-9
    )


def test_lens_cli_bad_input(tmp_path, capsys):
    """Too few photos with a board: exit 2, one line, no file written."""
    import cv2

    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((120, 160), 128, np.uint8))
    out = tmp_path / "cam.json"
    rc = main(["lens", str(blank), str(blank), "-o", str(out), "--quiet"])
    assert rc == 2 and "at least 4" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == [blank]
    rc = main(["lens", str(tmp_path / "missing.png"), "--quiet"])
    assert rc == 2


@needs_data
def test_camera_covariance_propagation_matches_monte_carlo():
    """sigma from the camera file (first order) against a seeded Monte Carlo:
    calibrate one photo with (f, cx, cy, k1..k3) drawn from the covariance."""
    rng = np.random.default_rng(7)
    theta = np.r_[536.45, 342.05, 235.98, -0.2659, -0.0414, 0.0020, -0.0003, 0.2419]
    # a covariance of the size the sample camera's jackknife has, k1-k2-k3 coupled
    sd = np.array([2.2, 1.7, 2.2, 0.02, 0.13, 0.0007, 0.0005, 0.24])
    corr = np.eye(8)
    corr[3, 4] = corr[4, 3] = -0.96
    corr[4, 7] = corr[7, 4] = -0.98
    corr[3, 7] = corr[7, 3] = 0.91
    cov = corr * np.outer(sd, sd)
    cov = cov + 1e-12 * np.eye(8) * np.diag(cov)  # keep it positive definite

    def run(t, unc=None):
        return calibrate(
            DATA / "left08.jpg",
            CalibrationOptions(
                angle_deg=90.0,
                principal_point=(t[1], t[2]),
                detection=DetectionOptions(target="checkerboard", board=(9, 6)),
                lens=LensOptions(
                    distortion=Distortion(*t[3:], reference_focal_px=t[0]),
                    camera_uncertainty=unc,
                ),
            ),
        )

    first = run(theta, CameraUncertainty(cov, 11.0, "test"))
    draws = rng.multivariate_normal(theta, cov, size=80)
    f = np.array([run(t).focal_length_px for t in draws])
    mc = float(np.std(f, ddof=1))
    # 80 draws: the observed spread's sampling bounds, plus 10 % for the first-order
    # propagation of a k1-k2-k3 covariance with -0.98 correlations
    ratio = first.std_camera_px / mc
    lo, hi = (1 / b for b in reversed(std_ratio_bounds(len(f))))
    assert within(ratio, (lo, hi), allowance=0.10), (first.std_camera_px, mc)
    # Welch-Satterthwaite over the lines' part and the file's 11 dof
    plain = run(theta)
    a, b = plain.std_px**2, first.std_camera_px**2
    assert first.std_lines_px == pytest.approx(plain.std_px, rel=1e-12)
    assert first.dof == pytest.approx((a + b) ** 2 / (a * a / plain.dof + b * b / 11))
