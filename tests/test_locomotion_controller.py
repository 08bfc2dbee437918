"""Controller wiring without a simulator: command handling, slew limit, stance-change trigger."""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import matrix_to_quat, rot_z
from quadtrack.locomotion.controller import LocomotionConfig, LocomotionController
from quadtrack.robot.description import RobotDescription
from quadtrack.state import ImuReading, JointReading

DESC = RobotDescription()


def _standing_readings(t: float, yaw: float):
    R = rot_z(yaw)
    imu = ImuReading(t=t, gyro=np.zeros(3), accel=R.T @ np.array([0, 0, 9.81]), quat=matrix_to_quat(R))
    joints = JointReading(t=t, q_legs=np.array(DESC.standing_leg_pose), dq_legs=np.zeros(12),
                          q_arm=np.array(DESC.arm.ready_pose), dq_arm=np.zeros(6), gripper_opening=0.0)
    return imu, joints


def _run(ctrl, t_end, yaw=0.0, dt=0.01):
    t = 0.0
    while t <= t_end + 1e-9:
        imu, joints = _standing_readings(t, yaw)
        ctrl.update_estimator(imu, joints)
        out = ctrl.update_mpc(t)
        tau = ctrl.leg_torques(t, joints)
        t += dt
    return out, tau


def test_world_velocity_command_is_turned_into_the_body_frame():
    ctrl = LocomotionController(DESC, LocomotionConfig(max_accel=100.0))
    ctrl.set_world_velocity_command(np.array([0.0, 0.4, 0.0]), 0.1)
    yaw = 0.5
    _run(ctrl, ctrl.config.stand_time + 0.05, yaw=yaw)
    expected = rot_z(yaw).T @ np.array([0.0, 0.4, 0.0])
    assert np.allclose(ctrl.command[:2], expected[:2], atol=1e-9)
    assert np.isclose(ctrl.command[2], 0.1)


def test_out_of_range_commands_are_clamped_and_non_finite_ones_refused():
    import pytest

    from quadtrack.errors import ConfigError

    ctrl = LocomotionController(DESC, LocomotionConfig(max_accel=100.0, max_speed=0.8, max_yaw_rate=0.5))
    ctrl.set_world_velocity_command(np.array([3.0, 4.0, 0.0]), 7.0)  # 5 m/s, 7 rad/s
    _run(ctrl, ctrl.config.stand_time + 0.05)
    # clamped along the commanded direction
    assert np.allclose(ctrl.command[:2], [0.48, 0.64], atol=1e-9)
    assert np.isclose(ctrl.command[2], 0.5)
    ctrl.set_command(0.3, -0.1, -0.2)  # within the caps: applied unchanged
    _run(ctrl, ctrl.config.stand_time + 0.1)
    assert np.allclose(ctrl.command, [0.3, -0.1, -0.2], atol=1e-9)
    for bad in ((np.nan, 0.0, 0.0), (0.0, np.inf, 0.0), (0.0, 0.0, np.nan)):
        with pytest.raises(ConfigError, match="finite"):
            ctrl.set_command(*bad)
    with pytest.raises(ConfigError, match="max_speed"):
        LocomotionConfig(max_speed=0.0)


def test_command_is_slew_limited_and_zero_while_standing():
    ctrl = LocomotionController(DESC, LocomotionConfig(max_accel=1.0, stand_time=0.2))
    ctrl.set_command(0.5, 0.0, 0.0)
    _run(ctrl, 0.15)
    assert np.allclose(ctrl.command, 0.0)
    t = 0.16
    while t < 0.295:  # on to 0.1 s after the stand, ticking every 10 ms
        imu, joints = _standing_readings(t, 0.0)
        ctrl.update_estimator(imu, joints)
        ctrl.update_mpc(t)
        t += 0.01
    # the ramp started from the last tick inside the stand (t = 0.19): at most 1 m/s^2 * 0.1 s
    assert 0.0 < ctrl.command[0] <= 0.1 + 1e-9


def test_standing_controller_loads_all_feet_and_flags_stance_changes():
    ctrl = LocomotionController(DESC)
    out, tau = _run(ctrl, 0.3)
    assert out.status == "ok"
    assert np.all(out.forces[:, 2] > 20.0)
    assert np.isclose(out.forces[:, 2].sum(), ctrl.srb.mass * 9.81, rtol=0.05)
    assert np.all(np.isfinite(tau)) and tau.shape == (12,)
    assert not ctrl.mpc_stale(0.3)
    # the first trot phase lifts two feet: the plan of the stand no longer fits
    assert ctrl.mpc_stale(ctrl.config.stand_time + 0.01)


