"""eq:arm_control_3: the controller's dynamics model and the floating-base computed torque."""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.arm.computed_torque import ArmControlConfig, ComputedTorqueArm  # noqa: E402
from quadtrack.arm.dynamics_model import ControllerDynamics  # noqa: E402
from quadtrack.robot.arm_kinematics import ArmKinematics  # noqa: E402


@pytest.fixture
def world(static_world):
    return static_world


def _sync(dyn, world):
    gt, j = world.ground_truth, world.read_joints()
    dyn.update(gt.base_position(), gt.base_rotation(), gt.base_linear_velocity(), gt.base_angular_velocity(),
               j.q_legs, j.dq_legs, j.q_arm, j.dq_arm)
    return j


def test_controller_model_matches_the_simulator(world, robot):
    import mujoco

    world.reset()
    dyn = ControllerDynamics(robot)
    _sync(dyn, world)
    M_sim = np.zeros((world.model.nv, world.model.nv))
    mujoco.mj_fullM(world.model, world.data, M_sim)
    a_sim = world.arm_dof_adr
    np.testing.assert_allclose(dyn.M[np.ix_(dyn.arm_v, dyn.arm_v)], M_sim[np.ix_(a_sim, a_sim)], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dyn.n[dyn.arm_v], world.data.qfrc_bias[a_sim], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(dyn.M, dyn.M.T, atol=1e-12)
    assert np.linalg.eigvalsh(dyn.M).min() > 0


def test_closed_form_base_gravity_equals_the_rne_pass(world, robot):
    """g_base, the base's gravity wrench from the total mass and CoM, equals MuJoCo's RNE at rest."""
    import mujoco

    from quadtrack.geometry import euler_zyx_to_matrix

    world.reset()
    dyn = ControllerDynamics(robot)
    rng = np.random.default_rng(4)
    j = world.read_joints()
    dyn.update(np.array([0.1, -0.2, 0.43]), euler_zyx_to_matrix(0.7, 0.1, -0.15), rng.normal(0, 0.3, 3),
               rng.normal(0, 0.5, 3), j.q_legs + rng.normal(0, 0.1, 12), rng.normal(0, 1, 12),
               j.q_arm + rng.normal(0, 0.3, 6), rng.normal(0, 1, 6))
    d = dyn.data
    d.qvel[:] = 0.0
    mujoco.mj_comVel(dyn.model, d)
    gravity = np.zeros(dyn.model.nv)
    mujoco.mj_rne(dyn.model, d, 0, gravity)
    np.testing.assert_allclose(dyn.g_base, gravity[:6], rtol=1e-10, atol=1e-10)


def test_floating_base_inertia_is_a_schur_complement(world, robot):
    world.reset()
    dyn = ControllerDynamics(robot)
    _sync(dyn, world)
    k = ArmKinematics(robot.arm)
    arm = ComputedTorqueArm(dyn, np.array(robot.arm.ready_pose), k.lower, k.upper,
                            np.array(robot.arm_inertial.torque_limits))
    M_fl, _ = arm.floating_base_terms()
    M_aa = dyn.M[np.ix_(dyn.arm_v, dyn.arm_v)]
    assert np.linalg.eigvalsh(M_fl).min() > 0  # still positive definite
    assert np.linalg.eigvalsh(M_aa - M_fl).min() > -1e-12  # a free base makes the arm lighter, never heavier


def _track(world, robot, config, seconds=2.0):
    world.reset()
    dyn = ControllerDynamics(robot)
    k = ArmKinematics(robot.arm)
    arm = ComputedTorqueArm(dyn, np.array(robot.arm.ready_pose), k.lower, k.upper,
                            np.array(robot.arm_inertial.torque_limits), config)
    q_legs = np.array(robot.standing_leg_pose)
    errors = []
    for step in range(int(seconds / world.dt)):
        if step % 33 == 0:  # a 30 Hz velocity command, as the servo sends
            arm.reference.set_command(0.3 * np.sin(np.pi * world.time()) * np.array([1, 1, -1, 1, 1, 0]))
        j = _sync(dyn, world)
        world.set_arm_torques(arm.torques(world.dt, j.q_arm, j.dq_arm))
        world.set_leg_torques(400 * (q_legs - j.q_legs) - 8 * j.dq_legs)
        world.step()
        errors.append(np.abs(arm.reference.q - j.q_arm).max())
    return np.array(errors[int(0.5 / world.dt):])


def test_computed_torque_tracks_the_servo_reference(world, robot):
    err = _track(world, robot, ArmControlConfig())
    assert err.max() < 0.05  # rad, while the base sways on its legs


def test_literal_free_floating_gravity_lets_the_arm_sag(world, robot):
    err = _track(world, robot, ArmControlConfig(floating_base_gravity=True), seconds=1.5)
    assert err.mean() > 0.1


@pytest.mark.parametrize("gravity", [False, True])
def test_floating_base_terms_equal_the_index_grid_formula(world, robot, gravity):
    """The sliced blocks give the literal M^fl = M_aa - F^T M_B^-1 F, n^fl = n_a - F^T M_B^-1 n_B."""
    world.reset()
    dyn = ControllerDynamics(robot)
    rng = np.random.default_rng(1)
    j = world.read_joints()
    dyn.update(np.array([0.1, 0.2, 0.45]), np.eye(3), rng.normal(0, 0.3, 3), rng.normal(0, 0.5, 3), j.q_legs,
               rng.normal(0, 1, 12), j.q_arm + rng.normal(0, 0.2, 6), rng.normal(0, 1, 6))
    k = ArmKinematics(robot.arm)
    for floating in (True, False):
        arm = ComputedTorqueArm(dyn, np.array(robot.arm.ready_pose), k.lower, k.upper,
                                np.array(robot.arm_inertial.torque_limits),
                                ArmControlConfig(floating_base=floating, floating_base_gravity=gravity))
        a, b = dyn.arm_v, dyn.base_v
        M_aa = dyn.M[np.ix_(a, a)]
        if floating:
            F, M_B = dyn.M[np.ix_(b, a)], dyn.M[np.ix_(b, b)]
            n_B = dyn.n[b] if gravity else dyn.n[b] - dyn.g_base
            M_ref = M_aa - F.T @ np.linalg.solve(M_B, F)
            n_ref = dyn.n[a] - F.T @ np.linalg.solve(M_B, n_B)
        else:
            M_ref, n_ref = M_aa, dyn.n[a]
        M_fl, n_fl = arm.floating_base_terms()
        np.testing.assert_allclose(M_fl, M_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(n_fl, n_ref, rtol=1e-9, atol=1e-9)
        M_fl[0, 0] += 1.0  # the caller owns what it gets
        assert dyn.M[a[0], a[0]] == M_aa[0, 0]


def test_joint_rate_commands_are_clamped_and_non_finite_ones_refused(robot):
    from quadtrack.arm.computed_torque import ArmReference
    from quadtrack.errors import ConfigError

    ref = ArmReference(np.array(robot.arm.ready_pose), ArmControlConfig(max_joint_speed=1.5))
    ref.set_command(np.array([10.0, -10.0, 0.5, -0.5, 1.5, -3.0]))
    np.testing.assert_array_equal(ref.command, [1.5, -1.5, 0.5, -0.5, 1.5, -1.5])
    for bad in (np.array([np.nan, 0, 0, 0, 0, 0]), np.array([np.inf, 0, 0, 0, 0, 0]), np.zeros(5)):
        with pytest.raises(ConfigError, match="joint-rate command"):
            ref.set_command(bad)
    np.testing.assert_array_equal(ref.command, [1.5, -1.5, 0.5, -0.5, 1.5, -1.5])  # the last good one stays


def test_dry_friction_of_a_light_wrist_is_compensated_and_a_kinova_keeps_the_paper_law(robot):
    """A Z1-class wrist (f = 1 N m against M_jj kp of a few N m/rad) would hold a static error of
    0.1-0.3 rad: those joints get the model's passive forces; the Kinova-class arm (f <= 0.1 N m) none."""
    from quadtrack.robot.catalog import resolve_robot

    def arm_of(model, desc):
        dyn = ControllerDynamics(desc, model)
        q0 = np.array(desc.arm.ready_pose)
        dyn.update(np.array([0, 0, desc.nominal_height]), np.eye(3), np.zeros(3), np.zeros(3),
                   np.array(desc.standing_leg_pose), np.zeros(12), q0, np.zeros(q0.size))
        k = ArmKinematics(desc.arm)
        return ComputedTorqueArm(dyn, q0, k.lower, k.upper, np.array(desc.arm_inertial.torque_limits)), dyn

    go2 = resolve_robot("go2-z1")
    z1, dyn = arm_of(go2, go2.description)
    mask = z1.compensated_joints()
    M_fl, _ = z1.floating_base_terms()
    f = dyn.model.dof_frictionloss[dyn.arm_v]
    np.testing.assert_array_equal(mask, f / (np.diag(M_fl) * 150.0) >= 0.02)
    assert mask[3:].all() and mask.sum() >= 4  # the three wrist joints at least
    kinova, _ = arm_of(resolve_robot("aliengo-kinova"), robot)
    assert not kinova.compensated_joints().any()
    # at rest with the wrist 0.05 rad short of its reference, the compensated torque carries nearly
    # the whole friction on top of the law's own
    q = np.array(go2.description.arm.ready_pose)
    z1.reference.q = q + np.where(np.arange(q.size) == 4, 0.05, 0.0)
    tau = z1.torques(0.002, q, np.zeros(q.size))
    k = ArmKinematics(go2.description.arm)
    off = ComputedTorqueArm(dyn, q, k.lower, k.upper, np.array(go2.description.arm_inertial.torque_limits),
                            ArmControlConfig(friction_compensation_min_error=np.inf))
    off.reference.q = z1.reference.q.copy()
    assert tau[4] - off.torques(0.002, q, np.zeros(q.size))[4] == pytest.approx(f[4], rel=1e-3)
