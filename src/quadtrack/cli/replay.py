"""``quadtrack replay DUMP``: rerun the run that wrote a NaN dump and check it reaches the same state.

The dump (``experiments.nan_dump``, which also holds the replay) holds the run's configuration and
seed and its state at the safe stop's latch.  The replay runs that configuration from its start to
the latch, in a temporary folder where it writes its own dump, and compares the two array by array.
Exit status 0 when every array is identical, 1 when one differs (the run is not deterministic), 2 for
a file that is not a dump.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from quadtrack.experiments.debug.nan_replay import replay


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dump", type=Path, help="nan_dump.npz written by a run whose safe stop latched on a NaN")
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON")


def main(args: argparse.Namespace) -> int:
    result = replay(args.dump)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        verdict = "identical" if result["identical"] else "DIFFERENT"
        print(f"replay of {args.dump}: latch at t={result['t_s']:.3f} s (step {result['step']}): {verdict}")
        if "why" in result:
            print(f"  {result['why']}")
        for key, value in result["max_abs_difference"].items():
            print(f"  {key:14s} max |difference| {value:.3g}")
    return 0 if result["identical"] else 1
