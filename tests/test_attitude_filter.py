"""The attitude filter of a 6-axis IMU: converges from a wrong attitude, tracks a rotating body through
a gyro bias it estimates, and holds roll and pitch in the closed loop with the realistic sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quadtrack.geometry import exp_so3, quat_to_matrix
from quadtrack.locomotion.attitude_filter import AttitudeFilter, AttitudeFilterConfig, tilt_quaternion

DT = 0.0025
G = np.array([0.0, 0.0, 9.81])


def _quat(R: Rotation) -> np.ndarray:
    x, y, z, w = R.as_quat()
    return np.array([w, x, y, z])


def _rotation(q: np.ndarray) -> Rotation:
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def _tilt_error(est: Rotation, true: Rotation) -> float:
    """Angle (rad) between the estimated and the true gravity directions in the body."""
    a, b = est.inv().apply([0, 0, 1.0]), true.inv().apply([0, 0, 1.0])
    return math.acos(min(1.0, float(a @ b)))


def test_tilt_from_gravity():
    R = Rotation.from_euler("ZYX", [0.0, 0.2, -0.3])
    q = tilt_quaternion(R.inv().apply(G))
    assert _tilt_error(_rotation(q), R) < 1e-12
    assert abs(_rotation(q).as_euler("ZYX")[0]) < 1e-12  # heading defined as 0


def _from_wrong_attitude(config: AttitudeFilterConfig, seconds: float) -> tuple[AttitudeFilter, np.ndarray]:
    f = AttitudeFilter(config)
    R = Rotation.from_euler("ZYX", [0.0, 0.05, 0.1])
    accel = R.inv().apply(G)
    f.update(0.0, np.zeros(3), accel)
    f.q = _quat(Rotation.from_euler("ZYX", [0.0, -0.1, 0.25]))  # 12 deg off in tilt
    up = R.inv().apply([0, 0, 1.0])  # the true vertical in the body
    errors = []
    for k in range(1, int(seconds / DT) + 1):
        q, _ = f.update(k * DT, np.zeros(3), accel)
        errors.append(_tilt_from(q, up))
    return f, np.array(errors)


def _tilt_from(q: np.ndarray, up: np.ndarray) -> float:
    """``_tilt_error`` of the estimate ``q`` (w, x, y, z) against the true vertical ``up`` seen in the
    body (3,), with the filter's quaternion as a matrix (its third row: the vertical in the body)."""
    return math.acos(min(1.0, float(quat_to_matrix(q)[2] @ up)))


def test_converges_from_a_wrong_attitude():
    # the proportional path alone: first order with time constant 1 / kp = 2 s
    _, errors = _from_wrong_attitude(AttitudeFilterConfig(ki=0.0), 10.0)
    assert errors[0] > math.radians(12)
    assert errors[799] == pytest.approx(errors[0] * math.exp(-1), rel=0.1)  # after 2 s
    assert errors[-1] < math.radians(0.1)
    # with the bias integrator the start error passes through the bias estimate and back: slower tail
    f, errors = _from_wrong_attitude(AttitudeFilterConfig(), 60.0)
    assert errors[-1] < math.radians(0.15)
    assert np.all(np.abs(f.bias) < 1e-3)


def _rotating_run(config: AttitudeFilterConfig, bias: np.ndarray, seconds: float, seed: int = 0):
    """Body rates (0.3 sin 1.1t, 0.25 cos 0.7t, 0.2) rad/s, a gyro with ``bias`` and white noise, an
    accelerometer seeing gravity with noise; the truth ``R`` (world from body, 3 x 3) integrated with
    one midpoint-rate rotation per step (second order: about 4e-6 rad in 60 s, against the 9e-3 rad
    the test resolves).  Matrices, not SciPy rotations: the harness was four fifths of the test's time."""
    rng = np.random.default_rng(seed)
    R = np.eye(3)
    f = AttitudeFilter(config)
    tilt, rate_err = [], []
    for k in range(int(seconds / DT)):
        t = k * DT
        omega = np.array([0.3 * math.sin(1.1 * t), 0.25 * math.cos(0.7 * t), 0.2])
        gyro = omega + bias + rng.normal(0, 4e-3, 3)
        accel = R.T @ G + rng.normal(0, 0.025, 3)
        q, rate = f.update(t, gyro, accel)
        tilt.append(_tilt_from(q, R[2]))
        rate_err.append(np.linalg.norm(rate - omega))
        tm = t + DT / 2
        w = np.array([0.3 * math.sin(1.1 * tm), 0.25 * math.cos(0.7 * tm), 0.2])
        R = R @ exp_so3(w * DT)
    return f, np.array(tilt), np.array(rate_err)


def test_tracks_a_rotating_body_and_estimates_the_tilt_axes_bias():
    bias = np.array([0.01, -0.008, 0.005])  # rad/s, ~7x the realistic profile's residual
    f, tilt, rate_err = _rotating_run(AttitudeFilterConfig(), bias, 60.0)
    rms_last = np.sqrt(np.mean(tilt[-4000:] ** 2))  # the last 10 s
    assert rms_last < math.radians(0.5)
    # the rate handed on is the gyro less the estimated bias: its error falls to the noise's (7e-3)
    assert np.mean(rate_err[-4000:]) < 0.5 * np.linalg.norm(bias) + 7e-3
    # the bias in the tilt plane is estimated (rotating about z makes x and y both observable)
    np.testing.assert_allclose(f.bias[:2], bias[:2], atol=0.25 * np.abs(bias[:2]).max())
    # without the bias estimate the tilt error settles at about |b| / kp (1.3 deg)
    _, tilt_p, _ = _rotating_run(AttitudeFilterConfig(ki=0.0), bias, 20.0)
    assert np.sqrt(np.mean(tilt_p[-4000:] ** 2)) > 2.5 * rms_last


@pytest.mark.closed_loop
def test_closed_loop_walk_with_realistic_sensors_keeps_roll_and_pitch():
    pytest.importorskip("mujoco")
    from quadtrack.experiments.run.walk_run import run_walk
    from quadtrack.sim.sensor_models import realistic_world
    from quadtrack.sim.world_config import WorldConfig

    runner, metrics, _ = run_walk(0.3, 0.0, 0.0, 4.0, arm_pose="ready", settle=1.0,
                                  world_config=realistic_world(WorldConfig()))
    assert runner.world.read_imu().quat is None  # a 6-axis IMU: the attitude is the controller's own
    log = runner.log.arrays()
    assert not metrics["fell"]
    err = (log["est_rpy"] - log["true_rpy"])[:, :2]
    assert np.sqrt(np.mean(err[len(err) // 4:] ** 2)) < math.radians(0.6)
    assert metrics["estimator_position_drift_fraction"] < 0.02
    assert metrics["velocity_tracking_error_mean_mps"] < 0.03
