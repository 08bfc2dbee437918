"""eq:desired_traj: the law makes e decrease through eq:error_dot; gating and limits."""

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.geometry import euler_zyx_to_matrix
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.servo.reference_law import ReferenceLaw, ReferenceLawConfig, damped_pinv
from quadtrack.servo.virtual_camera import VirtualCamera


@pytest.fixture
def setup():
    robot = RobotDescription()
    vc = VirtualCamera(ArmKinematics(robot.arm), robot.camera)
    q = np.array(robot.arm.ready_pose)
    R_I_B = euler_zyx_to_matrix(0.0, 0.03, -0.02)
    return vc, q, R_I_B, vc.features(q, R_I_B)


def test_arm_law_reduces_the_error(setup):
    vc, q, R_I_B, f = setup
    law = ReferenceLaw(ReferenceLawConfig(damping=1e-6, null_space_gain=0.0))
    e = np.array([0.01, -0.02, 0.005])
    qdot = law.arm_velocity(e, f.A, q, q, active=True)
    # e_dot from the arm alone is -A qdot (eq:error_dot) = -k_a e: every component shrinks.
    np.testing.assert_allclose(f.A @ qdot, law.config.k_a * e, atol=1e-8)


def test_null_space_pull_leaves_the_task_unchanged(setup):
    vc, q, R_I_B, f = setup
    e = np.array([0.01, 0.0, -0.01])
    law0 = ReferenceLaw(ReferenceLawConfig(damping=1e-7, null_space_gain=0.0))
    law1 = ReferenceLaw(ReferenceLawConfig(damping=1e-7, null_space_gain=1.0))
    q_away = q + 0.1
    np.testing.assert_allclose(f.A @ law0.arm_velocity(e, f.A, q_away, q, True),
                               f.A @ law1.arm_velocity(e, f.A, q_away, q, True), atol=1e-6)


def test_body_law_closes_the_loop_with_feedforward(setup):
    vc, q, R_I_B, f = setup
    law = ReferenceLaw(ReferenceLawConfig(compensate_body_rotation=False, zero_vertical=False))
    R_I_C = R_I_B @ vc.R_B_C
    e = np.array([0.02, 0.01, -0.01])
    v_T = np.array([0.3, 0.0, 0.0])
    v = law.body_velocity(e, v_T, np.linalg.solve(f.L_t, e), R_I_C, R_I_B, np.zeros(3), vc.t_B_c)
    # with L_o = L_t the camera-frame velocity gives e_dot = -L_t (v_c - v_T) = -k_b e
    v_c = R_I_C.T @ v
    np.testing.assert_allclose(-f.L_t @ (v_c - v_T), -law.config.k_b * e, atol=1e-12)


def test_body_velocity_is_horizontal_and_capped(setup):
    vc, q, R_I_B, f = setup
    law = ReferenceLaw(ReferenceLawConfig(max_body_speed=0.5))
    R_I_C = R_I_B @ vc.R_B_C
    e = np.array([0.0, 0.0, 0.5])
    v = law.body_velocity(e, np.array([2.0, 0, 0]), np.linalg.solve(f.L_t, e), R_I_C, R_I_B,
                          np.array([0.3, -0.2, 0.1]), vc.t_B_c)
    assert v[2] == 0.0 and np.linalg.norm(v) <= 0.5 + 1e-12


def test_arm_engages_only_near_the_target_with_hysteresis(setup):
    vc, q, R_I_B, f = setup
    law = ReferenceLaw(ReferenceLawConfig(arm_engage_distance=0.1, hysteresis=1.5))
    R_I_C = R_I_B @ vc.R_B_C
    far = f.L_t @ (R_I_C.T @ np.array([0.3, 0.0, 0.0]))
    mid = f.L_t @ (R_I_C.T @ np.array([0.12, 0.0, 0.0]))
    near = f.L_t @ (R_I_C.T @ np.array([0.05, 0.0, 0.0]))
    args = (np.zeros(3), f.L_t, f.A, R_I_C, R_I_B, np.zeros(3), vc.t_B_c, q, q)
    assert not law.compute(far, *args, 0.6).arm_active
    assert not law.compute(mid, *args, 0.6).arm_active
    assert law.compute(near, *args, 0.6).arm_active
    assert law.compute(mid, *args, 0.6).arm_active  # stays on inside the hysteresis band
    assert not law.compute(far, *args, 0.6).arm_active
    assert not law.compute(near, *args, 5.0).arm_active  # end effector beyond the reach
    idle = law.arm_velocity(near, f.A, q + 0.2, q, active=False)
    assert np.all(idle < 0)  # returns to the ready pose


def test_damped_pinv_is_pinv_without_damping(rng):
    A = rng.normal(size=(3, 6))
    np.testing.assert_allclose(damped_pinv(A, 0.0), np.linalg.pinv(A), atol=1e-10)


@pytest.mark.parametrize("bad", [dict(k_b=0.0), dict(body_gain_form="pid"), dict(hysteresis=0.5), dict(damping=-1)])
def test_bad_law_config(bad):
    with pytest.raises(ConfigError):
        ReferenceLawConfig(**bad)
