"""``quadtrack bench closed-loop``: wall time of the full-dynamics loop, from images and from
ground-truth features (targets: a 20 s scenario with 30 Hz images in <= 40 s; >= 5x real time with
ground-truth features), with a breakdown of where the time goes.

Each mode first runs a short warm-up (``warmup_s`` of wall, reported): it loads the compiled
kernels (``quadtrack.jit``; on a machine's very first run it compiles them, about 30 s) and the
renderer, a once-per-process cost that is not the loop's speed.  The timed figure is the
closed loop itself (``run_dynamic``'s wall time, model building excluded)."""

from __future__ import annotations

import argparse
import cProfile
import pstats
from typing import Any

from quadtrack import validation


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="line-0.3")
    parser.add_argument("--duration", type=validation.positive_float, default=20.0)
    parser.add_argument("--profile", action="store_true", help="add a per-stage breakdown (slower)")


STAGES = {
    "render": ("mjr_render", "mjr_readPixels"),
    "detector": ("detectMarkers",),
    "leg_torques": ("leg_torques",),
    "mpc": ("update_mpc",),
    "estimator": ("update_estimator",),
    "arm": ("torques", "update"),
    "physics": ("mj_step1", "mj_step2"),
}


def _breakdown(stats: pstats.Stats) -> dict[str, float]:
    out = {}
    for stage, names in STAGES.items():
        total = 0.0
        for (file, _, func), (_, _, _, cum, _) in stats.stats.items():
            matched = any(n == func or f".{n}" in func or f" {n}" in func or f"'{n}'" in func for n in names)
            if matched and (stage != "arm" or "arm/" in file):
                total += cum
        out[f"profile_{stage}_s"] = round(total, 3)
    return out


def run(args: argparse.Namespace) -> dict[str, Any]:
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    import os

    # the machine's load when the bench started: wall times on a shared machine are upper bounds
    figures: dict[str, Any] = {"scenario": scenario.name, "simulated_s": args.duration,
                               "load_average_1min": round(os.getloadavg()[0], 2)}
    import dataclasses
    import time

    for features in ("image", "ground-truth"):
        config = RunConfig(scenario=scenario.name, duration=args.duration, settle=args.duration / 2,
                           target=scenario.motion.to_dict(), features=features)
        t0 = time.perf_counter()
        run_dynamic(dataclasses.replace(config, duration=0.6, settle=0.3))
        figures[f"{features}.warmup_s"] = round(time.perf_counter() - t0, 2)
        if args.profile:
            prof = cProfile.Profile()
            _, wall, _ = prof.runcall(run_dynamic, config)
            figures.update({f"{features}.{k}": v for k, v in _breakdown(pstats.Stats(prof)).items()})
        else:
            _, wall, _ = run_dynamic(config)
        figures[f"{features}.wall_s"] = round(wall, 2)
        figures[f"{features}.real_time_factor"] = round(args.duration / wall, 3)
    return figures
