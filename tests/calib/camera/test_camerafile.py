"""calib/camera/camerafile.py: a camera file's covariance (restricted to some
parameters, combined with another's, its standard deviations), the calibrated
camera model's validation, and the models built from a calibration, a lens
calibration and a camera file."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import t as student_t

from focalgrid.calib.camera.camerafile import (
    PARAMETERS,
    CameraFile,
    CameraModel,
    CameraUncertainty,
)
from focalgrid.calib.camera.distortion import Distortion
from focalgrid.calib.core.errors import InputError

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])


def _cov(seed: int = 0) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(len(PARAMETERS), 12))
    return a @ a.T / 12


def test_std_is_the_root_of_the_diagonal_clipped_at_zero():
    cov = np.diag([4.0, 0.25, -1e-18, 0, 0, 0, 0, 9.0])
    assert CameraUncertainty(cov).std().tolist() == [2, 0.5, 0, 0, 0, 0, 0, 3]


def test_restricted_keeps_only_the_named_block():
    cov = _cov()
    names = ("cx", "cy", "k1")
    r = CameraUncertainty(cov, 11.0, "jackknife").restricted(names)
    idx = [PARAMETERS.index(n) for n in names]
    expected = np.zeros_like(cov)
    expected[np.ix_(idx, idx)] = cov[np.ix_(idx, idx)]
    np.testing.assert_array_equal(r.cov, expected)
    assert (r.dof, r.method) == (11.0, "jackknife")
    assert CameraUncertainty(cov).restricted(()).is_zero


def test_combined_adds_as_independent():
    a = CameraUncertainty(_cov(1), 11.0, "views").restricted(("f",))
    b = CameraUncertainty(_cov(2), 5.0, "file").restricted(("cx", "cy"))
    c = a.combined(b)
    np.testing.assert_array_equal(c.cov, a.cov + b.cov)
    assert c.dof == 5.0 and c.method == "views; file"
    assert a.combined(None) is a
    assert CameraUncertainty(np.zeros((8, 8))).combined(b).method == "file"


def test_is_zero():
    assert CameraUncertainty(np.zeros((8, 8))).is_zero
    off_diagonal = np.zeros((8, 8))
    off_diagonal[0, 1] = off_diagonal[1, 0] = 1.0
    assert CameraUncertainty(off_diagonal).is_zero
    assert not CameraUncertainty(np.diag([0, 0, 0, 1e-12, 0, 0, 0, 0])).is_zero


def test_model_normalises_its_fields():
    m = CameraModel(K.ravel().tolist(), dist=[0.1, -0.2], image_size=(640.0, 480.0))
    assert m.K.shape == (3, 3) and m.K.dtype == float
    assert m.dist.tolist() == [0.1, -0.2, 0.0, 0.0, 0.0]
    assert m.image_size == (640, 480) and type(m.image_size[0]) is int
    assert (m.fx, m.fy, m.cx, m.cy) == (800.0, 800.0, 320.0, 240.0)
    assert m.std_px is None
    long = CameraModel(K, dist=np.arange(1.0, 9.0))
    assert long.dist.tolist() == [1, 2, 3, 4, 5]
    assert CameraModel(K).coefficients.tolist() == [0.0] * 5


@pytest.mark.parametrize(
    "kw",
    [
        {"K": np.diag([0.0, 800.0, 1.0])},
        {"K": np.diag([800.0, -1.0, 1.0])},
        {"K": np.diag([math.nan, 800.0, 1.0])},
        {"K": K, "estimated": ("f", "k9")},
    ],
)
def test_model_refuses(kw):
    with pytest.raises(InputError):
        CameraModel(**kw)


def test_a_format_that_needs_the_size():
    with pytest.raises(InputError, match="colmap needs the image size"):
        CameraModel(K).size("colmap")
    assert CameraModel(K, image_size=(640, 480)).size("colmap") == (640, 480)


def test_from_lens_interval_is_student_t():
    cov = _cov(3)
    lens = SimpleNamespace(
        views=list(range(12)),
        covariance=cov,
        camera_matrix=K,
        dist_coeffs=np.array([-0.1, 0.01, 0.0, 0.0, 0.0]),
        image_size=(640, 480),
    )
    m = CameraModel.from_lens(lens, confidence=0.9)
    s = math.sqrt(cov[0, 0])
    t = student_t.ppf(0.95, 11)
    assert m.interval_px == pytest.approx((800 - t * s, 800 + t * s), rel=1e-12)
    assert m.std_px == pytest.approx(s)
    assert m.uncertainty.dof == 11 and m.estimated == PARAMETERS
    assert m.confidence == 0.9 and m.source == "focalgrid lens"


def _calibration(distortion) -> SimpleNamespace:
    return SimpleNamespace(
        focal_length_px=900.0,
        principal_point_px=(321.0, 239.0),
        std_px=1.5,
        distortion=distortion,
        dof=40.0,
        image_size=(640, 480),
        ci_px=(897.0, 903.0),
        confidence=0.95,
        sensor_width_mm=None,
    )


def test_from_calibration_of_a_pinhole():
    m = CameraModel.from_calibration(_calibration(None))
    assert m.K.tolist() == [[900, 0, 321], [0, 900, 239], [0, 0, 1]]
    assert m.dist is None and m.estimated == ("f",)
    expected = np.zeros((8, 8))
    expected[0, 0] = 1.5**2
    np.testing.assert_array_equal(m.uncertainty.cov, expected)
    assert m.interval_px == (897.0, 903.0) and m.uncertainty.dof == 40.0


def test_from_calibration_carries_a_given_distortions_covariance():
    """The distortion given at f_ref = 800 is re-expressed at f = 900; its camera
    file's covariance goes through the same (linear) map, J C J^T, with J found
    from the re-expression itself."""
    given = Distortion(-0.2, 0.05, 0.001, -0.002, 0.01, reference_focal_px=800.0)
    file_cov = _cov(4)
    m = CameraModel.from_calibration(
        _calibration(given), camera_uncertainty=CameraUncertainty(file_cov, 11.0)
    )
    np.testing.assert_allclose(
        m.dist, given.with_reference_focal(900.0).coefficients, rtol=1e-15
    )
    J = np.column_stack(
        [
            Distortion(*e, reference_focal_px=800.0)
            .with_reference_focal(900.0)
            .coefficients
            for e in np.eye(5)
        ]
    )
    np.testing.assert_allclose(
        m.uncertainty.cov[3:, 3:], J @ file_cov[3:, 3:] @ J.T, rtol=1e-12
    )
    np.testing.assert_array_equal(m.uncertainty.cov[1:3, 1:3], file_cov[1:3, 1:3])
    assert m.uncertainty.cov[0, 0] == 1.5**2
    assert m.uncertainty.cov[0, 1:].tolist() == [0.0] * 7  # not carried
    assert m.estimated == ("f",)


def test_from_calibration_of_an_estimated_distortion():
    est = Distortion(-0.1, std=(0.01, 0.0, 0.0, 0.0, 0.0), reference_focal_px=900.0)
    m = CameraModel.from_calibration(_calibration(est))
    assert m.estimated == ("f", "k1")
    assert m.uncertainty.cov[3, 3] == pytest.approx(1e-4)


def test_camera_file_round_trip():
    unc = CameraUncertainty(_cov(5), 7.0)
    cf = CameraFile(K, np.array([0.1, 0, 0, 0, 0]), (640, 480), unc, division=True)
    m = CameraModel.from_camera_file(cf, source="x.yml")
    assert m.division and m.source == "x.yml" and m.uncertainty is unc
    back = m.camera_file()
    np.testing.assert_array_equal(back.K, K)
    np.testing.assert_array_equal(back.dist, cf.dist)
    assert back.image_size == (640, 480) and back.division
    assert back.principal_point == (320.0, 240.0)
    back.K[0, 0] = 1.0  # a copy: the model is not changed through it
    assert m.fx == 800.0
