"""The layout fix, the target Kalman observer and the STO, with a moving and turning camera."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import build_controller
from quadtrack.geometry import euler_zyx_to_matrix, rot_z
from quadtrack.servo.super_twisting_observer import SuperTwistingObserver
from quadtrack.servo.target_geometry import layout_fix, layout_heading
from quadtrack.servo.target_kalman import TargetKalmanObserver
from quadtrack.state import FEATURE_OFFSETS, BaseState
from quadtrack.vision.spherical_features import centroid, interaction_matrix

RHO = np.array(FEATURE_OFFSETS)


def _rays(p_rel: np.ndarray, heading: float) -> np.ndarray:
    pts = p_rel + RHO @ rot_z(heading).T
    return pts / np.linalg.norm(pts, axis=1, keepdims=True)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(0.3, 3.0), y=st.floats(-1.0, 1.0), z=st.floats(-0.4, 0.4), heading=st.floats(-1.0, 1.0))
def test_layout_fix_recovers_position_and_heading_exactly(x, y, z, heading):
    p = np.array([x, y, z])
    fix = layout_fix(_rays(p, heading), RHO)
    np.testing.assert_allclose(fix.p_rel, p, atol=1e-9)
    assert fix.heading == pytest.approx(heading, abs=1e-9)
    assert layout_heading(_rays(p, heading), RHO) == pytest.approx(heading, abs=1e-9)
    assert fix.range_h == pytest.approx(math.hypot(x, y))


def test_layout_fix_refuses_rays_that_do_not_fit_an_upright_layout():
    p = np.array([1.0, 0.0, 0.1])
    upside_down = _rays(p, 0.0)[[3, 2, 1, 0]]  # top and bottom swapped: a negative range
    assert layout_fix(upside_down, RHO) is None
    flat = np.tile(np.array([1.0, 0.0, 0.0]), (4, 1))
    assert layout_fix(flat, RHO) is None


def test_layout_fix_error_grows_with_range_squared_under_ray_noise():
    rng = np.random.default_rng(0)
    errors = {}
    for d in (0.5, 2.0):
        p = np.array([d, 0.0, 0.0])
        err = []
        for _ in range(400):
            r = _rays(p, 0.0) + rng.normal(0, 1e-3, (4, 3))
            err.append(layout_fix(r / np.linalg.norm(r, axis=1, keepdims=True), RHO).p_rel[0] - d)
        errors[d] = np.std(err)
    # a range from an angle: sigma_d = d^2 sigma_angle / h (h = 0.2 m), a factor 16 from 0.5 to 2 m
    assert 10 < errors[2.0] / errors[0.5] < 22
    assert errors[0.5] == pytest.approx(0.25 * 1e-3 / 0.2, rel=0.5)


def _circle(t: float, radius=0.4, speed=0.2):
    w = speed / radius
    p = np.array([1.3 + radius * math.sin(w * t), radius - radius * math.cos(w * t), 0.57])
    v = np.array([speed * math.cos(w * t), speed * math.sin(w * t), 0.0])
    return p, v


def _camera(t: float):
    """A camera that follows the target's circle about 0.8 m behind, bobbing and turning."""
    p_t, v_t = _circle(t)
    wobble = np.array([0.05 * math.sin(2 * t), 0.05 * math.cos(1.3 * t), 0.02 * math.sin(5 * t)])
    dwobble = np.array([0.1 * math.cos(2 * t), -0.065 * math.sin(1.3 * t), 0.1 * math.cos(5 * t)])
    return p_t - np.array([0.8, 0.0, 0.1]) + wobble, v_t + dwobble


def test_kalman_observer_tracks_a_circle_seen_from_a_moving_camera():
    rng = np.random.default_rng(1)
    kf = TargetKalmanObserver()
    dt, errors = 1 / 30, []
    for k in range(int(20 / dt)):
        t = k * dt
        p_t, v_t = _circle(t)
        p_c, v_c = _camera(t)
        r = _rays(p_t - p_c, 0.0) + rng.normal(0, 0.3 / 462, (4, 3))
        fix = layout_fix(r / np.linalg.norm(r, axis=1, keepdims=True), RHO)
        v_hat = kf.update(fix, v_c + rng.normal(0, 0.01, 3), dt)
        errors.append(np.linalg.norm(v_hat - v_t))
    errors = np.array(errors)
    t = np.arange(len(errors)) * dt
    assert errors[t > 2.0].mean() < 0.02  # measured 0.014 m/s
    assert errors[t > 2.0].max() < 0.05
    assert np.linalg.eigvalsh(kf.P).min() > 0


def test_kalman_observer_rejects_an_outlier_and_restarts_after_a_jump():
    kf = TargetKalmanObserver()
    p = np.array([0.8, 0.0, 0.1])
    for _ in range(60):
        kf.update(layout_fix(_rays(p, 0.0), RHO), np.zeros(3), 1 / 30)
    far = layout_fix(_rays(p + np.array([0.0, 0.5, 0.0]), 0.0), RHO)
    kf.predict(1 / 30, np.zeros(3))
    assert not kf.correct(far)  # a spurious detection half a metre away
    np.testing.assert_allclose(kf.position, p, atol=2e-3)
    for _ in range(kf.config.max_rejections):
        kf.predict(1 / 30, np.zeros(3))
        kf.correct(far)
    np.testing.assert_allclose(kf.position, far.p_rel, atol=1e-6)  # it really moved: restart there


