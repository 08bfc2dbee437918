"""The B1-class quadruped with the Z1-class arm: its DH table is the published Z1 chain, its poses
are where they say, it compiles, and the controller stands and walks it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.errors import ModelError
from quadtrack.geometry import rot_y
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.catalog import resolve_robot
from quadtrack.robot.description import (
    ArmDescription,
    ArmInertialDescription,
    DHLink,
    RobotDescription,
)
from quadtrack.robot.mass_properties import arm_link_inertials
from quadtrack.robot.unitree_b1_z1 import (
    Z1_JOINT_AXES,
    Z1_JOINT_OFFSETS,
    Z1_LIMITS,
    Z1_TOOL_LENGTH,
    b1_z1_description,
    z1_links,
)

DESC = b1_z1_description()


def _hinge(axis, angle):
    """Rodrigues' rotation about a unit axis (an oracle independent of the DH code)."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _z1_published_forward(q):
    """E of the Z1 as its description writes it: each joint at its offset in the previous joint's
    frame, turning about its axis; E on joint 6's axis, ``Z1_TOOL_LENGTH`` beyond it."""
    R, p = np.eye(3), np.zeros(3)
    for offset, axis, angle in zip(Z1_JOINT_OFFSETS, Z1_JOINT_AXES, q, strict=True):
        p = p + R @ np.asarray(offset)
        R = R @ _hinge(axis, angle)
    return p + R[:, 0] * Z1_TOOL_LENGTH, R


def test_the_dh_table_is_the_published_z1_chain():
    kin = ArmKinematics(ArmDescription(links=z1_links(), ready_pose=(0.0,) * 6, folded_pose=(0.0,) * 6))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform([lo for lo, _ in Z1_LIMITS], [hi for _, hi in Z1_LIMITS])
        p, R = kin.forward(q)
        p_ref, R_ref = _z1_published_forward(q)
        np.testing.assert_allclose(p, p_ref, atol=1e-12)
        np.testing.assert_allclose(R[:, 2], R_ref[:, 0], atol=1e-12)  # the approach axis is joint 6's
    assert [(link.lower, link.upper) for link in z1_links()] == list(Z1_LIMITS)


def test_ready_pose_reaches_forward_at_the_default_robots_ready_height():
    kin = ArmKinematics(DESC.arm)
    q = np.array(DESC.arm.ready_pose)
    p, R = kin.forward(q)
    np.testing.assert_allclose(p, [0.60, 0.0, 0.015], atol=2e-4)
    # gripper forward, pitched 0.5 rad down, fingers closing sideways (y_E along the body's y)
    np.testing.assert_allclose(R[:, 2], rot_y(0.5)[:, 0], atol=2e-4)
    np.testing.assert_allclose(abs(R[1, 1]), 1.0, atol=2e-4)
    margin = np.minimum(q - kin.lower, kin.upper - q)
    assert margin.min() > 0.5
    # the grasp point of the default robot's ready pose, above the ground
    default = RobotDescription()
    ready_height = DESC.nominal_height + DESC.arm.mount_position[2] + p[2]
    p_default = ArmKinematics(default.arm).forward(np.array(default.arm.ready_pose))[0]
    assert ready_height == pytest.approx(default.nominal_height + default.arm.mount_position[2] + p_default[2],
                                         abs=1e-3)


def test_folded_pose_keeps_the_arm_over_the_trunk():
    kin = ArmKinematics(DESC.arm)
    frames = kin.frames(np.array(DESC.arm.folded_pose))
    points = frames[:, :3, 3] + np.asarray(DESC.arm.mount_position)
    assert np.all(points[1:, 2] > DESC.base.size[2] / 2)               # above the trunk's top
    assert np.all(np.abs(points[:, 0]) < DESC.base.size[0] / 2)        # within its length


