"""Any mount: the arm base S in any orientation on the trunk.  The same arm turned on its mount, with its
first joint's placement turned back so the end effector sits at the same point of the body, must give
the servo the same goal (virtual features) — the arm-base offsets are the upright target's layout, not
vectors fixed to S."""

import dataclasses
import math

import numpy as np
import pytest

from quadtrack.geometry import euler_zyx_to_matrix, matrix_to_quat, quat_to_matrix
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.catalog import default_robot
from quadtrack.robot.model_reading import controller_description
from quadtrack.servo.virtual_camera import VirtualCamera, VirtualPointsConfig


def _remounted(arm, rpy):
    """``arm`` with S turned by ``rpy`` (roll, pitch, yaw) on the trunk and its chain re-expressed in it."""
    R = euler_zyx_to_matrix(rpy[2], rpy[1], rpy[0])
    chain = arm.serial_chain
    first = chain.joints[0]
    R0 = quat_to_matrix(np.asarray(first.quat, float))
    j0 = dataclasses.replace(first, pos=tuple(float(v) for v in R.T @ np.asarray(first.pos)),
                             quat=tuple(float(v) for v in matrix_to_quat(R.T @ R0)))
    chain = dataclasses.replace(chain, joints=(j0, *chain.joints[1:]))
    return dataclasses.replace(arm, links=(), chain=chain, mount_rpy=tuple(float(v) for v in rpy))


@pytest.fixture(scope="module")
def desc():
    return controller_description(default_robot())


@pytest.mark.parametrize("rpy", [(0.0, math.pi / 2, 0.0), (0.0, 0.0, math.pi / 2), (0.4, -0.7, 2.5)],
                         ids=["pitched 90 deg", "yawed 90 deg", "oblique"])
@pytest.mark.parametrize("frame", ["arm_base", "end_effector"])
def test_the_servo_goal_does_not_move_with_the_mount(desc, rpy, frame):
    arm = _remounted(desc.arm, rpy)
    base, turned = ArmKinematics(desc.arm), ArmKinematics(arm)
    config = VirtualPointsConfig(frame=frame)
    a, b = VirtualCamera(base, desc.camera, config), VirtualCamera(turned, desc.camera, config)
    rng = np.random.default_rng(3)
    q0 = np.array(desc.arm.ready_pose)
    for k in range(5):
        q = q0 + (0 if k == 0 else rng.normal(0, 0.2, q0.shape))
        # the same end-effector pose in B
        p_a, R_a = base.forward(q)
        p_b, R_b = turned.forward(q)
        np.testing.assert_allclose(base.R_B_S @ p_a + base.t_B_S, turned.R_B_S @ p_b + turned.t_B_S, atol=1e-12)
        np.testing.assert_allclose(base.R_B_S @ R_a, turned.R_B_S @ R_b, atol=1e-12)
        R_I_B = euler_zyx_to_matrix(0.3, 0.05 * k, -0.04 * k)
        fa, fb = a.features(q, R_I_B), b.features(q, R_I_B)
        np.testing.assert_allclose(fb.h_t, fa.h_t, atol=1e-12)
        np.testing.assert_allclose(fb.L_t, fa.L_t, atol=1e-10)
        np.testing.assert_allclose(fb.A, fa.A, atol=1e-10)  # the same image motion per joint rate
        np.testing.assert_allclose(b.points_camera(q), a.points_camera(q), atol=1e-12)
        ga, gb = a.features(q, R_I_B, reference_pitch=0.2), b.features(q, R_I_B, reference_pitch=0.2)
        np.testing.assert_allclose(gb.h_t, ga.h_t, atol=1e-12)
