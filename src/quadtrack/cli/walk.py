"""``quadtrack walk``: trot the simulated robot at a commanded body velocity, write config, log, plot, metrics.

Example: ``quadtrack walk --vx 0.4 --duration 20 --out runs/walk`` writes ``config.json``, ``log.npz``,
``walk.png`` and ``metrics.json`` (see ``locomotion.walk_metrics``) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.robot.description import RobotDescription

#: arm poses the walk can hold, by name: ``ArmDescription.ready_pose`` / ``folded_pose``
ARM_POSES = ("ready", "folded")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadtrack import validation

    parser.add_argument("--vx", type=validation.finite_float, default=0.3, help="forward body velocity (m/s)")
    parser.add_argument("--vy", type=validation.finite_float, default=0.0, help="lateral body velocity (m/s)")
    parser.add_argument("--yaw-rate", type=validation.finite_float, default=0.0, help="yaw rate (rad/s)")
    parser.add_argument("--duration", type=validation.positive_float, default=10.0, help="simulated time (s)")
    parser.add_argument("--out", type=Path, default=Path("runs/walk"), help="output directory")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out folder")
    parser.add_argument("--backend", default=None, help="QP backend (default: qp_solvers.DEFAULT_BACKEND)")
    parser.add_argument("--arm-pose", default="folded", choices=ARM_POSES,
                        help="arm pose held while walking (default folded; ready: the servo's pose)")
    parser.add_argument("--push-force", type=validation.finite_float, default=0.0,
                        help="lateral push on the base (N), world +y")
    parser.add_argument("--push-time", type=validation.non_negative_float, default=5.0, help="push start (s)")
    parser.add_argument("--push-duration", type=validation.non_negative_float, default=0.1,
                        help="push duration (s)")
    parser.add_argument("--settle", type=validation.non_negative_float, default=2.0,
                        help="time after the command ramp before the steady-state window (s)")
    parser.add_argument("--no-plot", action="store_true", help="skip the plot")


#: Longest walk (s of simulated time) and largest commanded speeds (m/s, rad/s) the command accepts.
MAX_DURATION = 3600.0
MAX_SPEED = 2.0
MAX_YAW_RATE = 3.0


def run_walk(vx: float, vy: float, yaw_rate: float, duration: float, *, backend: str | None = None,
             arm_pose: str = "ready", pushes=(), settle: float = 2.0, world_config=None):
    """Simulate and return ``(runner, metrics, resolved config dict)``."""
    from quadtrack.locomotion.controller import LocomotionConfig, LocomotionController
    from quadtrack.locomotion.mpc import MpcConfig
    from quadtrack.locomotion.runner import LocomotionRunner, RunnerConfig
    from quadtrack.locomotion.walk_metrics import walk_metrics
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import SegmentMotion

    require(duration > 0, ConfigError, f"--duration must be > 0 s, got {duration}")
    mpc = MpcConfig() if backend is None else MpcConfig(backend=backend)
    require(arm_pose in ARM_POSES, ConfigError, f"arm pose must be one of {ARM_POSES}, got {arm_pose!r}")
    q_arm = None if arm_pose == "ready" else RobotDescription().arm.folded_pose
    config = LocomotionConfig(mpc=mpc, q_arm=q_arm)
    runner_config = RunnerConfig(pushes=tuple(pushes))
    # the target is parked out of the way: locomotion alone
    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []), world=world_config)
    if q_arm is not None:
        world.reset(q_arm=np.asarray(q_arm))
    ctrl = LocomotionController(world.desc, config)
    ctrl.set_command(vx, vy, yaw_rate)
    runner = LocomotionRunner(world, ctrl, runner_config, q_arm_hold=q_arm)
    t0 = time.perf_counter()
    runner.run(duration)
    wall = time.perf_counter() - t0
    cmd = np.array([vx, vy, yaw_rate])
    ramp = float(np.max(np.abs(cmd)) / config.max_accel)
    log = runner.log.arrays()
    metrics = walk_metrics(log, command=cmd, steady_start=config.stand_time + ramp + settle,
                           gait_period=config.gait.period, stand_time=config.stand_time,
                           min_height=runner_config.min_height, safe_stop=runner.safe_stop,
                           mpc_ms=runner.mpc_ms, mpc_status=runner.mpc_status, wall_s=wall,
                           sim_s=world.time())
    metrics["mpc_backend"] = ctrl.mpc.solver.name
    resolved = {"command": {"vx": vx, "vy": vy, "yaw_rate": yaw_rate}, "duration_s": duration,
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


def main(args: argparse.Namespace) -> int:
    from quadtrack import interrupt
    from quadtrack.locomotion.blas_threads import limit_blas_threads
    from quadtrack.locomotion.runner import Push
    from quadtrack.output_dir import AtomicOutputDir, check_output_dir

    limits = (("--vx", args.vx, MAX_SPEED), ("--vy", args.vy, MAX_SPEED), ("--yaw-rate", args.yaw_rate, MAX_YAW_RATE),
              ("--duration", args.duration, MAX_DURATION))
    for flag, value, limit in limits:
        require(abs(value) <= limit, ConfigError, f"{flag} {value} is out of range; allowed: at most {limit} in size")
    check_output_dir(args.out, args.overwrite)  # before the simulation, not after it
    limit_blas_threads(1)
    pushes = ()
    if args.push_force:
        pushes = (Push(force=(0.0, args.push_force, 0.0), start=args.push_time, duration=args.push_duration),)
    with interrupt.stop_on_sigint():
        runner, metrics, resolved = run_walk(args.vx, args.vy, args.yaw_rate, args.duration, backend=args.backend,
                                             arm_pose=args.arm_pose, pushes=pushes, settle=args.settle)
        status = "interrupted" if interrupt.requested() else "complete"
    metrics = {"status": status, **metrics}
    log = runner.log.arrays()
    if pushes:
        from quadtrack.locomotion.walk_metrics import push_recovery

        metrics.update(push_recovery(log, args.push_time, args.push_duration,
                                     np.array([args.vx, args.vy, args.yaw_rate])))
    with AtomicOutputDir(args.out, overwrite=args.overwrite) as out:
        _write(out, args, runner, log, resolved, metrics)
    print(json.dumps(metrics, indent=2))
    if status == "interrupted":
        print(f"quadtrack: interrupted after {metrics.get('sim_time_s', 0.0):.2f} s of {args.duration:g} s; "
              f"the log and metrics so far are in {args.out}", file=sys.stderr)
        return 130
    return 1 if metrics["fell"] else 0


def _write(out: Path, args: argparse.Namespace, runner, log, resolved: dict, metrics: dict) -> None:
    """The walk's files, into ``out``."""
    (out / "config.json").write_text(json.dumps({**resolved, "argv": {k: str(v) for k, v in vars(args).items()
                                                                      if not k.startswith("_")}},
                                                indent=2, default=str))
    np.savez_compressed(out / "log.npz", **log)
    events = [{"t": t, "status": s, "message": m} for t, s, m in runner.ctrl.mpc.events]
    (out / "mpc_events.json").write_text(json.dumps(events, indent=2))
    if not args.no_plot:
        plot_walk(log, out / "walk.png", f"walk vx={args.vx} vy={args.vy} yaw rate={args.yaw_rate}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
