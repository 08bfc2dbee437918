"""``quadtrack sweep SCENARIO --trials N --workers K --seed S``: many trials with randomised starts.

Trial ``i`` uses seed ``S + i`` and shifts the target's start by a uniform offset (``--offset``
m in x and y, a fifth of it in z), drawn from that seed — so any single trial can be re-run with
``quadtrack run --config`` on the ``config.json`` the sweep writes next to its row.  Trials run in
parallel local processes (``--backend local``) or as Ray tasks (``--backend ray``, on a private
loopback instance or, with ``--address``, on a cluster): the same seeds give the same files either
way.  Each trial's files land atomically in ``OUT/trial_SSSS/``; rerunning the same command into
the same ``--out`` skips the trials already finished there (``sweep_trials.prepare``).
``summary.json`` holds the totals and one row per trial, read back from the trial directories,
``summary.png`` the grasp errors and distances.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from quadtrack import validation
from quadtrack.cli import options
from quadtrack.experiments.campaigns.sweep_backends import BACKENDS, run_trials
from quadtrack.experiments.campaigns.sweep_summary import plot_summary, summarize
from quadtrack.experiments.campaigns.sweep_trials import Trial, row, trial_config
from quadtrack.experiments.run.config import (
    BEHAVIOUR_MODES,
    FEATURES,
    OBSERVERS,
    SENSORS,
    WORLDS,
    resolve,
    with_robot,
    with_sensors,
)

#: Most trials of one sweep, and most worker processes.
MAX_TRIALS = 100_000
MAX_WORKERS = 256
#: Largest start offset (m): beyond it the target starts out of the camera's view.
MAX_OFFSET = 1.0


def _offset(text: str) -> float:
    value = validation.non_negative_float(text)
    if value > MAX_OFFSET:
        raise argparse.ArgumentTypeError(f"{text} is out of range; allowed: 0 to {MAX_OFFSET} m")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario name (see `quadtrack scenarios`), or the motion-family "
                        "benchmarks `motions` and `grasp-motions` (experiments.motion_sweep)")
    parser.add_argument("--robot", type=options.robot, default=None, metavar="NAME|FILE.yaml",
                        help=options.ROBOT_HELP)
    parser.add_argument("--trials", type=validation.bounded_int(1, MAX_TRIALS), default=10)
    parser.add_argument("--workers", type=validation.bounded_int(1, MAX_WORKERS), default=2,
                        help="parallel trials (local processes, or a private Ray instance's CPUs; with "
                             "--address the cluster's CPUs decide)")
    parser.add_argument("--seed", type=validation.seed, default=0, help="seed of the first trial (then +1 each)")
    parser.add_argument("--offset", type=_offset, default=0.15, help="half-range of the start offset (m)")
    parser.add_argument("--world", choices=WORLDS, default="dynamic")
    parser.add_argument("--observer", choices=OBSERVERS, default="kalman",
                        help="kalman (default), sto (the paper's STO) or none (woSTO)")
    parser.add_argument("--behaviours", choices=BEHAVIOUR_MODES, default="auto",
                        help="full, paper, or auto (default: paper for sto/none, full for kalman)")
    parser.add_argument("--features", choices=FEATURES, default="image",
                        help="image (detector, default) or ground-truth (ablation; dynamic world)")
    parser.add_argument("--duration", type=validation.positive_float, default=None,
                        help="simulated time of each trial (s; default: the scenario's)")
    parser.add_argument("--settle", type=validation.non_negative_float, default=None,
                        help="metrics average over t >= settle s (default 10, at most half the duration)")
    parser.add_argument("--sensors", choices=SENSORS, default="ideal", help="ideal or realistic (see `run`)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="local processes, or Ray tasks (pip install -e '.[cluster]')")
    options.add_ray_options(parser, "with --backend ray: join the Ray cluster at HOST:PORT (default: a private "
                                    "instance on loopback)")


def main(args: argparse.Namespace) -> int:

    from quadtrack.errors import ConfigError
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.output_dir import locked_dir

    if args.seed + args.trials - 1 > validation.MAX_SEED:
        raise ConfigError(f"--seed {args.seed} with --trials {args.trials}: the last trial's seed exceeds "
                          f"{validation.MAX_SEED}; allowed: seed + trials - 1 <= {validation.MAX_SEED}")
    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address joins a Ray cluster: it needs --backend ray")
    from quadtrack.experiments.campaigns import motion_sweep

    motions = args.scenario in motion_sweep.SWEEPS
    if motions:  # the motion-family benchmark draws each trial's motion (experiments.motion_sweep)
        name = args.scenario
        configs = motion_sweep.trial_configs(name, args.trials, args.seed, args.world, args.observer,
                                             args.features, args.duration, args.settle, args.behaviours)
        if args.sensors != "ideal":
            configs = [with_sensors(c, args.sensors) for c in configs]
    else:
        scenario = get_scenario(args.scenario)
        name = scenario.name
        layer = {"world": args.world, "observer": args.observer, "behaviours": args.behaviours, "seed": args.seed,
                 "features": args.features, "sensors": args.sensors}
        layer |= {k: v for k, v in (("duration", args.duration), ("settle", args.settle)) if v is not None}
        base = resolve([layer], scenario.name)
        configs = [trial_config(base, i, args.offset) for i in range(args.trials)]
    if args.robot is not None:
        configs = [with_robot(c, args.robot) for c in configs]
    out = args.out or Path("runs") / f"sweep-{name}-{args.world}-seed{args.seed}"
    with locked_dir(out):  # a sweep resumes in an existing folder; one sweep at a time writes it
        trials = [Trial(c) for c in configs]
        done_before = run_trials(trials, out, args.workers, args.backend, args.address, name,
                                     args.connect_timeout)
        rows = [row(t, out) for t in trials]
        if motions:
            summary = motion_sweep.write_summary(name, configs, [out / t.name for t in trials], out, args.seed,
                                                 {r["seed"]: r["error"] for r in rows if "error" in r})
            print(f"{motion_sweep.headline(summary)} -> {out}")
            return 0
        summary = summarize(rows, scenario.grasp)
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        plot_summary(summary, out / "summary.png", f"{scenario.name}: {len(trials)} trials")
        lo, hi = summary["success_ci95"] or (float("nan"), float("nan"))
        print(f"{scenario.name}: {summary['trials']} trials ({done_before} already done), "
              f"success {summary['success_rate']:.0%} (95 % CI {lo:.0%}-{hi:.0%}), falls {summary['falls']}, "
              f"safe stops {summary['safe_stops']}, grasp error mean {summary['grasp_error_mean_m']}, "
              f"distance mean {summary['ee_target_distance_mean_m']} -> {out}")
        return 0
