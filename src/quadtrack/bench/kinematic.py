"""``quadtrack bench kinematic``: real-time factor of the kinematic world (target: >= 50x)."""

from __future__ import annotations

import argparse
from typing import Any

from quadtrack import validation


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="line-0.3")
    parser.add_argument("--repeats", type=validation.bounded_int(1, 1000), default=3)
    parser.add_argument("--observer", choices=("kalman", "sto", "none"), default="kalman")
    parser.add_argument("--behaviours", choices=("auto", "full", "paper"), default="auto",
                        help="auto: the behaviours for kalman, the paper's law for sto/none (as a run)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.kinematic_run import run_kinematic
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    config = RunConfig(scenario=scenario.name, world="kinematic", duration=scenario.duration,
                       target=scenario.motion.to_dict(), observer=args.observer, behaviours=args.behaviours)
    walls = [run_kinematic(config)[1] for _ in range(args.repeats)]
    best = min(walls)
    return {"scenario": scenario.name, "observer": config.observer, "behaviours": config.behaviours,
            "simulated_s": config.duration, "wall_s_best": round(best, 4),
            "real_time_factor_best": round(config.duration / best, 1),
            "real_time_factor_median": round(config.duration / sorted(walls)[len(walls) // 2], 1),
            "servo_step_us": round(1e6 * best / (config.duration * config.rates.servo_hz), 1)}
