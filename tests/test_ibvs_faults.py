"""Bad input and lost targets: typed errors or a recorded loss with zero commands, never NaN."""

import numpy as np
import pytest

from quadtrack.experiments.measure.metrics import compute_metrics
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import build_controller, run_kinematic
from quadtrack.state import BaseState


@pytest.fixture
def controller(robot):
    return build_controller(robot, RunConfig(scenario="static", observer="sto"))


BASE = BaseState(R_I_B=np.eye(3), omega_B=np.zeros(3), v_B=np.zeros(3))
GOOD = np.array([[300.0, 200.0], [340.0, 200.0], [340.0, 240.0], [300.0, 240.0]])


@pytest.mark.parametrize("pixels", [None, GOOD[:3], np.full((4, 2), np.nan), GOOD.ravel()])
def test_unusable_features_give_a_lost_target_and_zero_commands(controller, robot, pixels):
    q = np.array(robot.arm.ready_pose)
    out = controller.step(0.0, 1 / 30, pixels, BASE, q)
    assert out.lost and out.reason
    assert np.all(out.command.v_B == 0) and np.all(out.command.q_arm_dot == 0)
    assert np.all(np.isfinite(out.command.v_B))


def test_observer_restarts_after_a_loss(controller, robot):
    q = np.array(robot.arm.ready_pose)
    for _ in range(5):
        controller.step(0.0, 1 / 30, GOOD, BASE, q)
    controller.step(1.0, 1 / 30, None, BASE, q)  # missing for longer than the dropout bridge
    shifted = GOOD + 20.0
    out = controller.step(1.1, 1 / 30, shifted, BASE, q)
    np.testing.assert_allclose(controller.observer.h_hat, out.h_o, atol=1e-3)  # re-initialised at h_o


def test_a_short_dropout_is_bridged_without_restarting_the_observer(controller, robot):
    q = np.array(robot.arm.ready_pose)
    for k in range(5):
        good = controller.step(k / 30, 1 / 30, GOOD, BASE, q)
    y_before = controller.observer.y.copy()
    out = controller.step(5 / 30, 1 / 30, None, BASE, q)
    assert not out.lost and out.coasting
    np.testing.assert_array_equal(out.command.v_B, good.command.v_B)  # the last command is held
    np.testing.assert_array_equal(controller.observer.y, y_before)
    late = controller.step(5 / 30 + 0.5, 1 / 30, None, BASE, q)
    assert late.lost and np.all(late.command.v_B == 0)


def test_target_leaving_the_view_stops_the_robot():
    # The target dashes 3 m sideways at t = 8 s: out of the field of view.
    wp = [[0, 1.3, 0, 0.57], [8, 1.3, 0, 0.57], [8.5, 1.3, 3.0, 0.57], [15, 1.3, 3.0, 0.57]]
    config = RunConfig(scenario="custom", world="kinematic", duration=15.0, settle=5.0, target={"waypoints": wp},
                       behaviours="paper")  # the paper's law alone: a lost target stops it (the behaviours search)
    log, _ = run_kinematic(config)
    m = compute_metrics(log, config.settle)
    d = log.data
    assert m["target_lost"] and m["target_in_view_fraction"] < 0.8
    lost = d["lost"] > 0.5
    assert np.all(d["v_B_cmd"][lost] == 0) and np.all(d["q_arm_dot_cmd"][lost] == 0)
    assert np.all(np.isfinite(d["v_B_cmd"])) and np.all(np.isfinite(d["q_arm_dot_cmd"]))
    assert np.linalg.norm(d["v_B"][-1]) < 1e-3  # the body has stopped
    assert any("no detection" in r for _, r in log.reasons)


def test_start_up_before_the_first_detection_is_acquisition_not_a_loss():
    """Camera latency at start-up: the servo has nothing yet.  That is acquisition (timed by
    target_acquired_at_s), not target_lost; a loss after the target was seen still counts."""
    from quadtrack.experiments.measure.run_log import RunLog

    n = 60
    log = RunLog(n, 6)
    log.data["t"][:] = np.arange(n) / 30.0
    log.data["lost"][:2] = 1.0           # the first two frames had not arrived
    m = compute_metrics(log, settle=0.5)
    assert not m["target_lost"] and m["target_acquired_at_s"] == pytest.approx(2 / 30.0)
    log.data["lost"][40:50] = 1.0        # then gone for longer than the dropout it bridges
    assert compute_metrics(log, settle=0.5)["target_lost"]
    log.data["lost"][:] = 1.0            # never seen at all
    m = compute_metrics(log, settle=0.5)
    assert m["target_lost"] and m["target_acquired_at_s"] is None
