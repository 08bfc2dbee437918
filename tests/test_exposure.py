"""Latency-aware servoing (servo.exposure): frames read at their exposure, carried forward to now."""

import numpy as np
import pytest

from quadtrack.geometry import exp_so3, rot_z
from quadtrack.servo.exposure import CameraPose, CameraPoseHistory, carry_forward
from quadtrack.servo.target_geometry import layout_fix, point_distances
from quadtrack.servo.target_kalman import TargetKalmanObserver
from quadtrack.state import FEATURE_OFFSETS as _OFFSETS

FEATURE_OFFSETS = np.asarray(_OFFSETS)


def _rays(points_world: np.ndarray, pose: CameraPose) -> np.ndarray:
    Q = (points_world - pose.position) @ pose.R_I_C
    return Q / np.linalg.norm(Q, axis=1, keepdims=True)


def _camera(t: float, position, yaw: float, pitch_down: float = 0.3) -> CameraPose:
    # optical axis forward (world x at yaw 0) and down, x right, y down
    base = np.array([[0.0, -np.sin(pitch_down), np.cos(pitch_down)], [-1.0, 0.0, 0.0],
                     [0.0, -np.cos(pitch_down), -np.sin(pitch_down)]])
    return CameraPose(t, np.asarray(position, float), rot_z(yaw) @ base)


def test_carry_forward_reproduces_the_rays_seen_now():
    target = np.array([1.1, 0.2, 0.35])
    v_target = np.array([0.3, -0.2, 0.05])
    points_then = target + FEATURE_OFFSETS
    then = _camera(1.0, [0.0, 0.0, 0.55], yaw=0.1)
    # the body turned and walked during 66 ms: 0.8 rad/s, 1 m/s, with a tilt
    now = CameraPose(1.066, then.position + np.array([0.066, 0.01, -0.004]),
                     exp_so3(np.array([0.01, -0.02, 0.8 * 0.066])) @ then.R_I_C)
    rays_then = _rays(points_then, then)
    d = np.linalg.norm(points_then - then.position, axis=1)
    got = carry_forward(rays_then, d, then, now, v_target)
    want = _rays(points_then + v_target * 0.066, now)
    np.testing.assert_allclose(got, want, atol=1e-12)
    # read as current, the same frame is off by the turn: several milliradians
    stale = np.linalg.norm(rays_then - want, axis=1).max()
    assert stale > 0.05
    # the distances from the layout are the points' true distances
    np.testing.assert_allclose(point_distances(rays_then @ then.R_I_C.T, FEATURE_OFFSETS), d, rtol=1e-9)


def test_pose_history_finds_the_exposure_and_refuses_what_it_forgot():
    h = CameraPoseHistory(horizon=0.2)
    for k in range(20):
        h.add(k / 30, np.array([k * 0.01, 0.0, 0.5]), rot_z(0.01 * k))
    assert h.at(18 / 30).t == pytest.approx(18 / 30)
    assert h.at(18 / 30 + 0.004).t == pytest.approx(18 / 30)  # nearest tick
    assert h.at(0.0) is None  # older than the horizon
    assert h.at(19 / 30).position[0] == pytest.approx(0.19)


def test_delayed_fixes_track_a_moving_target_without_the_latency_lag():
    """A target at 0.8 m/s seen through 50 ms of latency: fused at their exposure, the fixes give its
    present position; fused as if current, the track lags by v * age (4 cm)."""
    age, v = 0.05, np.array([0.8, 0.0, 0.0])
    dt = 1.0 / 30.0
    errors = {}
    for aware in (True, False):
        kf = TargetKalmanObserver(layout_height=float(np.ptp(FEATURE_OFFSETS[:, 2])))
        p0 = np.array([1.0, 0.0, 0.2])
        for k in range(150):
            t = k * dt
            p_exp = p0 + v * (t - age)  # the camera stands still: the fix is where the target was
            rays = p_exp + FEATURE_OFFSETS
            fix = layout_fix(rays / np.linalg.norm(rays, axis=1, keepdims=True), FEATURE_OFFSETS)
            if k == 0:
                kf.reset(fix)
            else:
                kf.predict(dt, np.zeros(3))
                kf.correct(fix, age if aware else 0.0)
        errors[aware] = np.linalg.norm(kf.position - (p0 + v * t))
    assert errors[True] < 2e-3
    assert errors[False] > 0.03
