import numpy as np
import pytest

from quadtrack.errors import ModelError
from quadtrack.geometry import exp_so3, matrix_to_quat
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import ArmDescription, ChainJoint, SerialChain, kinova_j2n6s300_links


def dh_oracle(links, q):
    """Classical DH, written here independently: frames 0..n and the geometric Jacobian."""
    T, frames = np.eye(4), [np.eye(4)]
    for link, qi in zip(links, q, strict=True):
        th = link.sign * qi + link.theta_offset
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(link.alpha), np.sin(link.alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, link.a * ct], [st, ct * ca, -ct * sa, link.a * st],
                          [0, sa, ca, link.d], [0, 0, 0, 1.0]])
        frames.append(T)
    p_e = frames[-1][:3, 3]
    J = np.zeros((6, len(links)))
    for i, link in enumerate(links):
        z = link.sign * frames[i][:3, 2]
        J[:3, i], J[3:, i] = np.cross(z, p_e - frames[i][:3, 3]), z
    return frames, J


def random_chain(rng, dof=5) -> ArmDescription:
    """A chain no DH table writes: tilted joint frames, oblique axes, hinges off the frame origin."""
    def unit(v):
        return tuple(float(x) for x in v / np.linalg.norm(v))

    joints = tuple(ChainJoint(pos=tuple(rng.uniform(-0.2, 0.2, 3)), quat=unit(rng.normal(size=4)),
                              axis=unit(rng.normal(size=3)), pivot=tuple(rng.uniform(-0.05, 0.05, 3)))
                   for _ in range(dof))
    chain = SerialChain(joints, ee_pos=tuple(rng.uniform(-0.1, 0.1, 3)), ee_quat=unit(rng.normal(size=4)))
    return ArmDescription(links=(), chain=chain, ready_pose=(0.0,) * dof, folded_pose=(0.0,) * dof)


def test_chain_equals_the_dh_oracle(arm, rng):
    links = ArmDescription().links
    for _ in range(20):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        frames, J_ref = dh_oracle(links, q)
        p, R, J = arm.forward_jacobian(q)
        np.testing.assert_allclose(p, frames[-1][:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(R, frames[-1][:3, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
        chain_frames = arm.frames(q)
        for i in range(7):  # joint frames sit at the DH origins, with the DH z axes
            np.testing.assert_allclose(chain_frames[i][:3, 3], frames[i][:3, 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(chain_frames[i][:3, 2], frames[i][:3, 2], rtol=0, atol=1e-12)


def _fd_check(kin, q, h=1e-6, atol=1e-6):
    J = kin.jacobian(q)
    for i in range(kin.dof):
        dq = np.zeros(kin.dof)
        dq[i] = h
        (p1, R1), (p0, R0) = kin.forward(q + dq), kin.forward(q - dq)
        np.testing.assert_allclose((p1 - p0) / (2 * h), J[:3, i], rtol=0, atol=atol)
        W = (R1 @ R0.T - R0 @ R1.T) / (4 * h)  # R1 = exp([w 2h]) R0
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], J[3:, i], rtol=0, atol=atol)


def test_general_chain_jacobian_matches_finite_differences(rng):
    for _ in range(5):
        kin = ArmKinematics(random_chain(rng))
        for _ in range(4):
            _fd_check(kin, rng.uniform(-np.pi, np.pi, kin.dof), atol=1e-8)


def test_general_chain_hinge_turns_about_its_pivot(rng):
    # the pivot of the last joint stays put whatever that joint's angle
    kin = ArmKinematics(random_chain(rng, dof=3))
    q = rng.uniform(-1, 1, 3)
    F = kin.frames(q)[2]
    o = F[:3, :3] @ kin.chain.pivot[2] + F[:3, 3]
    for a in (-1.0, 0.5, 2.0):
        np.testing.assert_allclose(kin.frames(np.array([q[0], q[1], a]))[2], F, atol=1e-14)
        p_e = kin.forward(np.array([q[0], q[1], a]))[0]
        p_e0 = kin.forward(q)[0]
        assert np.isclose(np.linalg.norm(p_e - o), np.linalg.norm(p_e0 - o), atol=1e-12)


def test_chain_joint_checks_its_input():
    with pytest.raises(ModelError, match="axis must be a unit vector"):
        ChainJoint(pos=(0, 0, 0), quat=(1, 0, 0, 0), axis=(0, 0, 2))
    with pytest.raises(ModelError, match="unit quaternion"):
        ChainJoint(pos=(0, 0, 0), quat=(1, 1, 0, 0), axis=(0, 0, 1))
    with pytest.raises(ModelError, match="ready_pose has 6 angles; the arm has 1 joints"):
        ArmDescription(links=(), chain=SerialChain((ChainJoint((0, 0, 0), tuple(matrix_to_quat(np.eye(3))),
                                                               (1.0, 0, 0)),)))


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
    for kin in (arm, ArmKinematics(random_chain(rng))):
        Q = rng.uniform(-3, 3, size=(7, kin.dof))
        batch = kin.forward_batch(Q)
        for k in range(len(Q)):
            np.testing.assert_allclose(batch[k], kin.forward(Q[k])[0], rtol=0, atol=1e-15)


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
