"""The behaviour state machine on synthetic images (no simulator), and its commands' limits."""

import math

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import build_controller
from quadtrack.servo.behaviours import (
    APPROACHING,
    LOST,
    SEARCHING,
    TRACKING,
    BehaviourConfig,
    Supervisor,
)
from quadtrack.state import FEATURE_OFFSETS, BaseState

RHO = np.array(FEATURE_OFFSETS)
DT = 1 / 30


@pytest.fixture
def supervisor(robot):
    ibvs = build_controller(robot, RunConfig(scenario="static", observer="kalman"))
    return Supervisor(ibvs, BehaviourConfig(), robot.nominal_height)


def _base(p_B=(0.0, 0.0, 0.40), yaw=0.0):
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return BaseState(R_I_B=R, omega_B=np.zeros(3), v_B=np.zeros(3), p_B=np.asarray(p_B, float))


def _pixels(sup, base, target):
    ibvs = sup.ibvs
    R_I_C = base.R_I_B @ ibvs.virtual.R_B_C
    p_c = base.p_B + base.R_I_B @ ibvs.virtual.t_B_c
    pts = (np.asarray(target) + RHO - p_c) @ R_I_C
    if pts[:, 2].min() <= 0.05:
        return None
    px = ibvs.camera.project(pts)
    return px if ibvs.camera.in_image(px).all() else None


def _run(sup, robot, target_at, t0, t1, base=None):
    base = base or _base()
    q = np.array(robot.arm.ready_pose)
    out = None
    for k in range(int(round((t1 - t0) / DT))):
        t = t0 + k * DT
        out = sup.step(t, DT, _pixels(sup, base, target_at(t)), base, q)
    return out


def test_a_far_target_is_approached_at_a_bounded_speed_then_tracked(supervisor, robot):
    out = _run(supervisor, robot, lambda t: (3.0, 0.2, 0.57), 0.0, 1.0)
    assert out.state == APPROACHING
    c = supervisor.config
    assert c.max_forward * 0.9 < out.command.v_B[0] <= c.max_forward + 1e-12  # far: full speed, capped
    assert out.command.v_B[1] > 0 and out.command.omega_B[2] > 0  # toward it, turning to its bearing
    assert not out.command.arm_active
    near = _run(supervisor, robot, lambda t: (1.0, 0.0, 0.57), 1.0, 2.0)
    assert near.state == TRACKING


def test_a_lost_target_is_followed_on_its_prediction_then_searched_for(supervisor, robot):
    v = np.array([0.3, 0.0, 0.0])
    _run(supervisor, robot, lambda t: np.array([1.3, 0.0, 0.57]) + v * t, 0.0, 3.0,
         base=None)
    # the camera stands still here, so the target drifts off; while it is seen the track learns v
    np.testing.assert_allclose(supervisor.ibvs.track.velocity, v, atol=0.02)
    base = _base()
    q = np.array(robot.arm.ready_pose)
    states, commands = [], []
    for k in range(int(round(6.0 / DT))):
        out = supervisor.step(3.0 + k * DT, DT, None, base, q)  # hidden from now on
        states.append(out.state)
        commands.append(out.command.v_B.copy())
    states = np.array(states)
    t = 3.0 + np.arange(len(states)) * DT
    predict = supervisor.config.predict_time
    lost = states == LOST
    assert lost.any() and t[lost].max() <= 3.0 + predict + DT  # predicted for at most predict_time
    assert np.all(states[t > 3.0 + predict + DT] == SEARCHING)
    following = np.array(commands)[lost]
    assert np.all(following[:, 0] > 0.25)  # still going the target's way at about its speed
    # then back to where it was last seen (ahead: this camera never moved), until the walk times out
    searching = np.array(commands)[states == SEARCHING]
    walking = t[states == SEARCHING] < t[states == SEARCHING][0] + supervisor.config.return_timeout - DT
    assert np.all(searching[walking, 0] > 0.3) and np.all(searching[~walking] == 0)


def _walk(sup, robot, target, shove, t0, duration, blind=False):
    """The supervisor driving a base that does exactly what it is told (planar velocity, yaw rate,
    pitch) toward a static ``target``, after a stumble: for its first 0.5 s the base is carried at
    ``shove = (vx, vy, yaw rate)`` whatever the command.  The estimate is exact, or, ``blind``, the
    slip's translation never reaches it (the estimated position stays off by it).  Returns the first
    time the target is used again after the stumble (or None) and whether the search ran."""
    q = np.array(robot.arm.ready_pose)
    x, y, yaw = 0.0, 0.0, 0.0
    v, w = np.zeros(3), 0.0
    slip = np.zeros(3)
    searched = False
    for k in range(int(round(duration / DT))):
        t = t0 + k * DT
        stumbling = k * DT < 0.5
        if stumbling:
            v, w = np.array([shove[0], shove[1], 0.0]), shove[2]
        cp, sp = math.cos(sup.pitch), math.sin(sup.pitch)
        R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1.0]]) @ \
            np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        v_est = np.zeros(3) if blind and stumbling else v
        base = BaseState(R_I_B=R, omega_B=np.array([0.0, 0.0, w]), v_B=v_est, p_B=np.array([x, y, 0.40]) - slip)
        # the estimator's view of the camera: the frames come from the true pose
        true_base = BaseState(R_I_B=R, omega_B=base.omega_B, v_B=v, p_B=np.array([x, y, 0.40]))
        out = sup.step(t, DT, _pixels(sup, true_base, target), base, q)
        searched |= out.state == SEARCHING
        if not stumbling and not out.lost:
            return t, searched
        if not stumbling:
            v, w = out.command.v_B, out.command.omega_B[2]
        elif blind:
            slip = slip + v * DT
        x, y, yaw = x + v[0] * DT, y + v[1] * DT, yaw + w * DT
    return None, searched


