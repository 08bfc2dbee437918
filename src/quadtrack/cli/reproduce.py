"""``quadtrack reproduce --out DIR``: every experiment of the paper, in one page, ``DIR/index.html``.

Runs the parts of ``experiments.reproduce_plan`` (Fig. 5, 6 and 8, woSTO, the two grasp tables,
the ablations, the realistic sensing profile, the motion families) through the sweep backends,
then builds the page (``experiments.reproduce_report``).  Deterministic by seed; a rerun into the
same ``DIR`` skips every finished run; ``--backend ray`` spreads the runs out.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from quadtrack import validation
from quadtrack.cli import options
from quadtrack.experiments.campaigns.sweep_backends import BACKENDS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="folder of the report (index.html and every run)")
    parser.add_argument("--workers", type=validation.bounded_int(1, 256), default=2, help="parallel runs")
    parser.add_argument("--backend", choices=BACKENDS, default="local", help="local processes or Ray tasks")
    options.add_ray_options(parser, "with --backend ray: the Ray cluster's HOST:PORT")
    parser.add_argument("--grasp-trials", type=validation.bounded_int(0, 10_000), default=50,
                        help="trials of each grasp table (the paper's figure is 50; 0 leaves them out)")
    parser.add_argument("--motion-trials", type=validation.bounded_int(0, 10_000), default=6,
                        help="random motions of the motion-family sweep (0 leaves it out)")
    parser.add_argument("--duration", type=validation.positive_float, default=None,
                        help="cap every run at S s of simulated time: a quick look, not the paper's experiments")


def main(args: argparse.Namespace) -> int:
    from quadtrack.errors import ConfigError
    from quadtrack.experiments.campaigns import motion_sweep
    from quadtrack.experiments.campaigns.reproduce_plan import build_plan
    from quadtrack.experiments.campaigns.reproduce_report import write_report
    from quadtrack.experiments.campaigns.sweep_backends import run_trials
    from quadtrack.experiments.campaigns.sweep_summary import plot_summary, summarize
    from quadtrack.experiments.campaigns.sweep_trials import row, write_atomic
    from quadtrack.output_dir import locked_dir

    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address joins a Ray cluster: it needs --backend ray")
    start = time.perf_counter()
    out: Path = args.out
    with locked_dir(out):
        parts = build_plan(args.grasp_trials, args.motion_trials, args.duration)
        trials = [t for p in parts for t in p.trials]
        done_before = run_trials(trials, out, args.workers, args.backend, args.address, "reproduce",
                                         args.connect_timeout)
        import json

        for part in parts:
            folder = out / part.key
            rows = [row(t, out) for t in part.trials]
            if part.kind == "grasp":
                summary = summarize(rows, grasp=True)
                write_atomic(folder / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
                plot_summary(summary, folder / "summary.png", f"{part.scenario}: {len(rows)} trials")
            elif part.kind == "motions":
                motion_sweep.write_summary("motions", [t.config for t in part.trials],
                                           [out / t.name for t in part.trials], folder, part.trials[0].config.seed,
                                           {r["seed"]: r["error"] for r in rows if "error" in r})
        # the options this page was made with, whichever way the command was invoked (shell or main(argv))
        command = (f"quadtrack reproduce --out {out} --workers {args.workers} --backend {args.backend}"
                   f"{f' --address {args.address}' if args.address else ''} --grasp-trials {args.grasp_trials} "
                   f"--motion-trials {args.motion_trials}{f' --duration {args.duration:g}' if args.duration else ''}")
        page = write_report(out, parts, command, time.perf_counter() - start, done_before)
        failed = [r for p in parts for r in (row(t, out) for t in p.trials) if "error" in r]
        print(f"{page}: {len(parts)} parts, {len(trials)} runs ({done_before} already done), "
              f"{len(failed)} failed, {time.perf_counter() - start:.0f} s")
        return 0
