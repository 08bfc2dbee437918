"""Finite-difference checks of eq:ht_dot and eq:error_dot, and the meaning of the virtual camera."""

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.geometry import euler_zyx_to_matrix, skew
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.servo.virtual_camera import VirtualCamera, VirtualPointsConfig
from quadtrack.vision.spherical_features import centroid, interaction_matrix, spherical_projection


def _attitude(t, yaw_rate=0.0):
    """Base attitude R_I_B(t) and body angular velocity (body frame) for a smooth roll/pitch motion."""
    roll, pitch, yaw = 0.05 + 0.4 * t, -0.03 + 0.7 * t, 0.2 + yaw_rate * t
    return euler_zyx_to_matrix(yaw, pitch, roll)


def _omega_body(t, yaw_rate=0.0, h=1e-6):
    Rp, Rm, R = _attitude(t + h, yaw_rate), _attitude(t - h, yaw_rate), _attitude(t, yaw_rate)
    W = R.T @ (Rp - Rm) / (2 * h)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


@pytest.mark.parametrize("frame", ["arm_base", "end_effector"])
@pytest.mark.parametrize("yaw_rate", [0.0, 0.6])
def test_ht_rate_matches_finite_difference(frame, yaw_rate):
    robot = RobotDescription()
    vc = VirtualCamera(ArmKinematics(robot.arm), robot.camera, VirtualPointsConfig(frame=frame))
    q0 = np.array(robot.arm.ready_pose)
    qdot = np.array([0.2, -0.3, 0.4, 0.5, -0.2, 0.3])
    h = 1e-6
    hp = vc.features(q0 + h * qdot, _attitude(h, yaw_rate)).h_t
    hm = vc.features(q0 - h * qdot, _attitude(-h, yaw_rate)).h_t
    omega_c = vc.R_B_C.T @ _omega_body(0.0, yaw_rate)
    analytic = vc.ht_rate(q0, qdot, _attitude(0.0, yaw_rate), omega_c, yaw_rate=yaw_rate)
    np.testing.assert_allclose(analytic, (hp - hm) / (2 * h), atol=1e-7)


def test_arm_interaction_matches_finite_difference_columnwise():
    robot = RobotDescription()
    vc = VirtualCamera(ArmKinematics(robot.arm), robot.camera, VirtualPointsConfig(frame="end_effector"))
    q0 = np.array(robot.arm.ready_pose)
    R = _attitude(0.0)
    A = vc.features(q0, R).A
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = 1e-6
        col = (vc.features(q0 + dq, R).h_t - vc.features(q0 - dq, R).h_t) / 2e-6
        np.testing.assert_allclose(A[:, i], col, atol=1e-7)


def test_virtual_points_are_where_a_level_base_would_put_them():
    robot = RobotDescription()
    vc = VirtualCamera(ArmKinematics(robot.arm), robot.camera)
    q = np.array(robot.arm.ready_pose)
    yaw = 0.3
    level = vc.features(q, euler_zyx_to_matrix(yaw, 0.0, 0.0))
    tilted_R = euler_zyx_to_matrix(yaw, 0.08, -0.06)
    tilted = vc.features(q, tilted_R)
    # World directions of the virtual points do not depend on roll and pitch.
    np.testing.assert_allclose(euler_zyx_to_matrix(yaw, 0, 0) @ vc.R_B_C @ level.Q_prime.T,
                               tilted_R @ vc.R_B_C @ tilted.Q_prime.T, atol=1e-12)
    # L_t is the interaction matrix of the virtual points (eq:ht) and is positive definite.
    np.testing.assert_allclose(tilted.L_t, interaction_matrix(tilted.Q_prime), atol=1e-12)
    np.testing.assert_allclose(tilted.h_t, centroid(spherical_projection(tilted.Q_prime)), atol=1e-12)
    assert np.linalg.eigvalsh(tilted.L_t).min() > 0


def test_error_rate_matches_finite_difference(rng):
    """eq:error_dot: e_dot = -[Omega]x e - L_o (v_c - v_T) - (arm term), the arm term being -h_t's."""
    robot = RobotDescription()
    vc = VirtualCamera(ArmKinematics(robot.arm), robot.camera)
    q0 = np.array(robot.arm.ready_pose)
    qdot = rng.normal(size=6) * 0.3
    P = np.array([[1.0, 0.1, 0.4], [1.0, -0.1, 0.4], [1.0, -0.1, 0.2], [1.0, 0.1, 0.2]])  # world
    v_T = np.array([0.3, -0.1, 0.05])
    v_B = np.array([0.2, 0.05, 0.0])  # base velocity, world
    p_B0 = np.array([0.0, 0.0, 0.4])

    def e_at(t):
        R_I_B = _attitude(t)
        p_B = p_B0 + v_B * t
        p_c = p_B + R_I_B @ vc.t_B_c
        R_I_C = R_I_B @ vc.R_B_C
        Q_o = (P + v_T * t - p_c) @ R_I_C
        return centroid(spherical_projection(Q_o)) - vc.features(q0 + qdot * t, R_I_B).h_t

    h = 1e-6
    numeric = (e_at(h) - e_at(-h)) / (2 * h)
    R_I_B = _attitude(0.0)
    R_I_C = R_I_B @ vc.R_B_C
    omega_B = _omega_body(0.0)
    omega_c = vc.R_B_C.T @ omega_B
    v_c = R_I_C.T @ (v_B + R_I_B @ np.cross(omega_B, vc.t_B_c))
    Q_o = (P - p_B0 - R_I_B @ vc.t_B_c) @ R_I_C
    L_o = interaction_matrix(Q_o)
    f = vc.features(q0, R_I_B)
    e = centroid(spherical_projection(Q_o)) - f.h_t
    analytic = -skew(omega_c) @ e - L_o @ (v_c - R_I_C.T @ v_T) - f.A @ qdot
    np.testing.assert_allclose(analytic, numeric, atol=1e-7)


def test_bad_virtual_point_config():
    with pytest.raises(ConfigError, match="offsets"):
        VirtualPointsConfig(offsets=((0.0, 0.0, 0.1),))
    with pytest.raises(ConfigError, match="frame"):
        VirtualPointsConfig(frame="wrist")
