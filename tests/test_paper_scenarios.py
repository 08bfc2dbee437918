"""The paper's scenarios in full dynamics from images, paper mode (its STO and law), whole runs.

Bounds are about twice what the runs give (README's table; measured values in the comments), so a
regression of the paper mode shows here rather than only in the README.
"""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.experiments.measure.metrics import compute_metrics  # noqa: E402
from quadtrack.experiments.run.config import RunConfig  # noqa: E402
from quadtrack.experiments.run.dynamic_run import run_dynamic  # noqa: E402
from quadtrack.experiments.run.scenarios import get_scenario  # noqa: E402

#: scenario -> (distance mean, velocity error mean) measured over t >= 10 s (m, m/s)
MEASURED = {"static": (0.0065, 0.0074), "line-0.3": (0.0082, 0.0090), "line-0.5": (0.0094, 0.0091),
            "accel-0.015": (0.0083, 0.0098), "accel-0.03": (0.0088, 0.0092), "s-curve": (0.0078, 0.0075)}


def test_the_paper_mode_starts_tracking_from_images():
    """The first 2 s of line-0.3 in the paper mode from rendered images: the markers are seen in every
    frame, the servo tracks from its first frame, the base walks after the target and the STO's
    estimate rises from zero towards 0.3 m/s (measured 0.15 m/s at 2 s, command 0.41 m/s)."""
    from quadtrack.servo.states import TRACKING

    sc = get_scenario("line-0.3")
    config = RunConfig(scenario=sc.name, observer="sto", duration=2.0, settle=1.0, target=sc.motion.to_dict())
    log, _, outcome = run_dynamic(config)
    d, m = log.data, compute_metrics(log, config.settle)
    assert not outcome.fell and outcome.safe_stop is None
    assert m["target_in_view_fraction"] == 1.0 and np.all(d["state"] == TRACKING)
    assert 0.08 < d["v_T_hat"][-1, 0] < 0.25 and abs(d["v_T_hat"][-1, 1]) < 0.05
    assert 0.25 < d["v_B_cmd"][-1, 0] < 0.6


@pytest.mark.closed_loop
@pytest.mark.parametrize("name", ["line-0.5", "accel-0.015", "accel-0.03", "s-curve"])
def test_paper_scenario_tracks_within_twice_the_measured_error(name):
    sc = get_scenario(name)
    config = RunConfig(scenario=name, observer="sto", duration=sc.duration, target=sc.motion.to_dict())
    log, _, outcome = run_dynamic(config)
    m = compute_metrics(log, config.settle)
    distance, velocity = MEASURED[name]
    assert not outcome.fell and outcome.safe_stop is None
    assert m["target_in_view_fraction"] == 1.0
    assert m["ee_target_distance_mean_m"] < 2 * distance
    assert m["velocity_error_mean_mps"] < 2 * velocity
    assert m["tracked_fraction"] == 1.0


@pytest.mark.closed_loop
def test_grasps_a_moving_target():
    sc = get_scenario("grasp-0.1")
    config = RunConfig(scenario=sc.name, observer="sto", duration=sc.duration, target=sc.motion.to_dict(),
                       grasp=True)
    _, _, outcome = run_dynamic(config)
    assert outcome.grasp_success and outcome.grasp_error_m < GRASP_ERROR_BOUND


#: about twice the grasp-0.1 error measured in the paper mode (0.0117 m)
GRASP_ERROR_BOUND = 0.025


@pytest.mark.closed_loop
def test_tracks_through_latency_dropped_frames_and_image_noise():
    """``--latency 0.05 --drop 0.1 --pixel-noise 2`` on line-0.3 (measured: 0.0084 m, 0.0109 m/s,
    features usable in 88.8 % of the frames, the dropouts bridged)."""
    import dataclasses

    sc = get_scenario("line-0.3")
    config = RunConfig(scenario=sc.name, observer="sto", duration=20.0, target=sc.motion.to_dict())
    sim = config.sim
    sim = dataclasses.replace(sim, camera_timing=dataclasses.replace(sim.camera_timing, latency=0.05,
                                                                     drop_probability=0.1),
                              noise=dataclasses.replace(sim.noise, pixel=2.0))
    log, _, outcome = run_dynamic(dataclasses.replace(config, sim=sim))
    m = compute_metrics(log, config.settle)
    assert not outcome.fell and not m["target_lost"]
    assert m["ee_target_distance_mean_m"] < 0.017
    assert m["velocity_error_mean_mps"] < 0.022
    assert 0.8 < m["target_in_view_fraction"] < 0.95
