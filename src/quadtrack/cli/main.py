"""The ``quadtrack`` command line.

Each subcommand lives in its own module of this package with two functions, ``add_arguments(parser)`` and
``main(args) -> int``; this file only lists them, so heavy imports (MuJoCo, OpenCV) happen only
for the command that needs them.  Benchmarks are ``quadtrack bench NAME``, listed in ``BENCHES``;
each benchmark module has ``add_arguments(parser)`` and ``run(args) -> dict`` (the figures); the
campaigns that write result files (``BENCH_CAMPAIGNS``) have ``main(args) -> int`` as a command does.
"""

from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys

from quadtrack.errors import QuadtrackError

#: name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("quadtrack.cli.run", "run a scenario and write its metrics, log, plots"),
    "scenarios": ("quadtrack.cli.scenarios", "list the named scenarios"),
    "robots": ("quadtrack.cli.robots", "list the built-in robots (for --robot NAME)"),
    "robot": ("quadtrack.cli.robot", "robot export --out DIR: a robot as MJCF plus its mapping file"),
    "sweep": ("quadtrack.cli.sweep", "many trials of a scenario in parallel, with a summary"),
    "walk": ("quadtrack.cli.walk", "trot at a commanded body velocity; write log, plot, metrics"),
    "view": ("quadtrack.cli.view", "picture of a scenario's onboard and third-person views (MuJoCo)"),
    "faults": ("quadtrack.cli.faults", "fault campaign: inject each fault class, write faults.json"),
    "replay": ("quadtrack.cli.replay", "rerun a NaN dump and check it reaches the same state"),
    "reproduce": ("quadtrack.cli.reproduce", "every experiment of the paper, one page: DIR/index.html"),
    "export": ("quadtrack.cli.export", "a run's recordings (rerun .rrd, ROS 2 .mcap) from its log"),
    "node": ("quadtrack.cli.node", "the simulator or the controller as a ROS 2 node (DDS or Zenoh)"),
}

#: name -> (module, one-line help) for ``quadtrack bench NAME``
BENCHES: dict[str, tuple[str, str]] = {
    "kinematic": ("quadtrack.bench.kinematic", "real-time factor of the kinematic world"),
    "observer": ("quadtrack.bench.observer", "explicit vs semi-implicit super-twisting observer"),
    "closed-loop": ("quadtrack.bench.closed_loop", "wall time of the full-dynamics loop (images / ground truth)"),
    "mpc": ("quadtrack.bench.mpc", "MPC update time (build + solve) per QP backend on a trot"),
    "sim": ("quadtrack.bench.sim", "MuJoCo physics steps/s of the full model and onboard-camera frames/s"),
    "dynamics": ("quadtrack.bench.dynamics", "legs' M and bias per tick: hand-written kernels vs MuJoCo's"),
}

#: name -> (module, one-line help) for the ``quadtrack bench NAME`` campaigns that write result files
#: (tables, JSON) rather than print figures; each module has ``add_arguments(parser)`` and
#: ``main(args) -> int``, like a command, and ``python -m quadtrack.bench.MODULE`` runs the same.
BENCH_CAMPAIGNS: dict[str, tuple[str, str]] = {
    "locomotion-targets": ("quadtrack.bench.locomotion_targets",
                           "issue 4's walking targets in MuJoCo -> docs/bench/locomotion_targets.json"),
    "locomotion-realistic": ("quadtrack.bench.locomotion_realistic",
                             "walking, realistic beside ideal sensing -> docs/bench/locomotion_realistic.json"),
    "paper-experiments": ("quadtrack.bench.paper_experiments",
                          "the paper's tracking runs with and without the STO, as a Markdown table"),
    "readme-tables": ("quadtrack.bench.readme_tables", "write the measured tables into docs/results.md"),
    "menagerie": ("quadtrack.bench.menagerie", "Menagerie quadrupeds with Menagerie arms, composed and run"),
}


def _bench_main(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHES[args.bench][0])
    figures = module.run(args)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            print(f"{key:40s} {value}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors on one line (``quadtrack run: error: argument --seed: ...``)
    and status 2; ``-h`` still prints the full usage."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} -h)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="quadtrack", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        importlib.import_module(module_name).add_arguments(p)
        p.set_defaults(_main=importlib.import_module(module_name).main)
    bench = sub.add_parser("bench", help="benchmarks: speed and quality figures, campaigns that write results")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    for name, (module_name, help_text) in BENCHES.items():
        p = bench_sub.add_parser(name, help=help_text)
        p.add_argument("--json", action="store_true", help="print the figures as JSON")
        importlib.import_module(module_name).add_arguments(p)
    for name, (module_name, help_text) in BENCH_CAMPAIGNS.items():
        p = bench_sub.add_parser(name, help=help_text)
        importlib.import_module(module_name).add_arguments(p)
        p.set_defaults(_main=importlib.import_module(module_name).main)
    bench.set_defaults(_main=_bench_main)
    # a command that drives the command line itself (faults: its refusal checks) is handed it here
    parser.set_defaults(command_line=main)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0 done, 2 bad input (one line on stderr naming the field and what is allowed),
    1 an operating-system error while running (one line), 130 interrupted by Ctrl-C (143: a sweep
    ended by SIGTERM)."""
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # -h, or a usage error already printed on one line
            return exc.code if isinstance(exc.code, int) else 2
        return int(args._main(args) or 0)
    except QuadtrackError as exc:
        print(f"quadtrack: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or a sweep's SIGINT / SIGTERM (which says how far it got)
        print(f"quadtrack: interrupted{f' ({exc})' if str(exc) else ''}", file=sys.stderr)
        return 128 + getattr(exc, "signum", signal.SIGINT)
    except OSError as exc:  # the machine's, not the input's: a full disk, a folder removed under a run
        print(f"quadtrack: error: {exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
