import numpy as np
import pytest

from quadtrack.geometry import (
    camera_rotation_in_body,
    euler_zyx_to_matrix,
    exp_so3,
    inv3,
    matrix_to_euler_zyx,
    matrix_to_quat,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
    skew,
    yaw_only,
)


def test_skew_is_cross_product(rng):
    for _ in range(10):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_allclose(skew(a).T, -skew(a))


def test_elementary_rotations_are_right_handed():
    np.testing.assert_allclose(rot_z(np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rot_x(np.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(rot_y(np.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-15)


def test_euler_zyx_round_trip(rng):
    for _ in range(50):
        ypr = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        R = euler_zyx_to_matrix(*ypr)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(matrix_to_euler_zyx(R), ypr, atol=1e-10)
        np.testing.assert_allclose(yaw_only(R), rot_z(ypr[0]), atol=1e-12)


def test_quaternion_round_trip_matches_rodrigues(rng):
    for _ in range(50):
        w = rng.normal(size=3)
        R = exp_so3(w)
        q = matrix_to_quat(R)
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-12)
        angle = np.linalg.norm(w)
        np.testing.assert_allclose(abs(q[0]), abs(np.cos(angle / 2)), atol=1e-12)


def test_inv3_matches_numpy(rng):
    for _ in range(20):
        M = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        np.testing.assert_allclose(inv3(M), np.linalg.inv(M), rtol=1e-10, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        inv3(np.zeros((3, 3)))


def test_camera_axes_follow_opencv():
    R_B_C = camera_rotation_in_body(np.radians(20))
    np.testing.assert_allclose(R_B_C.T @ R_B_C, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(R_B_C), 1.0)
    x_c, y_c, z_c = R_B_C.T
    assert z_c[0] > 0.9 and z_c[2] < 0  # looks forward and down
    np.testing.assert_allclose(x_c, [0, -1, 0], atol=1e-15)  # image right is body -y
    assert y_c[2] < -0.9  # image down is mostly body -z
