"""Leg-odometry Kalman filter: convergence on a standing and on a steadily moving robot."""

from __future__ import annotations

import numpy as np

from oracle_legs import make_leg_dynamics
from quadtrack.geometry import euler_zyx_to_matrix, matrix_to_quat
from quadtrack.locomotion.estimator import EstimatorConfig, LinearKalmanEstimator
from quadtrack.robot.description import LegDescription

LEGS = make_leg_dynamics(LegDescription())
CFG = EstimatorConfig()


def _joints_for(p_base, R, feet_world, dt_fd=1e-4, v_base=None, q_prev=None):
    """Leg joints putting the feet at their world points, and their rates for a base moving at v_base."""
    v_base = np.zeros(3) if v_base is None else v_base
    q, dq = np.zeros((4, 3)), np.zeros((4, 3))
    for i, leg in enumerate(LEGS):
        guess = None if q_prev is None else q_prev[i]
        q[i] = leg.inverse(R.T @ (feet_world[i] - p_base), guess)
        q_next = leg.inverse(R.T @ (feet_world[i] - p_base - v_base * dt_fd), q[i])
        dq[i] = (q_next - q[i]) / dt_fd
    return q, dq


def _feet(p_base):
    return np.array([[p_base[0] + leg.shoulder[0], p_base[1] + leg.shoulder[1], CFG.foot_radius]
                     for leg in LEGS])


def test_converges_on_a_standing_robot():
    rng = np.random.default_rng(0)
    R = euler_zyx_to_matrix(0.4, 0.03, -0.02)
    p_true = np.array([0.3, -0.2, 0.40])
    feet = _feet(p_true)
    q, dq = _joints_for(p_true, R, feet)
    est = LinearKalmanEstimator(LEGS, CFG)
    est.reset(np.array([0.3, -0.2, 0.30]), np.array([0.5, -0.3, 0.2]), R, q.reshape(-1))
    accel = R.T @ np.array([0.0, 0.0, 9.81])
    for k in range(400):  # 1 s at 400 Hz
        out = est.update(k * CFG.dt, matrix_to_quat(R), np.zeros(3), accel + rng.normal(0, 0.2, 3),
                         q.reshape(-1) + rng.normal(0, 1e-3, 12), dq.reshape(-1) + rng.normal(0, 0.02, 12),
                         np.ones(4))
    assert np.linalg.norm(out.velocity) < 0.02
    assert abs(out.position[2] - p_true[2]) < 0.005
    # planar position is leg odometry: consistent with the feet, not absolute
    rel = out.feet - out.position
    assert np.allclose(rel, feet - p_true, atol=0.01)
    assert np.all(out.velocity_std < 0.05)


def _rolling_joints(p_base, feet0, phi0, q_prev):
    """Joints for a base at p_base whose (R = I) stance feet roll without slip: each foot centre has
    moved by r (phi - phi0) along x, phi = q_thigh + q_calf the calf pitch."""
    q = q_prev.copy()
    for i, leg in enumerate(LEGS):
        for _ in range(4):  # fixed point: the roll depends on the pitch it produces
            c = feet0[i] + np.array([CFG.foot_radius * (q[i, 1] + q[i, 2] - phi0[i]), 0.0, 0.0])
            q[i] = leg.inverse(c - p_base, q[i])
    return q


def test_tracks_a_moving_base_on_rolling_feet():
    R = np.eye(3)
    v_true = np.array([0.4, 0.1, 0.0])
    p0 = np.array([0.0, 0.0, 0.40])
    feet0 = _feet(p0)
    q0, _ = _joints_for(p0, R, feet0)
    phi0 = q0[:, 1] + q0[:, 2]
    est = LinearKalmanEstimator(LEGS, CFG)
    est.reset(p0, np.zeros(3), R, q0.reshape(-1))
    trust = np.array([1.0, 0.0, 0.0, 1.0])  # FR and RL in stance; the others swing (ignored)
    accel = np.array([0.0, 0.0, 9.81])
    dt = CFG.dt
    q = q0
    errs = []
    for k in range(200):
        t = k * dt
        q = _rolling_joints(p0 + v_true * t, feet0, phi0, q)
        q_next = _rolling_joints(p0 + v_true * (t + 1e-4), feet0, phi0, q)
        dq = (q_next - q) / 1e-4
        # swinging feet report garbage kinematics: the filter must not care
        q_meas = q.copy()
        q_meas[[1, 2]] += 0.3
        out = est.update(t, matrix_to_quat(R), np.zeros(3), accel, q_meas.reshape(-1), dq.reshape(-1), trust)
        errs.append(np.linalg.norm(out.velocity - v_true))
    assert errs[-1] < 0.01
    assert np.mean(errs[100:]) < 0.01
    # leg odometry: the start-up velocity transient (0 -> 0.4 m/s) leaves about 1 cm
    assert np.allclose(out.position, p0 + v_true * 199 * dt, atol=0.02)


