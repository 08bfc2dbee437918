"""The behaviours in full dynamics: found aside, predicted and re-acquired, low and high targets.

Ground-truth features (the named ablation) keep these runs short; the image path of the same
behaviours is measured by ``quadtrack sweep motions`` (README).
"""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.experiments.run.config import RunConfig  # noqa: E402
from quadtrack.experiments.run.dynamic_run import run_dynamic  # noqa: E402
from quadtrack.servo.states import LOST, SEARCHING, TRACKING  # noqa: E402


def _run(target, duration, features="ground-truth", **kw):
    config = RunConfig(scenario="custom", duration=duration, settle=duration / 2, target=target, features=features,
                       **kw)
    assert config.behaviours == "full" and config.observer == kw.get("observer", "kalman")  # the defaults
    log, _, outcome = run_dynamic(config)
    d = log.data
    return d, np.linalg.norm(d["ee"] - d["target"], axis=1), outcome


def test_a_target_out_of_view_is_searched_for_by_looking_then_turning_in_place():
    """The first 5 s with the target 63 degrees to the left, never seen before: the servo searches in
    place (nothing to walk back to), never walking blind: it looks up and down ahead, then turns toward
    the left and finds the target within the first quarter turn."""
    target = {"start": [0.6, 1.2, 0.50], "yaw": 1.107, "segments": [{"duration": 100, "velocity": [0.1, 0, 0]}]}
    d, _, outcome = _run(target, 5.0)
    assert not outcome.fell
    searching = d["state"] == SEARCHING
    assert searching[0] and np.all(d["v_B_cmd"][searching] == 0)
    look = d["t"] < 2.0
    assert d["pitch"][look].min() < -0.2  # looked up first
    assert d["omega_B"][searching & ~look][:, 2].mean() > 0.2  # then turned left, toward the target's side
    seen = np.flatnonzero(d["lost"] < 0.5)
    assert seen.size and d["t"][seen[0]] < 4.5


@pytest.mark.closed_loop
def test_a_target_placed_aside_is_found_and_tracked():
    # 1.3 m away at 63 degrees to the left, out of the 69-degree view, walking at 0.1 m/s
    target = {"start": [0.6, 1.2, 0.50], "yaw": 1.107, "segments": [{"duration": 100, "velocity": [0.1, 0, 0]}]}
    d, dist, outcome = _run(target, 18.0)
    assert not outcome.fell
    assert d["state"][0] == SEARCHING
    seen = np.flatnonzero(d["lost"] < 0.5)
    assert seen.size and d["t"][seen[0]] < 5.5  # found after one nod and a quarter turn (measured 4.1 s)
    assert dist[d["t"] > 14].max() < 0.025  # measured 0.014 m


@pytest.mark.closed_loop
def test_a_hidden_target_is_predicted_then_reacquired():
    target = {"start": [1.3, 0.0, 0.57], "segments": [{"duration": 100, "velocity": [0.3, 0, 0]}],
              "hidden": [[6.0, 8.0]]}
    d, dist, outcome = _run(target, 14.0)
    t = d["t"]
    assert not outcome.fell
    during = (t > 6.4) & (t < 8.0)
    assert np.all(d["state"][during] == LOST)  # out of sight: following the prediction, not searching
    np.testing.assert_allclose(d["v_B_cmd"][during, 0], 0.28, atol=0.03)  # still walking with it (0.27-0.29)
    assert dist[during].max() < 0.035  # the prediction keeps the hand near the target (measured 0.019 m)
    after = t > 9.0
    assert np.all(d["state"][after] == TRACKING)  # re-acquired
    assert dist[t > 10.0].max() < 0.025  # and tracked again within 2 s (measured 0.014 m)


@pytest.mark.closed_loop
@pytest.mark.parametrize("height", [0.25, 0.85])
def test_low_and_high_targets_are_reached(height):
    target = {"start": [1.2, 0.0, height], "segments": [{"duration": 100, "velocity": [0, 0, 0]}]}
    d, dist, outcome = _run(target, 12.0)
    assert not outcome.fell
    assert dist[d["t"] > 8].max() < (0.02 if height < 0.5 else 0.035)  # measured 0.010 m, 0.021 m
    pitch = d["pitch"][d["t"] > 8].mean()
    assert (pitch > 0.18) if height < 0.5 else (pitch < -0.23)  # nose down (0.22 rad commanded), up (-0.27)


@pytest.mark.closed_loop
@pytest.mark.parametrize("observer, bound", [("kalman", 0.02), ("sto", None)])
def test_kalman_observer_on_a_circle_from_images(observer, bound):
    """The issue's circle (radius 0.4 m at 0.2 m/s): the kalman observer's velocity error mean is
    well under 0.03 m/s; the paper's STO, in the same behaviours, is not."""
    ts = np.arange(0.0, 25.0, 0.02)
    w = 0.2 / 0.4
    wp = [[float(t), 1.3 + 0.4 * np.sin(w * t), 0.4 - 0.4 * np.cos(w * t), 0.57] for t in ts]
    d, dist, outcome = _run({"waypoints": wp}, 24.0, features="image", observer=observer, behaviours="full")
    err = np.linalg.norm(d["v_T_hat"] - d["target_velocity"], axis=1)[d["t"] > 4.0].mean()
    assert not (d["lost"] > 0.5).any()
    if bound is None:
        # the STO lags on the depth axis (measured 0.081 m/s), yet estimates: an observer that
        # estimates nothing errs by the target's speed, 0.2 m/s; and the hand follows the circle
        assert 0.06 < err < 0.11
        assert dist[d["t"] > 6.0].mean() < 0.06  # measured 0.037 m
    else:
        assert err < bound  # measured 0.012 m/s (the target: 0.03)
        assert dist[d["t"] > 6.0].mean() < 0.015  # measured 0.008 m
