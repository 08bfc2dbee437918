"""The closed loop in the kinematic world: servo at ``rates.servo_hz``, world integrated in between.

The servo is the same stack as in full dynamics (``controller_stack``): the paper's law alone, or
the behaviours around it, whose yaw rate and posture the kinematic base follows."""

from __future__ import annotations

import time
from pathlib import Path

from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.experiments.run.config import RunConfig
from quadtrack.experiments.run.controller_stack import build_controller, build_supervisor
from quadtrack.interrupt import requested as interrupt_requested
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.kinematic_world import KinematicWorld
from quadtrack.sim.target_motion import motion_from_dict
from quadtrack.sim.target_scene import servo_feature_offsets

__all__ = ["build_controller", "run_kinematic"]


def run_kinematic(config: RunConfig, robot: RobotDescription | None = None,
                  out_dir: Path | None = None) -> tuple[RunLog, float]:
    """Run the loop; returns the log and the wall time (s) of the loop itself.  With ``out_dir``
    the log streams its rows to disk there as it goes (``RunLog``'s spool)."""
    robot = robot or config.robot
    motion = motion_from_dict(config.target)
    # the target's points from the layout the servo's virtual points take (``sim.target_scene``)
    world = KinematicWorld(robot, motion, config.kinematic, seed=config.seed,
                           feature_offsets=servo_feature_offsets(config.sim, config.detector))
    controller = build_controller(robot, config)
    supervisor = build_supervisor(config, robot, controller)
    dt = config.rates.servo_dt
    steps = int(round(config.duration / dt))
    log = RunLog(steps, robot.arm.dof, spool=None if out_dir is None else out_dir / ".log-spool")
    start = time.perf_counter()
    done = 0
    for k in range(steps):
        if interrupt_requested():
            break  # Ctrl-C: keep what has been run (the outputs say "interrupted")
        base = world.base_state()
        pixels = None if motion.hidden_at(world.t) else world.detect()  # occluded: the camera sees nothing
        if supervisor is None:
            out = controller.step(world.t, dt, pixels, base, world.q_arm)
        else:
            out = supervisor.step(world.t, dt, pixels, base, world.q_arm)
        world.command(out.command.v_B, out.command.q_arm_dot, float(out.command.omega_B[2]), out.posture)
        log.record(k, t=world.t, out=out, base=base, q_arm=world.q_arm, ee=world.end_effector_world(),
                   target=world.target_position(), target_velocity=world.target_velocity(), p_B=world.p_B,
                   state=None if supervisor is None else out.state, visible=pixels is not None)
        world.advance(dt)
        done = k + 1
    log.truncate(done)
    return log, time.perf_counter() - start
