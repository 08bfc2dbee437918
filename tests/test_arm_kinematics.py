import numpy as np
import pytest

from quadtrack.errors import ModelError
from quadtrack.geometry import exp_so3
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import ArmDescription, kinova_j2n6s300_links


@pytest.fixture
def arm() -> ArmKinematics:
    return ArmKinematics(ArmDescription())


def test_link_lengths_are_kinovas_for_any_pose(arm, rng):
    # In classical DH the upper arm spans a2 = D2 and the shoulder height is D1, whatever q.
    for _ in range(5):
        frames = arm.frames(rng.uniform(-3, 3, 6))
        assert np.isclose(np.linalg.norm(frames[2][:3, 3] - frames[1][:3, 3]), 0.41)
        assert np.isclose(frames[1][2, 3], 0.2755)
        assert np.isclose(np.linalg.norm(frames[3][:3, 3] - frames[2][:3, 3]), 0.0098)


def test_ready_pose_reaches_forward_with_gripper_forward(arm):
    p, R = arm.forward(np.array(ArmDescription().ready_pose))
    np.testing.assert_allclose(p, [0.60, 0.0, 0.08], atol=2e-4)
    np.testing.assert_allclose(R[:, 2], [1.0, 0.0, 0.0], atol=1e-3)  # approach axis along S +x


def test_jacobian_matches_finite_differences(arm, rng):
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        q[1], q[2] = rng.uniform(1.0, 5.0), rng.uniform(0.5, 5.5)
        J = arm.jacobian(q)
        p0, R0 = arm.forward(q)
        h = 1e-6
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            p1, R1 = arm.forward(q + dq)
            np.testing.assert_allclose((p1 - p0) / h, J[:3, i], atol=1e-5)
            # angular velocity: R1 = exp([w h]) R0
            W = (R1 @ R0.T - R0 @ R1.T) / (2 * h)
            np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], J[3:, i], atol=1e-5)


def test_forward_batch_matches_forward(arm, rng):
    Q = rng.uniform(-3, 3, size=(7, 6))
    batch = arm.forward_batch(Q)
    for k in range(len(Q)):
        np.testing.assert_allclose(batch[k], arm.forward(Q[k])[0], atol=1e-12)


def test_clamp_respects_kinova_limits(arm):
    q = arm.clamp(np.array([10.0, 0.0, 7.0, 0.0, 0.0, 0.0]))
    assert q[0] == 10.0  # continuous joint
    assert np.isclose(q[1], np.radians(47)) and np.isclose(q[2], np.radians(341))


def test_bad_arm_parameters_are_typed_errors():
    with pytest.raises(ModelError, match="D2"):
        kinova_j2n6s300_links(D2=0.0)
    with pytest.raises(ModelError, match="ready_pose"):
        ArmDescription(ready_pose=(0.0, 1.0))
    with pytest.raises(ModelError, match="shape"):
        ArmKinematics(ArmDescription()).forward(np.zeros(5))


def test_exp_so3_consistency_with_jacobian_rotation(arm):
    q = np.array(ArmDescription().ready_pose)
    J = arm.jacobian(q)
    _, R0 = arm.forward(q)
    qd = np.array([0.1, -0.2, 0.3, 0.1, 0.2, -0.1])
    h = 1e-7
    _, R1 = arm.forward(q + h * qd)
    np.testing.assert_allclose(R1, exp_so3(h * J[3:] @ qd) @ R0, atol=1e-9)
