"""The safe stop from a fast trot: a fault outside the locomotion loops brakes, then stands (sim.runner)."""

import dataclasses

import numpy as np
import pytest

from quadtrack.experiments.run.walk_run import walk_world
from quadtrack.locomotion.controller import LocomotionConfig, LocomotionController
from quadtrack.robot.catalog import resolve_robot
from quadtrack.robot.model_reading import controller_description
from quadtrack.sim.mujoco_world import MujocoWorld
from quadtrack.sim.runner import MultiRateRunner, RunnerConfig
from quadtrack.sim.target_motion import SegmentMotion


def _trotting_runner(speed: float, seed: int):
    model = resolve_robot("aliengo-kinova")
    q_arm = model.description.arm.ready_pose  # the servo's pose: the heaviest forward load
    world_config = walk_world("realistic", seed)
    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []), world=world_config, robot=model)
    mpc = LocomotionConfig().mpc
    mpc = dataclasses.replace(mpc, problem=dataclasses.replace(mpc.problem, mu=world_config.least_friction))
    ctrl = LocomotionController(controller_description(model, world.desc), LocomotionConfig(mpc=mpc, q_arm=q_arm))
    ctrl.set_command(speed, 0.0, 0.0)
    return world, MultiRateRunner(world, ctrl, RunnerConfig(log=False), q_arm_hold=q_arm)


@pytest.mark.closed_loop
def test_a_safe_stop_from_1_mps_brakes_and_stands():
    """Seed 0 draws a 0.51 friction floor: a PD stand latched at 1 m/s there fell to 0.15 m."""
    world, runner = _trotting_runner(1.0, seed=0)
    runner.run(3.0)
    assert np.hypot(*world.data.qvel[:2]) > 0.85
    runner.latch_exception(world.time(), "servo", RuntimeError("a servo fault"))
    assert runner.safe_state.action == "brake" and runner.braking
    runner.run(3.0)
    assert not runner.braking and runner.stand_t is not None  # it stood
    assert 0.5 < runner.stand_t - runner.safe_state.t < 2.5     # after decelerating at max_accel
    assert world.data.qpos[2] > 0.37                            # standing height, not on its belly
    assert np.linalg.norm(world.data.qvel[:3]) < 0.02


def test_a_locomotion_fault_stands_at_once_and_a_second_fault_ends_a_brake():
    world, runner = _trotting_runner(0.3, seed=1)
    runner.run(0.2)
    runner.latch_exception(world.time(), "MPC", RuntimeError("an MPC fault"))
    assert runner.safe_state.action == "stand" and not runner.braking
    world, runner = _trotting_runner(0.3, seed=1)
    runner.run(0.2)
    runner.latch_exception(world.time(), "arm controller", RuntimeError("an arm fault"))
    assert runner.braking
    runner.latch_exception(world.time(), "estimator", RuntimeError("then the estimator"))
    assert not runner.braking and runner.safe_state.cause == "exception"
    assert runner.stand_t == pytest.approx(world.time())
