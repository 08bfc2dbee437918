"""Check the locomotion targets of issue 4 in the MuJoCo world and write a table.

Runs ``quadtrack.experiments.run.walk_run.run_walk`` with the arm folded for each command of the
operating envelope (forward 0-0.5 m/s, lateral +-0.3 m/s, yaw +-0.5 rad/s), a 60 s run at 0.5 m/s
and a 50 N / 0.1 s lateral push, and writes ``docs/bench/locomotion_targets.json``.

Targets: steady-state velocity error <= 0.05 m/s, estimator RMSE <= 0.05 m/s, no fall in 60 s,
recovery from the push.

Usage: ``quadtrack bench locomotion-targets [--quick] [--out FILE]`` (``--quick``: 10 s runs only), or
``python -m quadtrack.bench locomotion-targets`` with the same arguments.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

CASES = [
    ("stand-in-place trot", 0.0, 0.0, 0.0, 10.0, None),
    ("forward 0.25", 0.25, 0.0, 0.0, 10.0, None),
    ("forward 0.5", 0.5, 0.0, 0.0, 10.0, None),
    ("lateral +0.3", 0.0, 0.3, 0.0, 10.0, None),
    ("lateral -0.3", 0.0, -0.3, 0.0, 10.0, None),
    ("yaw +0.5", 0.0, 0.0, 0.5, 10.0, None),
    ("forward 0.3, yaw -0.5", 0.3, 0.0, -0.5, 10.0, None),
    ("envelope corner 0.5/0.3/0.5", 0.5, 0.3, 0.5, 10.0, None),
    ("push 50 N lateral at 5 s", 0.3, 0.0, 0.0, 10.0, (50.0, 5.0, 0.1)),
    ("forward 0.5 for 60 s", 0.5, 0.0, 0.0, 60.0, None),
]

KEYS = ("velocity_tracking_error_mean_mps", "yaw_rate_error_mean_rps", "estimator_velocity_rmse_mps",
        "fell", "roll_pitch_rms_rad", "mpc_solve_ms_median", "mpc_solve_ms_p99", "mpc_failures",
        "real_time_factor", "push_peak_velocity_error_mps", "push_recovery_time_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="the 10 s runs only")
    parser.add_argument("--out", type=Path, default=Path("docs/bench/locomotion_targets.json"),
                        help="the table as JSON (default: the project's results folder, docs/bench/)")


def main(args: argparse.Namespace) -> int:
    from quadtrack.experiments.measure.walk_metrics import push_recovery
    from quadtrack.experiments.run.walk_run import run_walk
    from quadtrack.locomotion.blas_threads import limit_blas_threads
    from quadtrack.sim.runner import Push

    limit_blas_threads(1)
    rows = []
    for name, vx, vy, wz, duration, push in CASES:
        if args.quick and duration > 10:
            continue
        pushes = () if push is None else (Push((0.0, push[0], 0.0), push[1], push[2]),)
        runner, metrics, _ = run_walk(vx, vy, wz, duration, arm_pose="folded", pushes=pushes)
        if push is not None:
            metrics.update(push_recovery(runner.log.arrays(), push[1], push[2], np.array([vx, vy, wz])))
        row = {"case": name, "command": [vx, vy, wz], "duration_s": duration}
        row.update({k: metrics[k] for k in KEYS if k in metrics})
        rows.append(row)
        print(json.dumps(row))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2))
    print(f"wrote {args.out}")
    return 0

