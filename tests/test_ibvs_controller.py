"""The servo's virtual-camera switch: the paper's ``C'`` against the real, trotting camera frame."""

import dataclasses

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import build_controller
from quadtrack.geometry import euler_zyx_to_matrix
from quadtrack.servo.ibvs_controller import BaseState, IbvsConfig

PIXELS = np.array([[290.0, 190.0], [350.0, 192.0], [348.0, 250.0], [292.0, 248.0]])


def _pair(robot):
    config = RunConfig(scenario="static", observer="sto")
    off = dataclasses.replace(config, ibvs=dataclasses.replace(config.ibvs, virtual_camera=False))
    return build_controller(robot, config), build_controller(robot, off)


def _step(controller, robot, R_I_B, reference_pitch=0.0):
    base = BaseState(R_I_B=R_I_B, omega_B=np.array([0.05, -0.1, 0.02]), v_B=np.array([0.2, 0.0, 0.0]))
    return controller.step(0.0, 1 / 30, PIXELS, base, np.array(robot.arm.ready_pose), reference_pitch)


def test_without_roll_and_pitch_the_two_modes_agree(robot):
    with_vc, without = _pair(robot)
    R_I_B = euler_zyx_to_matrix(0.7, 0.0, 0.0)  # yaw only: C' is C
    a, b = _step(with_vc, robot, R_I_B), _step(without, robot, R_I_B)
    for name in ("e", "h_o", "h_t", "L_t", "v_T_hat_c"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.command.v_B, b.command.v_B, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.command.q_arm_dot, b.command.q_arm_dot, rtol=0, atol=1e-12)


def test_with_roll_and_pitch_only_the_virtual_camera_removes_them(robot):
    with_vc, without = _pair(robot)
    roll, pitch = 0.08, -0.05
    R_I_B = euler_zyx_to_matrix(0.4, pitch, roll)
    a, b = _step(with_vc, robot, R_I_B), _step(without, robot, R_I_B)
    q = np.array(robot.arm.ready_pose)
    # without: the virtual points as the real camera sees them (oracle from the raw points Q_ti)
    Q = with_vc.virtual.points_camera(q)
    s = Q / np.linalg.norm(Q, axis=1, keepdims=True)
    np.testing.assert_allclose(b.h_t, s.mean(axis=0), rtol=0, atol=1e-14)
    L = sum((np.eye(3) - np.outer(si, si)) / np.linalg.norm(Qi) for si, Qi in zip(s, Q, strict=True)) / len(Q)
    np.testing.assert_allclose(b.L_t, L, rtol=0, atol=1e-13)
    # with: the same points turned by R_C'_C^T (eq:visual_manipulator), which is a rotation by the
    # base's roll-pitch, so h_t moves by that angle and L_t is its congruent transform
    R = with_vc.virtual.R_Cp_C(R_I_B)
    np.testing.assert_allclose(a.h_t, R.T @ b.h_t, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.L_t, R.T @ b.L_t @ R, rtol=0, atol=1e-13)
    tilt = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    # the angle of Ry(pitch) Rx(roll): 1 + 2 cos(tilt) = cos p + cos r + cos p cos r
    cp, cr = np.cos(pitch), np.cos(roll)
    assert tilt == pytest.approx(np.arccos((cp + cr + cp * cr - 1) / 2), abs=1e-12)
    np.testing.assert_array_equal(a.h_o, b.h_o)  # the target's rays are the image's in both modes
    np.testing.assert_allclose(a.e - b.e, b.h_t - a.h_t, rtol=0, atol=1e-15)
    assert np.linalg.norm(a.e - b.e) > 0.4 * tilt  # h_t is not near the tilt axis: e moves by about the tilt
    assert not np.allclose(a.command.v_B, b.command.v_B, atol=1e-3)


def test_a_commanded_pitch_is_not_removed_twice(robot):
    """With a commanded body pitch and the base exactly at it, the two modes agree: the virtual
    camera removes nothing then, and without it the commanded pitch still turns the layout."""
    with_vc, without = _pair(robot)
    R_I_B = euler_zyx_to_matrix(-0.3, 0.12, 0.0)
    a, b = _step(with_vc, robot, R_I_B, 0.12), _step(without, robot, R_I_B, 0.12)
    np.testing.assert_allclose(a.h_t, b.h_t, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.command.v_B, b.command.v_B, rtol=0, atol=1e-10)


def test_the_switch_is_typed():
    with pytest.raises(ConfigError, match="ibvs.virtual_camera"):
        IbvsConfig(virtual_camera="no")
