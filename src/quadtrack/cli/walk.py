"""``quadtrack walk``: trot the simulated robot at a commanded body velocity, write config, log, plot, metrics.

Example: ``quadtrack walk --vx 0.4 --duration 20 --sensors realistic --seed 3 --out runs/walk`` writes
``config.json``, ``log.npz``, ``walk.png`` and ``metrics.json`` (see ``experiments.walk_metrics``) into ``--out``.
Exit status 1 when the robot fell (``sim.fall``) or a safe stop latched (the metrics keep the two apart).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.experiments.run.walk_run import ARM_POSES, run_walk, write_walk


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadtrack import validation
    from quadtrack.cli import options

    parser.add_argument("--robot", type=options.robot, default="aliengo-kinova", metavar="NAME|FILE.yaml",
                        help=options.ROBOT_HELP)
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
    parser.add_argument("--sensors", choices=("ideal", "realistic"), default="ideal",
                        help="ideal (exact readings, default) or realistic (datasheet IMU and encoder noise and "
                             "bias, the controller's own attitude filter, model mismatch, friction 0.5-1.0)")
    parser.add_argument("--seed", type=validation.seed, default=0,
                        help="seed of the sensor noise and of the model-mismatch draw (default 0)")
    parser.add_argument("--friction", type=validation.positive_float, default=None,
                        help="ground friction coefficient (overrides the realistic profile's draw)")
    parser.add_argument("--no-plot", action="store_true", help="skip the plot")


#: Longest walk (s of simulated time) and largest commanded speeds (m/s, rad/s) the command accepts.
MAX_DURATION = 3600.0
MAX_SPEED = 2.0
MAX_YAW_RATE = 3.0


def main(args: argparse.Namespace) -> int:
    from quadtrack import interrupt
    from quadtrack.locomotion.blas_threads import limit_blas_threads
    from quadtrack.output_dir import AtomicOutputDir
    from quadtrack.sim.runner import Push

    limits = (("--vx", args.vx, MAX_SPEED), ("--vy", args.vy, MAX_SPEED), ("--yaw-rate", args.yaw_rate, MAX_YAW_RATE),
              ("--duration", args.duration, MAX_DURATION))
    for flag, value, limit in limits:
        require(abs(value) <= limit, ConfigError, f"{flag} {value} is out of range; allowed: at most {limit} in size")
    limit_blas_threads(1)
    pushes = ()
    if args.push_force:
        pushes = (Push(force=(0.0, args.push_force, 0.0), start=args.push_time, duration=args.push_duration),)
    # the folder is checked and locked before the simulation, and replaced only by a complete walk
    output = AtomicOutputDir(args.out, overwrite=args.overwrite)
    with output as out, interrupt.stop_on_sigint():
        runner, metrics, resolved = run_walk(args.vx, args.vy, args.yaw_rate, args.duration, backend=args.backend,
                                             arm_pose=args.arm_pose, pushes=pushes, settle=args.settle,
                                             robot=args.robot, sensors=args.sensors, seed=args.seed,
                                             friction=args.friction)
        status = "interrupted" if interrupt.requested() else "complete"
        output.complete = status == "complete"
        metrics = {"status": status, **metrics}
        log = runner.log.arrays()
        if pushes:
            from quadtrack.experiments.measure.walk_metrics import push_recovery

            metrics.update(push_recovery(log, args.push_time, args.push_duration,
                                         np.array([args.vx, args.vy, args.yaw_rate])))
        argv = {k: str(v) for k, v in vars(args).items() if not k.startswith("_")}
        title = None if args.no_plot else (f"walk vx={args.vx} vy={args.vy} yaw rate={args.yaw_rate} "
                                           f"({args.sensors} sensors, seed {args.seed})")
        write_walk(out, runner, log, resolved, metrics, argv, title)
    print(json.dumps(metrics, indent=2))
    if status == "interrupted":
        where = (f"{args.out} still holds the previous walk (an interrupted walk never replaces one)"
                 if output.kept_old else f"the log and metrics so far are in {args.out}")
        print(f"quadtrack: interrupted after {metrics.get('sim_time_s', 0.0):.2f} s of {args.duration:g} s; "
              f"{where}", file=sys.stderr)
        return 130
    return 1 if metrics["fell"] or metrics["safe_stop"] else 0  # a safe stop fails the walk, counted apart


