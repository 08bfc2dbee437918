"""Closed-loop statements of the IBVS core in the kinematic world (paper gains, default 3 deg / 2 Hz)."""

import dataclasses
import functools

import numpy as np
import pytest

from checks import falls_behind
from quadtrack.experiments.measure.metrics import compute_metrics
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.kinematic_run import run_kinematic
from quadtrack.experiments.run.scenarios import get_scenario
from quadtrack.sim.kinematic_world import KinematicWorldConfig


def _run(name, observer="sto", **kinematic):
    """A fresh run of a scenario in the kinematic world: (log, metrics and the run's ``settle_s``)."""
    sc = get_scenario(name)
    config = RunConfig(scenario=name, world="kinematic", observer=observer,
                       duration=sc.duration, target=sc.motion.to_dict(),
                       kinematic=dataclasses.replace(KinematicWorldConfig(), **kinematic))
    log, _ = run_kinematic(config)
    return log, {**compute_metrics(log, config.settle), "settle_s": config.settle}


@functools.cache
def _shared_run(name, observer="sto"):
    """``_run`` once per module and arguments, for the tests that only read the run (deterministic:
    the same arguments give the same arrays, ``test_same_seed_same_result``)."""
    return _run(name, observer)


@pytest.mark.parametrize("name", ["line-0.3", "line-0.5"])
def test_straight_lines_are_tracked_with_sto(name):
    _, m = _shared_run(name)
    assert m["velocity_error_mean_mps"] <= 0.03
    assert m["ee_target_distance_mean_m"] <= 0.035
    assert not m["target_lost"]


@pytest.mark.parametrize("name", ["line-0.3", "line-0.5"])
def test_without_sto_the_loop_falls_behind(name):
    log, m = _shared_run(name, observer="none")
    falls_behind(log, m, m["settle_s"], 0.5)  # measured 0.95 m (line-0.3) and 2.8 m (line-0.5) at settle


def test_the_falling_behind_check_refuses_a_run_that_keeps_up_or_loses_the_target():
    """The check above can fail: the STO run keeps up, and a woSTO run whose target leaves the view
    (it turns off sideways at 2.5 s) loses it."""
    log, m = _shared_run("line-0.3")
    with pytest.raises(AssertionError):
        falls_behind(log, m, m["settle_s"], 0.5)
    wp = [[0, 1.3, 0, 0.57], [2.5, 1.3, 0, 0.57], [2.8, 1.3, 3.0, 0.57], [10, 1.3, 3.0, 0.57]]
    config = RunConfig(scenario="custom", world="kinematic", observer="none", duration=5.0, settle=2.0,
                       target={"waypoints": wp})
    log, _ = run_kinematic(config)
    m = compute_metrics(log, config.settle)
    assert m["target_lost"]
    with pytest.raises(AssertionError):
        falls_behind(log, m, 2.0, 0.0)


def test_accelerating_target_velocity_is_estimated():
    _, m = _run("accel-0.03")
    assert m["velocity_error_mean_mps"] <= 0.03
    # On the slower ramp the estimate follows the velocity while it still grows, not only its end value.
    log, _ = _run("accel-0.015")
    d = log.data
    ramp = (d["t"] > 6) & (d["t"] < 19)
    err = np.abs(d["v_T_hat"][ramp, 0] - d["target_velocity"][ramp, 0])
    assert err.max() < 0.04
    assert np.all(np.diff(d["v_T_hat"][ramp, 0][::15]) > 0)


def test_s_curve_and_static_are_tracked():
    _, m = _run("s-curve")
    assert m["ee_target_distance_mean_m"] <= 0.04
    _, m = _run("static")
    assert m["ee_target_distance_mean_m"] <= 0.03


def test_without_base_oscillation_tracking_is_exact():
    _, m = _run("line-0.3", roll_amplitude=0.0, pitch_amplitude=0.0)
    assert m["ee_target_distance_mean_m"] < 0.005
    assert m["velocity_error_mean_mps"] < 0.002


def test_same_seed_same_result():
    a, _ = _run("line-0.3", pixel_noise=0.5)
    b, _ = _run("line-0.3", pixel_noise=0.5)
    np.testing.assert_array_equal(a.data["ee"], b.data["ee"])


@pytest.mark.parametrize("name", ["static", "line-0.3"])
def test_a_hidden_target_is_a_loss_episode_of_the_targets_doing_and_is_regained(name):
    """``hidden: [[8, 9]]``: the camera sees nothing for 1 s; the servo declares the loss after its
    dropout bridge, regains the target at the first frame after 9 s and tracks again."""
    sc = get_scenario(name)
    target = sc.motion.to_dict() | {"hidden": [[8.0, 9.0]]}
    config = RunConfig(scenario=name, world="kinematic", duration=16.0, settle=8.0, target=target)
    log, _ = run_kinematic(config)
    m = compute_metrics(log, config.settle)
    (ev,) = m["lost_events"]
    assert 8.0 < ev["start_s"] <= 8.0 + config.ibvs.max_dropout + 1.5 * config.rates.servo_dt
    assert 9.0 < ev["end_s"] <= 9.0 + 1.5 * config.rates.servo_dt
    assert ev["target_caused"] and m["reacquisitions"] == 1 and m["acquisitions"] == 2
    assert not log.data["target_visible"][(log.data["t"] > 8.0) & (log.data["t"] < 9.0)].any()
    assert m["convergence_time_s"] is not None and m["converged_at_s"] < 8.0
    assert m["tracked_fraction"] >= 0.95