@pytest.mark.parametrize("blind", [False, True])
@pytest.mark.parametrize("shove", [(-0.8, 1.4, 2.6), (0.6, -1.6, -4.8), (-1.8, -0.4, 6.0)])
def test_after_a_stumble_a_static_target_is_found_again(supervisor, robot, shove, blind):
    """Seen ahead, then the robot is thrown aside and turned away (a stumble: 0.5 s at ``shove``):
    the prediction, the walk back to where it was seen and the scan find it again — also when the
    slip never reached the estimate, so that both the track and the memory are off by it."""
    target = np.array([1.3, 0.1, 0.57])
    _run(supervisor, robot, lambda t: target, 0.0, 1.0)
    np.testing.assert_allclose(supervisor.last_seen_world, target, atol=0.03)
    found, searched = _walk(supervisor, robot, target, shove, 1.0, 40.0, blind)
    assert found is not None, (shove, blind)
    assert found - 1.0 < 6.0  # measured 1.8-5.2 s after the stumble began (the target: 5 s median)


def test_the_scan_images_every_direction_around_it(robot):
    """No memory (the target never seen): whole turns at the scan's pitches; every point 1 m away
    at heights 0.15-1.0 m, at any azimuth, is in the image at some frame of len(scan_pitches) turns."""
    ibvs = build_controller(robot, RunConfig(scenario="static", observer="kalman"))
    sup = Supervisor(ibvs, BehaviourConfig(), robot.nominal_height)
    c = sup.config
    q = np.array(robot.arm.ready_pose)
    azimuths, heights = np.linspace(-math.pi, math.pi, 36, endpoint=False), np.linspace(0.15, 1.0, 8)
    points = np.array([[math.cos(a), math.sin(a), h] for a in azimuths for h in heights])
    seen = np.zeros(len(points), bool)
    yaw, rates, pitches = 0.0, [], []
    turns = len(sup.scan_pitches())
    # pitch slews between turns take a little longer than the turns themselves; first the look
    for k in range(int(round((c.search_look_time + turns * 2 * math.pi / c.search_yaw_rate + 2.0) / DT))):
        cp, sp = math.cos(sup.pitch), math.sin(sup.pitch)
        R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1.0]]) @ \
            np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        base = BaseState(R_I_B=R, omega_B=np.zeros(3), v_B=np.zeros(3), p_B=np.array([0.0, 0.0, 0.40]))
        R_I_C = R @ ibvs.virtual.R_B_C
        Q = (points - (base.p_B + R @ ibvs.virtual.t_B_c)) @ R_I_C
        front = Q[:, 2] > 0.05
        px = ibvs.camera.project(np.where(front[:, None], Q, 1.0))
        seen |= front & ibvs.camera.in_image(px)
        out = sup.step(k * DT, DT, None, base, q)
        assert out.state == SEARCHING and np.all(out.command.v_B == 0)
        rates.append(out.command.omega_B[2])
        pitches.append(sup.pitch)
        yaw += out.command.omega_B[2] * DT
    n_look = int(math.ceil(c.search_look_time / DT - 1e-9))
    assert np.all(np.array(rates[:n_look]) == 0.0) and min(pitches[:n_look]) < -0.9 * c.max_pitch  # looked up
    turning = rates[n_look:]
    assert np.allclose(turning, turning[0]) and abs(turning[0]) == pytest.approx(c.search_yaw_rate)
    assert min(pitches) < -0.9 * c.max_pitch and max(pitches) > 0.9 * c.max_pitch_down
    assert seen.all(), points[~seen]


def test_commands_stay_within_the_limits(supervisor, robot):
    # a target 3 m away 50 degrees to the side: the raw follow command would exceed every limit
    for yaw in (0.0, 1.0):
        out = _run(supervisor, robot, lambda t, yaw=yaw: (1.9 * math.cos(0.9 + yaw), 1.9 * math.sin(0.9 + yaw),
                                                          0.57), 0.0, 0.5, base=_base(yaw=yaw))
        c = supervisor.config
        R = _base(yaw=yaw).R_I_B
        v_body = R.T @ out.command.v_B
        assert -c.max_backward - 1e-9 <= v_body[0] <= c.max_forward + 1e-9
        assert abs(v_body[1]) <= c.max_lateral + 1e-9
        assert abs(out.command.omega_B[2]) <= c.max_yaw_rate + 1e-9


@pytest.mark.parametrize("height, sign", [(0.25, 1.0), (0.75, -1.0)])
def test_low_and_high_targets_lower_or_raise_the_body_and_pitch_toward_them(supervisor, robot, height, sign):
    out = _run(supervisor, robot, lambda t: (1.2, 0.0, height), 0.0, 2.0)
    offset, pitch = out.posture
    assert out.state in (TRACKING, APPROACHING)
    assert np.sign(pitch) == sign and abs(pitch) > 0.15  # nose down for a low target, up for a high one
    assert np.sign(offset) == -sign and abs(offset) >= 0.04


@pytest.mark.parametrize("field, value", [("approach_range", 0.0), ("track_range", 5.0),
                                          ("height_range", (0.01, 0.05)), ("max_yaw_rate", -1.0)])
def test_bad_behaviour_settings_are_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        BehaviourConfig(**{field: value})
