"""``quadtrack replay DUMP``: rerun the run that wrote a NaN dump and check it reaches the same state.

The dump (``experiments.nan_dump``) holds the run's configuration and seed and its state at the
safe stop's latch.  The replay runs that configuration from its start to the latch, in a temporary
folder where it writes its own dump, and compares the two array by array.  Exit status 0 when every
array is identical, 1 when one differs (the run is not deterministic), 2 for a file that is not a dump.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

from quadtrack.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dump", type=Path, help="nan_dump.npz written by a run whose safe stop latched on a NaN")
    parser.add_argument("--json", action="store_true", help="print the comparison as JSON")


def replay(path: Path) -> dict:
    """Rerun the dump at ``path``; returns ``{"identical", "t_s", "step", "max_abs_difference": {...}}``."""
    from quadtrack.experiments.config import RunConfig, from_dict
    from quadtrack.experiments.dynamic_run import run_dynamic
    from quadtrack.experiments.nan_dump import DUMP_NAME, compare_dumps, load_dump

    dump = load_dump(path)
    try:
        data = json.loads(str(dump["config_json"]))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"dump {path}: config_json is not valid JSON: {exc}") from None
    config = from_dict(RunConfig, data, f"{path}:config")
    t_latch = float(dump["t"])
    # to the latch and one servo period beyond it (the latch happens inside that run, at the same step)
    config = dataclasses.replace(config, duration=t_latch + 2.0 / config.control_rate, settle=0.0, video=False)
    with tempfile.TemporaryDirectory(prefix="quadtrack-replay-") as tmp:
        run_dynamic(config, out_dir=Path(tmp))
        again = Path(tmp) / DUMP_NAME
        if not again.exists():
            return {"identical": False, "t_s": t_latch, "step": int(dump["step"]),
                    "why": "the rerun did not latch a NaN safe stop", "max_abs_difference": {}}
        diff = compare_dumps(dump, load_dump(again))
    return {"identical": all(v == 0.0 for v in diff.values()), "t_s": t_latch, "step": int(dump["step"]),
            "max_abs_difference": diff}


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