def test_masses_and_limits_are_the_published_ones():
    assert DESC.base.mass == 29.45
    assert DESC.leg.mass == pytest.approx(2.15 + 4.3 + 1.05 + 0.05)
    assert DESC.arm_inertial.mass == pytest.approx(0.472475 + 0.673326 + 1.19132 + 0.839409 + 0.564046 + 0.389385
                                                   + 0.288758)
    assert DESC.total_mass == pytest.approx(29.45 + 4 * 7.55 + 4.4187 + DESC.gripper.mass, abs=1e-3)
    assert (DESC.leg.hip_joint.torque_limit, DESC.leg.thigh_joint.torque_limit,
            DESC.leg.calf_joint.torque_limit) == (91.0035, 93.33, 140.0)
    assert DESC.arm_inertial.torque_limits == (30.0, 60.0, 30.0, 30.0, 30.0, 30.0)


def test_the_crossing_wrist_link_is_a_ball_and_coinciding_axes_are_refused():
    link5 = arm_link_inertials(DESC)[4]
    r, m = DESC.arm_inertial.link_radii[4], DESC.arm_inertial.link_masses[4]
    np.testing.assert_allclose(link5.com, 0.0, atol=1e-12)
    np.testing.assert_allclose(link5.inertia, np.eye(3) * 0.4 * m * r**2)
    arm = ArmDescription(links=(DHLink(alpha=math.pi, a=0.0, d=0.0),), ready_pose=(0.0,), folded_pose=(0.0,))
    inertial = ArmInertialDescription(link_masses=(1.0,), link_radii=(0.03,), torque_limits=(5.0,),
                                      nominal_torques=(2.0,), damping=(0.1,), frictionloss=(0.1,),
                                      armature=(0.01,))
    with pytest.raises(ModelError, match="share one axis"):
        RobotDescription(arm=arm, arm_inertial=inertial)


def test_the_model_compiles_with_the_description_s_masses():
    robot = resolve_robot("b1-z1")
    m = robot.spec().compile()
    assert m.body_subtreemass[m.body("base").id] == pytest.approx(DESC.total_mass, rel=1e-9)
    assert m.body_mass[m.body("arm_link5").id] == pytest.approx(0.389385)
    assert m.actuator_ctrlrange[m.actuator("FL_calf_motor").id, 1] == pytest.approx(140.0)
    assert m.jnt_range[m.joint("arm_joint2").id] == pytest.approx(Z1_LIMITS[1])


def test_the_controller_stands_and_trots_in_place_on_it():
    from quadtrack.experiments.run.walk_run import run_walk

    runner, metrics, resolved = run_walk(0.0, 0.0, 0.0, 2.0, arm_pose="ready", settle=0.5, robot="b1-z1")
    log = runner.log.arrays()
    z = log["true_position"][:, 2]
    assert not metrics["fell"] and metrics["mpc_failures"] == 0, metrics["safe_stop"]
    assert resolved["robot"] == "b1-z1"
    # the estimator's feet touch down at the B1's foot radius (0.04 m): the estimate starts at the truth
    np.testing.assert_allclose(log["est_position"][0], log["true_position"][0], atol=2e-3)
    # the massless-leg stance map lifts the body a little (its legs are 47 % of its mass)
    assert np.all(np.abs(z[len(z) // 2:] - DESC.nominal_height) < 0.025)
    assert metrics["roll_pitch_rms_rad"] < 0.04


def _b1_config(scenario: str, duration: float):
    from quadtrack.experiments.run.config import resolve

    return resolve([{"robot_model": "b1-z1", "duration": duration}], scenario)


@pytest.mark.closed_loop
def test_tracks_the_moving_target_on_the_b1_z1():
    """``quadtrack run line-0.3 --robot b1-z1``, 12 s (the full 30 s run: README)."""
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    config = _b1_config("line-0.3", 12.0)
    assert config.robot == DESC and config.behaviours == "full"
    log, _, outcome = run_dynamic(config)
    m = compute_metrics(log, config.settle)
    assert not outcome.fell and outcome.mpc_failures == 0
    # measured 0.0108 m and 0.0115 m/s over t >= 6 s
    assert m["ee_target_distance_mean_m"] < 0.015
    assert m["velocity_error_mean_mps"] < 0.015
    assert m["target_in_view_fraction"] == 1.0


@pytest.mark.closed_loop
def test_grasps_a_static_target_on_the_b1_z1():
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    _, _, outcome = run_dynamic(_b1_config("grasp-static", 25.0))
    # measured: closed at 0.012 m from the grasp point, held
    assert outcome.grasp_success and outcome.grasp_error_m < 0.025 and not outcome.fell
