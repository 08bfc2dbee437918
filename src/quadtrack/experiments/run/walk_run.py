"""A walk: trot the simulated robot at a commanded body velocity (the arm held), measure it
(``experiments.walk_metrics``) and write its files; ``quadtrack walk`` is its command."""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError, require

#: arm poses the walk can hold, by name: ``ArmDescription.ready_pose`` / ``folded_pose``
ARM_POSES = ("ready", "folded")


def walk_world(sensors: str, seed: int, friction: float | None = None):
    """The ``WorldConfig`` of a walk: the sensing profile ``sensors`` (``"ideal"`` or ``"realistic"``,
    ``sim.sensor_models``) drawn from ``seed``; ``friction`` (> 0) fixes the ground's friction instead of
    the profile's draw."""
    from quadtrack.sim.sensor_models import ideal_world, realistic_world
    from quadtrack.sim.world_config import WorldConfig

    require(sensors in ("ideal", "realistic"), ConfigError,
            f"--sensors must be ideal or realistic, got {sensors!r}")
    base = WorldConfig(seed=seed) if friction is None else WorldConfig(seed=seed, ground_friction=friction)
    world = realistic_world(base) if sensors == "realistic" else ideal_world(base)
    if friction is not None:
        world = dataclasses.replace(world, mismatch=dataclasses.replace(world.mismatch, ground_friction_range=None))
    return world


def run_walk(vx: float, vy: float, yaw_rate: float, duration: float, *, backend: str | None = None,
             arm_pose: str = "ready", pushes=(), settle: float = 2.0, world_config=None,
             robot: str = "aliengo-kinova", sensors: str = "ideal", seed: int = 0, friction: float | None = None):
    """Simulate and return ``(runner, metrics, resolved config dict)``.

    ``world_config`` (a ``WorldConfig``) is the world as given; without it the world is the sensing
    profile ``sensors`` (:func:`walk_world`) of ``seed`` and ``friction``.  The controller is scaled to
    the robot, with its own overrides (``experiments.run.config.robot_defaults``)."""
    from quadtrack.experiments.measure.walk_metrics import walk_metrics
    from quadtrack.experiments.run.config import robot_defaults
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.robot.catalog import resolve_robot
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.runner import MultiRateRunner, RunnerConfig
    from quadtrack.sim.target_motion import SegmentMotion

    require(duration > 0, ConfigError, f"--duration must be > 0 s, got {duration}")
    if world_config is None:
        world_config = walk_world(sensors, seed, friction)
    require(arm_pose in ARM_POSES, ConfigError, f"arm pose must be one of {ARM_POSES}, got {arm_pose!r}")
    model = resolve_robot(robot)
    q_arm = None if arm_pose == "ready" else model.description.arm.folded_pose
    scaled = robot_defaults(robot).locomotion
    mpc = scaled.mpc if backend is None else dataclasses.replace(scaled.mpc, backend=backend)
    if world_config.mismatch.ground_friction_range is not None or friction is not None:
        # the controller is told the least friction it may meet (the profile's range, or the one given)
        mpc = dataclasses.replace(mpc, problem=dataclasses.replace(mpc.problem, mu=world_config.least_friction))
    config = dataclasses.replace(scaled, mpc=mpc, q_arm=q_arm)
    runner_config = RunnerConfig(pushes=tuple(pushes))
    # the target is parked out of the way: locomotion alone
    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []), world=world_config, robot=model)
    if q_arm is not None:
        world.reset(q_arm=np.asarray(q_arm))
    from quadtrack.robot.model_reading import controller_description

    ctrl = LocomotionController(controller_description(model, world.desc), config)
    ctrl.set_command(vx, vy, yaw_rate)
    runner = MultiRateRunner(world, ctrl, runner_config, q_arm_hold=q_arm)
    t0 = time.perf_counter()
    runner.run(duration)
    wall = time.perf_counter() - t0
    cmd = np.array([vx, vy, yaw_rate])
    ramp = float(np.max(np.abs(cmd)) / config.max_accel)
    log = runner.log.arrays()
    metrics = walk_metrics(log, command=cmd, steady_start=config.stand_time + ramp + settle,
                           gait_period=config.gait.period, stand_time=config.stand_time,
                           standing_height=world.desc.nominal_height,
                           fall_rule=runner_config.fall, safe_stop=runner.safe_stop,
                           mpc_ms=runner.mpc_ms, mpc_status=runner.mpc_status, wall_s=wall,
                           sim_s=world.time())
    metrics["mpc_backend"] = ctrl.mpc.solver.name
    metrics["ground_friction"] = float(world.mismatch.get("ground_friction", world_config.ground_friction))
    resolved = {"robot": robot, "sensors": sensors, "seed": seed, "world": asdict(world_config),
                "mismatch_drawn": world.mismatch, "command": {"vx": vx, "vy": vy, "yaw_rate": yaw_rate},
                "duration_s": duration,
                "arm_pose": arm_pose, "q_arm_hold": list(runner.q_arm_hold),
                "locomotion": config.to_dict(), "runner": asdict(runner_config),
                "srb": {"mass_kg": ctrl.srb.mass, "inertia_kgm2": ctrl.srb.inertia,
                        "com_body_m": ctrl.com_body.tolist()},
                "physics_dt_s": world.dt}
    return runner, metrics, resolved


def plot_walk(log: dict, path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t"]
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for k, name in enumerate(("x", "y")):
        ax[0].plot(t, log["true_velocity_body"][:, k], label=f"v_{name} true (body)")
        ax[0].plot(t, log["command"][:, k], "--", label=f"v_{name} command")
    ax[0].set_ylabel("m/s")
    ax[0].legend(fontsize=7, ncol=2)
    for k, name in enumerate(("x", "y", "z")):
        ax[1].plot(t, log["est_velocity"][:, k] - log["true_velocity"][:, k], label=f"estimator error v_{name}")
    ax[1].set_ylabel("m/s")
    ax[1].legend(fontsize=7, ncol=3)
    ax[2].plot(t, log["true_rpy"][:, 0], label="roll")
    ax[2].plot(t, log["true_rpy"][:, 1], label="pitch")
    ax[2].plot(t, log["true_omega_body"][:, 2], label="yaw rate")
    ax[2].plot(t, log["command"][:, 2], "--", label="yaw rate command")
    ax[2].set_ylabel("rad, rad/s")
    ax[2].legend(fontsize=7, ncol=4)
    ax[3].plot(t, log["true_position"][:, 2], label="base height (true)")
    ax[3].plot(t, log["est_position"][:, 2], "--", label="base height (estimated)")
    ax[3].set_ylabel("m")
    ax[3].set_xlabel("t (s)")
    ax[3].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path



def write_walk(out: Path, runner, log: dict, resolved: dict, metrics: dict, argv: dict[str, str],
               plot_title: str | None) -> None:
    """The walk's files, into ``out``: ``config.json`` (with the command line ``argv``), ``log.npz``,
    ``mpc_events.json``, ``walk.png`` (unless ``plot_title`` is None) and ``metrics.json``."""
    (out / "config.json").write_text(json.dumps({**resolved, "argv": argv}, indent=2, default=str))
    np.savez_compressed(out / "log.npz", **log)
    events = [{"t": t, "status": s, "message": m} for t, s, m in runner.ctrl.mpc.events]
    (out / "mpc_events.json").write_text(json.dumps(events, indent=2))
    if plot_title is not None:
        plot_walk(log, out / "walk.png", plot_title)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
