"""The kinematic world runs the same servo stack as full dynamics, behaviours included: its base
follows the yaw rate and posture the behaviours command, so low and turning targets are tracked."""

import math

import numpy as np
import pytest

from quadtrack.experiments.measure.metrics import compute_metrics
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import run_kinematic
from quadtrack.geometry import skew
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.kinematic_world import KinematicWorld
from quadtrack.sim.target_motion import motion_from_dict


def _world():
    motion = motion_from_dict({"start": [1.3, 0.0, 0.57], "segments": [{"duration": 5, "velocity": [0, 0, 0]}]})
    return KinematicWorld(RobotDescription(), motion)


def test_the_base_follows_yaw_rate_and_posture_through_its_lags():
    world = _world()
    lag, plag = world.config.body_lag, world.config.posture_lag
    world.command(np.zeros(3), np.zeros(6), yaw_rate=0.5, posture=(-0.05, 0.1))
    for _ in range(60):
        world.advance(1 / 30)
    T = 2.0
    assert world.yaw == pytest.approx(0.5 * (T - lag * (1 - math.exp(-T / lag))), abs=1e-12)
    assert world.posture[0] == pytest.approx(-0.05 * (1 - math.exp(-T / plag)), abs=1e-12)
    assert world.p_B[2] == pytest.approx(world.robot.nominal_height + world.posture[0], abs=1e-12)
    assert world.base_state().p_B is not None


def test_body_angular_velocity_is_the_attitudes_derivative():
    """``R^T dR/dt = [omega_B]x`` by central differences, with yaw, posture and the trot's oscillation
    all moving (the lags make the posture's rate depend on the held command, so it is held)."""
    world = _world()
    world.command(np.zeros(3), np.zeros(6), yaw_rate=0.6, posture=(0.02, -0.2))
    world.advance(0.4)
    h = 1e-6
    R0, w = world.R_I_B().copy(), world.omega_B()
    state = (world.t, world.yaw, world.yaw_rate, world.posture.copy(), world.p_B.copy(), world.v_B.copy())
    world.advance(h)
    Rp = world.R_I_B().copy()
    world.t, world.yaw, world.yaw_rate, world.posture, world.p_B, world.v_B = state
    world.advance(-h)
    Rm = world.R_I_B().copy()
    W = R0.T @ (Rp - Rm) / (2 * h)
    np.testing.assert_allclose(W, skew(w), atol=1e-6)


def _kinematic(target: dict, duration: float = 20.0):
    config = RunConfig(scenario="custom", world="kinematic", duration=duration, settle=8.0, target=target)
    assert config.behaviours == "full"  # the default observer resolves to the behaviours in this world too
    log, _ = run_kinematic(config)
    return log, compute_metrics(log, config.settle)


def test_a_low_target_is_reached_with_the_behaviours():
    """A grasp point at 0.25 m (the ready hand is at 0.57 m): the body crouches and pitches, the
    target stays in view and the hand reaches it (measured 0.028 m, the trot's 3 deg oscillation
    times the reach)."""
    log, m = _kinematic({"start": [1.3, 0.0, 0.25], "segments": [{"duration": 20, "velocity": [0.2, 0, 0]}]})
    assert not m["target_lost"]
    assert m["ee_target_distance_mean_m"] <= 0.035
    assert np.min(log.data["p_B"][:, 2]) < RobotDescription().nominal_height - 0.05  # it crouched


def test_a_circle_is_tracked():
    """Radius 0.4 m at 0.2 m/s (measured 0.027 m)."""
    r, v = 0.4, 0.2
    wp = [[t, 1.3 + r * math.sin(v / r * t), r * (1 - math.cos(v / r * t)), 0.57] for t in np.arange(0, 20.01, 0.1)]
    _, m = _kinematic({"waypoints": wp})
    assert not m["target_lost"]
    assert m["ee_target_distance_mean_m"] <= 0.035


def test_a_target_out_of_view_is_searched_for_turned_to_and_tracked():
    """A target 90 deg to the left, facing the robot's side: out of view at the start, so the base must
    turn (yaw) to see it, then face the board's heading (measured: found at 3.9 s, the 2.4 s look up
    and down, then the scan's first turn; 0.026 m)."""
    log, m = _kinematic({"start": [0.3, 1.3, 0.57], "yaw": math.pi / 2,
                         "segments": [{"duration": 25, "velocity": [0, 0, 0]}]}, duration=25.0)
    assert m["state_fractions"]["searching"] > 0.03
    assert m["target_acquired_at_s"] is not None and m["target_acquired_at_s"] < 4.5
    assert m["converged_at_s"] is not None
    assert not m["target_lost"]
    assert m["ee_target_distance_mean_m"] <= 0.035
