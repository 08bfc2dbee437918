"""Run the paper's tracking experiments with and without the STO and print a Markdown table.

    quadtrack bench paper-experiments --world dynamic --out runs/paper
    python -m quadtrack.bench paper-experiments --world dynamic --out runs/paper   (the same)

Each run is an ordinary ``quadtrack run`` (config, log, plots and metrics in ``OUT/NAME-OBSERVER``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

SCENARIOS = ("static", "line-0.3", "line-0.5", "accel-0.015", "accel-0.03", "s-curve")
COLUMNS = ("ee_target_distance_mean_m", "ee_target_distance_final_m", "velocity_error_mean_mps",
           "target_in_view_fraction", "target_lost", "fell", "real_time_factor")


#: table names of the observers (kalman runs with the behaviours around the law)
LABELS = {"sto": "STO", "none": "woSTO", "kalman": "kalman"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", default="dynamic", choices=("dynamic", "kinematic"))
    parser.add_argument("--out", type=Path, default=Path("runs/paper"))
    parser.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--observers", nargs="*", default=["sto", "none", "kalman"])


def main(args: argparse.Namespace) -> int:
    from quadtrack.cli.command import QUADTRACK_CLI

    rows = []
    for name in args.scenarios:
        for observer in args.observers:
            out = args.out / f"{name}-{args.world}-{observer}"
            done = (out / "metrics.json").exists() and json.loads((out / "metrics.json").read_text()).get(
                "status", "complete") == "complete"
            if not done:  # a missing or interrupted run is (re)done
                subprocess.run([*QUADTRACK_CLI, "run", name, "--world", args.world,
                                "--observer", observer, "--out", str(out), "--overwrite"], check=True,
                               stdout=subprocess.DEVNULL)
            rows.append(json.loads((out / "metrics.json").read_text()))
    print("| scenario | observer | " + " | ".join(COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    for m in rows:
        cells = [f"{m.get(c):.3f}" if isinstance(m.get(c), float) else "–" if m.get(c) is None else str(m.get(c))
                 for c in COLUMNS]
        print(f"| {m['scenario']} | {LABELS[m['observer']]} | " + " | ".join(cells) + " |")
    return 0

