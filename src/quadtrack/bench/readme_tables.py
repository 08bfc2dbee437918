"""Write the measured tables into docs/results.md between their markers, from the runs' metrics files.

    quadtrack bench paper-experiments --world dynamic --out runs/paper
    quadtrack bench paper-experiments --world kinematic --out runs/paper-kin
    quadtrack sweep grasp-static --trials 50 --workers 2 --seed 0 --out runs/sweep-grasp-static
    quadtrack sweep grasp-0.1 --trials 50 --workers 2 --seed 100 --out runs/sweep-grasp-0.1
    quadtrack bench readme-tables          (or python -m quadtrack.bench readme-tables)
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

SCENARIOS = ("static", "line-0.3", "line-0.5", "accel-0.015", "accel-0.03", "s-curve")
PAPER = {"grasp-static": "96 %, 0.03 m", "grasp-0.1": "82 %, 0.06 m"}


#: table names of the observers (kalman runs with the behaviours around the law)
LABELS = {"sto": "STO", "none": "woSTO", "kalman": "kalman"}


def _seconds(value) -> str:
    return "never" if value is None else f"{value:.1f}"


def tracking_table(root: Path, world: str, dynamic: bool) -> str:
    cols = ["scenario", "observer", "ee–target distance mean (m)", "final (m)", "velocity error mean (m/s)",
            "converged at (s)", "in view", "lost"]
    if dynamic:
        cols += ["fell", "MPC ms median / p99"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for name in SCENARIOS:
        for observer in ("sto", "none", "kalman"):
            f = root / f"{name}-{world}-{observer}" / "metrics.json"
            if not f.exists():
                continue
            m = json.loads(f.read_text())
            row = [name, LABELS[observer], f"{m['ee_target_distance_mean_m']:.3f}",
                   f"{m['ee_target_distance_final_m']:.3f}", f"{m['velocity_error_mean_mps']:.3f}",
                   _seconds(m.get("convergence_time_s")), f"{m['target_in_view_fraction']:.3f}",
                   "yes" if m["target_lost"] else "no"]
            if dynamic:
                row += ["yes" if m["fell"] else "no", f"{m['mpc_solve_ms_median']:.2f} / {m['mpc_solve_ms_p99']:.2f}"]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def grasp_table() -> str:
    lines = ["| scenario | trials | success | grasp error mean (m) | failures | paper (hardware) |",
             "|---|---|---|---|---|---|"]
    for name, paper in PAPER.items():
        f = Path(f"runs/sweep-{name}/summary.json")
        if f.exists():
            m = json.loads(f.read_text())
            fails = ", ".join(f"seed {x['seed']}: {x['why']}" for x in m["failures"]) or "none"
            err = "–" if m["grasp_error_mean_m"] is None else f"{m['grasp_error_mean_m']:.4f}"
            lines.append(f"| {name} | {m['trials']} | {m['success_rate']:.0%} | {err} | {fails} | {paper} |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options: it reads runs/paper, runs/paper-kin and runs/sweep-grasp-* and writes docs/results.md."""


def main(args: argparse.Namespace) -> int:
    readme = Path("docs/results.md")
    text = readme.read_text()
    tables = {"KIN": tracking_table(Path("runs/paper-kin"), "kinematic", False),
              "DYN": tracking_table(Path("runs/paper"), "dynamic", True), "GRASP": grasp_table()}
    for key, table in tables.items():
        block = f"<!-- {key} -->\n{table}\n<!-- /{key} -->"
        text = re.sub(rf"<!-- {key} -->.*?<!-- /{key} -->", block.replace("\\", "\\\\"), text, flags=re.S)
    readme.write_text(text)
    return 0

