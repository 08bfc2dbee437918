"""The paper's loop in full dynamics, from rendered images: short runs with real assertions."""

import os

import numpy as np
import pytest

from checks import falls_behind

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.experiments.measure.metrics import compute_metrics  # noqa: E402
from quadtrack.experiments.run.config import RunConfig  # noqa: E402
from quadtrack.experiments.run.dynamic_run import run_dynamic  # noqa: E402
from quadtrack.experiments.run.scenarios import get_scenario  # noqa: E402


def _config(name, duration, **kw):
    """The paper's mode: its STO (or woSTO) and its law, no behaviours around it."""
    sc = get_scenario(name)
    kw.setdefault("observer", "sto")
    return RunConfig(scenario=name, world="dynamic", duration=duration, settle=duration / 2,
                     target=sc.motion.to_dict(), grasp=sc.grasp, **kw)


@pytest.mark.closed_loop
def test_tracks_a_moving_target_from_images():
    config = _config("line-0.3", 9.0)
    log, _, outcome = run_dynamic(config)
    d = log.data
    dist = np.linalg.norm(d["ee"] - d["target"], axis=1)
    assert not outcome.fell and outcome.mpc_failures == 0
    assert d["lost"].mean() < 0.05  # the detector sees the markers almost every frame
    assert dist[-1] < 0.02 and dist[-30:].mean() < dist[:30].mean() / 20  # closes the gap (measured 0.008 m at 9 s)
    late = d["t"] > 7.0
    np.testing.assert_allclose(d["v_T_hat"][late, 0], 0.3, atol=0.06)  # STO estimate from images
    # the base keeps up with the target
    assert abs(d["v_B"][late, 0].mean() - 0.3) < 0.08


@pytest.mark.closed_loop
def test_target_leaving_the_view_stops_the_robot_safely():
    wp = [[0, 1.3, 0, 0.57], [2.5, 1.3, 0, 0.57], [2.8, 1.3, 3.0, 0.57], [10, 1.3, 3.0, 0.57]]
    config = RunConfig(scenario="custom", world="dynamic", duration=5.0, settle=2.0, target={"waypoints": wp},
                       features="ground-truth", observer="sto")  # the paper's law: a lost target stops it
    log, _, outcome = run_dynamic(config)
    d = log.data
    m = compute_metrics(log, config.settle)
    lost = d["lost"] > 0.5
    assert m["target_lost"] and lost[-30:].all()
    assert np.all(d["v_B_cmd"][lost] == 0) and np.all(d["q_arm_dot_cmd"][lost] == 0)
    assert np.all(np.isfinite(d["v_B_cmd"])) and np.all(np.isfinite(d["v_T_hat"]))
    assert not outcome.fell
    assert np.linalg.norm(d["v_B"][-10:, :2].mean(axis=0)) < 0.1  # the base has stopped (trotting in place)


@pytest.mark.closed_loop
def test_without_the_observer_the_robot_falls_behind():
    log, _, _ = run_dynamic(_config("line-0.3", 15.0, observer="none"))
    falls_behind(log, compute_metrics(log, 8.0), 8.0, 0.5)  # measured 0.93-1.06 m behind, 0.009 m aside


@pytest.mark.closed_loop
def test_grasps_a_static_target():
    _, _, outcome = run_dynamic(_config("grasp-static", 20.0))
    assert outcome.grasp_success and outcome.grasp_error_m < 0.03


@pytest.mark.closed_loop
def test_grasps_from_bounding_box_corners():
    """The paper's detector path: the feature points are the corners of the object's box."""
    _, _, outcome = run_dynamic(_config("grasp-static", 15.0, detector="bbox"))
    assert outcome.grasp_success and outcome.grasp_error_m < 0.03


def test_kernel_warm_up_leaves_the_world_as_it_was():
    """warm_up_kernels only reads the world: state, commands and the noise generator are unchanged."""
    import dataclasses

    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import warm_up_kernels
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import motion_from_dict
    from quadtrack.sim.world_config import SensorNoise

    scenario = get_scenario("line-0.3")
    config = RunConfig(scenario=scenario.name, duration=2.0, settle=1.0, target=scenario.motion.to_dict(),
                       features="ground-truth")
    sim = dataclasses.replace(config.sim, noise=SensorNoise(gyro=0.01, accel=0.05, joint_pos=1e-3, joint_vel=0.01))
    world = MujocoWorld(motion_from_dict(config.target), config.robot, sim)
    qpos, ctrl = world.data.qpos.copy(), world.data.ctrl.copy()
    noise = world.noise_state
    assert warm_up_kernels(config, config.robot, world) > 0
    np.testing.assert_array_equal(world.data.qpos, qpos)
    np.testing.assert_array_equal(world.data.ctrl, ctrl)
    assert world.noise_state == noise
    world.close()


def test_a_run_without_a_grasp_holds_the_gripper_open_at_the_approach_width():
    # the world starts the fingers half open (0.045 m of 0.09); the servo then holds them at
    # grasp_config.open_width, so that the object at the grasp point fits between them
    config = _config("line-0.3", 1.0, features="ground-truth")
    assert not config.grasp and config.grasp_config.open_width == 0.08
    log, _, _ = run_dynamic(config)
    opening = log.data["gripper_opening"]
    assert opening[0] < 0.07  # still opening at the first logged tick (measured 0.066)
    assert opening[-1] == pytest.approx(0.08, abs=1e-3)
