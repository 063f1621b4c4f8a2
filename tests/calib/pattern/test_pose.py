"""calib/pattern/pose.py: the standard pose is a proper rigid motion that tilts the
plate by β about the camera's x axis, its origin on the optical axis at the
distance, its normal toward the camera and its y axis receding up the slope."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from focalgrid.calib.pattern.pose import pose_matrix


@given(
    beta=st.floats(min_value=0.0, max_value=89.0),
    distance=st.floats(min_value=10.0, max_value=1e4),
)
def test_the_pose_is_a_rotation_and_the_origin_is_on_the_axis(beta, distance):
    T = pose_matrix(math.radians(beta), distance)
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(T[:3, 3], [0.0, 0.0, distance])
    assert np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])


def test_the_tilt_is_beta_about_the_camera_x_axis():
    beta = math.radians(49.1)
    T = pose_matrix(beta, 500.0)
    x, y, n = T[:3, 0], T[:3, 1], T[:3, 2]
    assert np.allclose(x, [1.0, 0.0, 0.0])  # the tilt axis is the camera's x
    # the normal points back toward the camera and makes β with the optical axis
    assert n[2] < 0 and math.acos(-n[2]) == pytest.approx(beta, abs=1e-12)
    # up the slope (plate +y) is up in the image (camera -y) and farther away
    assert y[1] < 0 and y[2] > 0
    p = T @ np.array([0.0, 100.0, 0.0, 1.0])
    assert p[2] > 500.0


def test_beta_zero_faces_the_camera():
    T = pose_matrix(0.0, 300.0)
    assert np.allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]))