def test_point_feet_without_rolling_bias_the_velocity():
    """The same data read as point feet (no rolling term) underestimates the speed: the term matters."""
    cfg = EstimatorConfig(foot_radius=0.0, ground_height=CFG.foot_radius)
    R = np.eye(3)
    v_true = np.array([0.5, 0.0, 0.0])
    p0 = np.array([0.0, 0.0, 0.40])
    feet0 = _feet(p0)
    q0, _ = _joints_for(p0, R, feet0)
    phi0 = q0[:, 1] + q0[:, 2]
    est = LinearKalmanEstimator(LEGS, cfg)
    est.reset(p0, np.zeros(3), R, q0.reshape(-1))
    q = q0
    for k in range(120):
        t = k * cfg.dt
        q = _rolling_joints(p0 + v_true * t, feet0, phi0, q)
        dq = (_rolling_joints(p0 + v_true * (t + 1e-4), feet0, phi0, q) - q) / 1e-4
        out = est.update(t, matrix_to_quat(R), np.zeros(3), np.array([0, 0, 9.81]), q.reshape(-1),
                         dq.reshape(-1), np.ones(4))
    assert out.velocity[0] < v_true[0] - 0.01


def test_batched_measurement_equals_the_per_leg_formula():
    """The four-feet vectorised rows equal the per-leg form with the leg models' matrix API."""
    rng = np.random.default_rng(5)
    est = LinearKalmanEstimator(LEGS, CFG)
    for _ in range(10):
        R = euler_zyx_to_matrix(*rng.normal(0, 0.3, 3))
        gyro = rng.normal(0, 1.0, 3)
        q = np.tile([0.05, 0.75, -1.5], (4, 1)) + rng.normal(0, 0.2, (4, 3))
        dq = rng.normal(0, 3.0, (4, 3))
        weight = 1.0 + rng.random(4) * CFG.swing_noise
        y, r = est.measurement(R, gyro, q, dq, weight)
        for i, leg in enumerate(LEGS):
            p_B, J = leg.forward(q[i]), leg.jacobian(q[i])
            w_calf = R @ (gyro + leg.calf_angular_velocity(q[i], dq[i]))
            rolling = np.cross(w_calf, [0.0, 0.0, CFG.foot_radius])
            assert np.allclose(y[3 * i:3 * i + 3], R @ p_B, rtol=0, atol=1e-12)
            assert np.allclose(y[12 + 3 * i:15 + 3 * i], rolling - R @ (np.cross(gyro, p_B) + J @ dq[i]),
                               rtol=0, atol=1e-12)
            assert y[24 + i] == CFG.ground_height + CFG.foot_radius
            assert np.allclose(r[[3 * i, 12 + 3 * i, 24 + i]],
                               weight[i] * np.array([CFG.foot_position_noise, CFG.foot_velocity_noise,
                                                     CFG.foot_height_noise]) ** 2, rtol=1e-15)



def test_each_update_integrates_the_interval_of_its_stamps(monkeypatch):
    # a controller on the wall clock that drops stale samples (ros2.remote_robot) updates the filter
    # at irregular stamps: each prediction spans the interval since the last update (the first one
    # period; a gap longer than MAX_GAP_PERIODS periods, a paused robot, that many)
    from quadtrack.locomotion import estimator as E

    spans, step = [], E.EK.filter_step
    monkeypatch.setattr(E.EK, "filter_step", lambda *args: spans.append(args[-1]) or step(*args))
    R, p0 = np.eye(3), np.array([0.0, 0.0, 0.40])
    q0, _ = _joints_for(p0, R, _feet(p0))
    est = LinearKalmanEstimator(LEGS, CFG)
    est.reset(p0, np.zeros(3), R, q0.reshape(-1))
    stamps = [0.0, 0.0025, 0.005, 0.025, 0.0275, 0.06, 0.06, 1.06]  # gaps of 20, 32.5 ms, none, 1 s
    for t in stamps:
        est.update(t, matrix_to_quat(R), np.zeros(3), np.array([0.0, 0.0, 9.81]), q0.reshape(-1), np.zeros(12),
                   np.ones(4))
    expected = [CFG.dt, *np.diff(stamps)]
    expected[6], expected[7] = CFG.dt, E.MAX_GAP_PERIODS * CFG.dt  # no time passed: one period; a pause: capped
    assert spans == expected