def _pixels(controller, base_p, R_I_B, target, heading=0.0):
    cam = controller.camera
    R_I_C = R_I_B @ controller.virtual.R_B_C
    p_c = base_p + R_I_B @ controller.virtual.t_B_c
    pts = target + RHO @ rot_z(heading).T
    return cam.project((pts - p_c) @ R_I_C)


@pytest.mark.parametrize("observer, bound", [("kalman", 0.015)])
def test_servo_front_door_estimates_the_circle_with_a_turning_base(robot, observer, bound):
    """The controller's own path (pixels -> rays -> fix -> track) with a base that moves and yaws."""
    controller = build_controller(robot, RunConfig(scenario="static", observer=observer))
    q = np.array(robot.arm.ready_pose)
    dt, errors = 1 / 30, []
    for k in range(int(15 / dt)):
        t = k * dt
        p_t, v_t = _circle(t)
        yaw, yaw_rate = 0.3 * math.sin(0.5 * t), 0.15 * math.cos(0.5 * t)
        R = euler_zyx_to_matrix(yaw, 0.02 * math.sin(3 * t), 0.02 * math.cos(2 * t))
        p_c, v_c = _camera(t)
        p_B = p_c - R @ controller.virtual.t_B_c
        omega_B = np.array([0.0, 0.0, yaw_rate])
        v_B = v_c - R @ np.cross(omega_B, controller.virtual.t_B_c)
        base = BaseState(R_I_B=R, omega_B=omega_B, v_B=v_B, p_B=p_B)
        out = controller.step(t, dt, _pixels(controller, p_B, R, p_t), base, q)
        errors.append(np.linalg.norm(out.v_T_hat_world - v_t))
    errors = np.array(errors)
    t = np.arange(len(errors)) * dt
    assert errors[t > 2.0].mean() < bound  # measured about 0.005 m/s (the yaw rate is approximate)


def _sto_errors(yaw_amplitude: float, yaw_frequency: float, duration: float = 20.0,
                observer=None) -> tuple[np.ndarray, np.ndarray]:
    """eq:STO fed the true ``L_o`` as ``L_t``, a target at constant world velocity and a camera that
    follows it (translating) while yawing as ``a sin(f t)``; returns times and ``|y - v_T^c|``."""
    sto = SuperTwistingObserver() if observer is None else observer
    dt = 1 / 30
    v_T = np.array([0.2, -0.1, 0.05])
    p_T0 = np.array([1.2, 0.1, 0.0])
    C_in_level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    errors = []
    for k in range(int(duration / dt)):
        t = k * dt
        yaw = yaw_amplitude * math.sin(yaw_frequency * t)
        yaw_rate = yaw_amplitude * yaw_frequency * math.cos(yaw_frequency * t)
        R_I_C = rot_z(yaw) @ C_in_level
        omega_c = R_I_C.T @ np.array([0.0, 0.0, yaw_rate])
        p_c = np.array([0.2 * t, -0.1 * t + 0.1 * math.sin(t), 0.05 * t])
        v_c = np.array([0.2, -0.1 + 0.1 * math.cos(t), 0.05])
        pts = (p_T0 + v_T * t + RHO - p_c) @ R_I_C
        s = pts / np.linalg.norm(pts, axis=1, keepdims=True)
        y = sto.update(centroid(s), omega_c, R_I_C.T @ v_c, interaction_matrix(pts), dt)
        errors.append(np.linalg.norm(y - R_I_C.T @ v_T))
    return np.arange(len(errors)) * dt, np.array(errors)


def _check_converges_with_slow_turning(observer=None) -> None:
    """With ``L_t = L_o`` the estimate converges whatever the camera's translation; the depth axis,
    to which the centroid is weakly sensitive, takes about ten seconds (the lag the kalman observer
    removes)."""
    t, err = _sto_errors(0.15, 0.3, observer=observer)
    assert err[(t > 2) & (t < 3)].max() > 0.1  # still converging along the optical axis
    assert err[t > 15].max() < 0.015  # measured 0.0100 m/s (0.0066 mean)


def _check_cannot_follow_fast_turning(observer=None) -> None:
    """eq:STO models ``v_T^c`` as nearly constant; a camera yawing at up to 0.4 rad/s turns it at
    0.4 |v_T| and the estimate stays off by a large fraction of the speed (measured 0.14-0.23 m/s
    of |v_T| = 0.23 m/s), bounded: it does not diverge.  The same observer converges under slow
    turning (checked with it), so the error is the turning's, not a dead estimate's."""
    _check_converges_with_slow_turning(observer)
    t, err = _sto_errors(0.4, 1.0, observer=observer)
    assert 0.1 < err[t > 15].max() < 0.3


def test_sto_converges_with_a_moving_slowly_turning_camera():
    _check_converges_with_slow_turning()


def test_sto_cannot_follow_a_target_velocity_turning_in_the_camera_frame():
    _check_cannot_follow_fast_turning()


def test_a_dead_observer_fails_both_sto_checks():
    """The checks above can fail: an observer that always estimates zero (woSTO's) passes neither."""
    from quadtrack.servo.super_twisting_observer import ZeroVelocityObserver

    with pytest.raises(AssertionError):
        _check_converges_with_slow_turning(ZeroVelocityObserver())
    with pytest.raises(AssertionError):
        _check_cannot_follow_fast_turning(ZeroVelocityObserver())