def test_arm_pose_moves_the_lumped_com():

    ctrl = LocomotionController(DESC)
    ready_com = ctrl.com_body.copy()
    ctrl.set_arm_pose(np.asarray(RobotDescription().arm.folded_pose))
    assert ctrl.mpc.srb is ctrl.srb
    assert ctrl.com_body[0] < ready_com[0] - 0.02  # folding the arm back moves the CoM back
    assert np.isclose(ctrl.srb.mass, DESC.total_mass)


def test_config_round_trips_through_json():
    import json

    from quadtrack.locomotion.mpc import MpcConfig

    config = LocomotionConfig(mpc=MpcConfig(backend="proxsuite"), q_arm=(0.0, 4.8, 0.45, 1.57, 0.0, 0.0))
    data = json.loads(json.dumps(config.to_dict()))
    assert data["mpc"]["backend"] == "proxsuite"
    again = LocomotionConfig(q_arm=data["q_arm"])
    assert again.q_arm == config.q_arm and isinstance(again.q_arm, tuple)
    assert hash(again.q_arm) == hash(config.q_arm)


def _matrix_form_torques(ctrl, t, joints, swing_start):
    """The torque tick's references written with numpy and SwingTrajectory (the form the float loop
    replaced), then eq:leg_control."""
    from oracle_legs import LegReference, SwingTrajectory, leg_torques

    est, gait = ctrl.estimate, ctrl.gait_at(t)
    stance, R = gait.contact(t), est.R_I_B
    q = np.asarray(joints.q_legs).reshape(4, 3)
    feet_B = np.array([leg.forward(q[i]) for i, leg in enumerate(ctrl.legs)])
    ref = LegReference(p=feet_B.copy(), v=np.zeros((4, 3)), a=np.zeros((4, 3)))
    s = gait.swing_progress(t)
    for i in range(4):
        if stance[i]:
            ref.v[i] = -(R.T @ est.velocity) - np.cross(est.omega_body, feet_B[i])
            continue
        traj = SwingTrajectory(swing_start[i], ctrl.footholds[i] - [0, 0, ctrl.config.touchdown_depth],
                               ctrl.config.gait.swing_duration, ctrl.config.swing_height)
        p_w, v_w, a_w = traj.evaluate(float(s[i]))
        ref.p[i] = R.T @ (p_w - est.position)
        ref.v[i] = R.T @ (v_w - est.velocity) - np.cross(est.omega_body, ref.p[i])
        ref.a[i] = R.T @ a_w
    return leg_torques(ctrl.legs, joints.q_legs, joints.dq_legs, stance, ref, ctrl.grf, R, ctrl.config.legs)


def test_float_torque_tick_equals_the_matrix_form():
    """The tick against the matrix form, with lift-off points the test records itself: a foot that
    leaves the ground starts its swing where it is in the world (every foot stands when the walk
    starts)."""
    rng = np.random.default_rng(4)
    ctrl = LocomotionController(DESC, LocomotionConfig(max_accel=100.0))
    ctrl.set_command(0.4, 0.1, 0.2)
    _run(ctrl, ctrl.config.stand_time - 0.01)
    start, was_stance, lifted = np.zeros((4, 3)), np.ones(4, dtype=bool), np.zeros(4, dtype=bool)
    for k in range(30):
        t = ctrl.config.stand_time + 0.03 + 0.011 * k
        R = rot_z(0.3) @ np.array([[1, 0, 0], [0, np.cos(0.05), -np.sin(0.05)], [0, np.sin(0.05), np.cos(0.05)]])
        imu = ImuReading(t=t, gyro=rng.normal(0, 0.3, 3), accel=R.T @ np.array([0, 0, 9.81]), quat=matrix_to_quat(R))
        joints = JointReading(t=t, q_legs=np.array(DESC.standing_leg_pose) + rng.normal(0, 0.05, 12),
                              dq_legs=rng.normal(0, 2.0, 12), q_arm=np.array(DESC.arm.ready_pose),
                              dq_arm=np.zeros(6), gripper_opening=0.0)
        ctrl.update_estimator(imu, joints)
        ctrl.update_mpc(t)
        est, stance = ctrl.estimate, ctrl.contact(t)
        q = joints.q_legs.reshape(4, 3)
        lift = was_stance & ~stance
        feet_W = est.position + np.array([leg.forward(q[i]) for i, leg in enumerate(ctrl.legs)]) @ est.R_I_B.T
        start[lift] = feet_W[lift]
        lifted |= lift
        was_stance = stance.copy()
        expected = _matrix_form_torques(ctrl, t, joints, start)
        assert np.allclose(ctrl.leg_torques(t, joints), expected, rtol=1e-9, atol=1e-9)
    assert lifted.all()  # every leg swung from a recorded lift-off point
