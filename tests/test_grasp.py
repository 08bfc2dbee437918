"""When to close the gripper, and what a miss does (arm.grasp)."""

import pytest

from quadtrack.arm.grasp import GraspConfig, GraspController
from quadtrack.errors import ConfigError

DT = 1 / 30


def _drive(g, t0, t1, metric, opening):
    """Step ``g`` from t0 to t1 with a constant metric error and finger opening; the commands."""
    out, t = [], t0
    while t < t1 - 1e-9:
        out.append((t, g.update(t, metric, True, opening)))
        t += DT
    return out


def test_closes_after_the_dwell_and_holds_when_the_fingers_stop_on_the_object():
    g = GraspController()
    c = g.config
    cmds = _drive(g, 0.0, c.dwell + 3 * DT, 0.01, opening=c.open_width)
    closed_at = next(t for t, u in cmds if u == 0.0)
    assert closed_at == pytest.approx(c.dwell, abs=DT + 1e-9) and g.state == "closing"
    # the 4 cm object between the fingers
    _drive(g, c.dwell + 3 * DT, c.dwell + 3 * DT + c.settle + DT, 0.01, opening=0.04)
    assert g.held and g.attempts == 1


def test_a_miss_reopens_and_retries_up_to_max_attempts():
    g = GraspController(GraspConfig(max_attempts=2))
    c = g.config
    _drive(g, 0.0, c.dwell + 2 * DT, 0.01, opening=c.open_width)
    assert g.state == "closing"
    # the fingers shut on nothing: reopened after settle, the dwell starts again
    cmds = _drive(g, c.dwell + 2 * DT, c.dwell + 2 * DT + c.settle + 2 * DT, 0.01, opening=0.0)
    assert cmds[-1][1] == c.open_width and g.state == "approach" and len(g.missed_at) == 1
    _drive(g, 2.0, 3.0, 0.01, opening=0.0)  # second close, second miss
    assert g.attempts == 2 and len(g.missed_at) == 2
    assert all(u == c.open_width for _, u in _drive(g, 3.0, 5.0, 0.0, opening=0.0))  # no third close
    assert g.attempts == 2


def test_off_target_or_lost_never_closes_and_without_an_encoder_a_close_holds():
    g = GraspController()
    assert all(u == g.config.open_width for _, u in _drive(g, 0.0, 2.0, 0.02, None))
    assert all(u == g.config.open_width for _, u in _drive(g, 2.0, 4.0, None, None))
    _drive(g, 4.0, 5.0 + g.config.settle, 0.005, None)
    assert g.held


def test_bad_settings_are_refused():
    with pytest.raises(ConfigError, match="min_held_opening"):
        GraspConfig(min_held_opening=0.5)
