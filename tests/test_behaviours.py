"""The behaviour state machine on synthetic images (no simulator), and its commands' limits."""

import math

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.experiments.config import RunConfig
from quadtrack.experiments.kinematic_run import build_controller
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
    assert np.all(np.array(commands)[states == SEARCHING] == 0)


def test_searching_nods_first_then_turns_toward_the_last_bearing(supervisor, robot):
    _run(supervisor, robot, lambda t: (1.3, 0.1, 0.57), 0.0, 1.0)  # seen to the left
    assert supervisor.last_bearing > 0
    q, base = np.array(robot.arm.ready_pose), _base()
    c = supervisor.config
    yaw_rates, pitches = [], []
    t0 = 1.0
    for k in range(int(round((c.predict_time + c.search_pitch_period + 2.0) / DT))):
        out = supervisor.step(t0 + k * DT, DT, None, base, q)
        if out.state == SEARCHING:
            yaw_rates.append(out.command.omega_B[2])
            pitches.append(out.posture[1])
    yaw_rates, pitches = np.array(yaw_rates), np.array(pitches)
    n_nod = int(c.search_pitch_period / DT)
    assert np.all(yaw_rates[:n_nod - 1] == 0)  # first a nod in place, up and down
    assert pitches[:n_nod].min() < -0.5 * c.max_pitch and pitches[:n_nod].max() > 0.5 * c.max_pitch
    assert np.all(yaw_rates[n_nod + 1:] == pytest.approx(c.search_yaw_rate))  # then turning left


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
