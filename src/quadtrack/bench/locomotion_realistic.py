"""Locomotion alone under the realistic sensing profile, beside the ideal one (issue 18).

Runs ``quadtrack.experiments.run.walk_run.run_walk`` (what ``quadtrack walk --sensors S --seed N`` runs)
for the commands the behaviours give: 0.3, 0.6 and 1.0 m/s forward, 0.3 m/s sideways and 0.2 m/s
forward with 0.5 rad/s turning, each over ``--seeds`` (the realistic profile draws the ground's
friction in [0.5, 1.0], the link masses ±10 % and the IMU and encoder errors from the seed), and
writes one JSON line per run and a table of per-command means and worst cases.

Targets (issue 18): ``fell`` false, ``velocity_tracking_error_mean_mps`` <= 0.05,
``yaw_rate_error_mean_rps`` <= 0.1, ``estimator_velocity_rmse_mps`` <= 0.05.

Usage: ``quadtrack bench locomotion-realistic --seeds 0 1 2 --duration 20 --sensors realistic ideal
--out docs/bench/locomotion_realistic.json`` (or ``python -m quadtrack.bench locomotion-realistic ...``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: (name, vx m/s, vy m/s, yaw rate rad/s)
COMMANDS = [
    ("forward 0.3", 0.3, 0.0, 0.0),
    ("forward 0.6", 0.6, 0.0, 0.0),
    ("forward 1.0", 1.0, 0.0, 0.0),
    ("sideways 0.3", 0.0, 0.3, 0.0),
    ("forward 0.2, turn 0.5", 0.2, 0.0, 0.5),
]

KEYS = ("velocity_tracking_error_mean_mps", "yaw_rate_error_mean_rps", "estimator_velocity_rmse_mps", "fell",
        "roll_pitch_rms_rad", "ground_friction", "mpc_failures", "real_time_factor")
TARGETS = {"velocity_tracking_error_mean_mps": 0.05, "yaw_rate_error_mean_rps": 0.1,
           "estimator_velocity_rmse_mps": 0.05}


def table(rows: list[dict]) -> str:
    """A markdown table: per sensing profile and command, the mean and the worst of each figure."""
    lines = ["| sensors | command | runs | falls | velocity error mean / max (m/s) | yaw-rate error mean / max "
             "(rad/s) | estimator velocity RMSE mean / max (m/s) |", "|---|---|---|---|---|---|---|"]
    for sensors in dict.fromkeys(r["sensors"] for r in rows):
        for name, *_ in COMMANDS:
            sel = [r for r in rows if r["sensors"] == sensors and r["case"] == name]
            if not sel:
                continue
            cells = []
            for key in TARGETS:
                v = np.array([r[key] for r in sel], float)
                cells.append(f"{np.nanmean(v):.3f} / {np.nanmax(v):.3f}")
            falls = sum(bool(r["fell"]) for r in sel)
            lines.append(f"| {sensors} | {name} | {len(sel)} | {falls} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--sensors", nargs="+", default=["realistic", "ideal"], choices=("realistic", "ideal"))
    parser.add_argument("--arm-pose", default="folded", choices=("folded", "ready"))
    parser.add_argument("--cases", nargs="+", default=None, help="command names (default all)")
    parser.add_argument("--out", type=Path, default=Path("docs/bench/locomotion_realistic.json"))


def main(args: argparse.Namespace) -> int:
    from quadtrack.experiments.run.walk_run import run_walk
    from quadtrack.locomotion.blas_threads import limit_blas_threads

    limit_blas_threads(1)
    rows = []
    for sensors in args.sensors:
        for name, vx, vy, wz in COMMANDS:
            if args.cases and name not in args.cases:
                continue
            for seed in args.seeds:
                _, metrics, _ = run_walk(vx, vy, wz, args.duration, arm_pose=args.arm_pose, sensors=sensors,
                                         seed=seed)
                row = {"sensors": sensors, "case": name, "seed": seed, "command": [vx, vy, wz],
                       "duration_s": args.duration, **{k: metrics[k] for k in KEYS}}
                rows.append(row)
                print(json.dumps(row), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"arm_pose": args.arm_pose, "rows": rows}, indent=1))
    print(table(rows))
    return 0

