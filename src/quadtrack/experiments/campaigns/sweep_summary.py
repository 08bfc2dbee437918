"""A sweep's totals: success rate, grasp errors and distances over its trials, and their figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadtrack.experiments.measure.trial_judge import judge_trial, tally


def summarize(rows: list[dict[str, Any]], grasp: bool) -> dict[str, Any]:
    """The totals of a scenario sweep's rows (``sweep_trials.row``): each trial judged by
    ``trial_judge.judge_trial`` (a grasp trial, or one that follows the target), tallied with the
    success's 95 % Wilson interval, falls and safe stops apart, time to grasp median and p90."""
    task = "grasp" if grasp else "follow"
    verdicts = [judge_trial(None if "error" in r else r, task, r.get("error")) for r in rows]
    ok = [r for r in rows if "error" not in r]
    succ = [r for r, v in zip(rows, verdicts, strict=True) if v.success]
    errors = [r["grasp_error_m"] for r in succ if r.get("grasp_error_m") is not None]
    dist = [r["ee_target_distance_mean_m"] for r in ok if r.get("ee_target_distance_mean_m") is not None]
    failures = [{"seed": r["seed"], "outcome": v.outcome, "why": v.reason}
                for r, v in zip(rows, verdicts, strict=True) if not v.success]
    return {**tally(verdicts, [r.get("grasp_closed_at_s") for r in rows] if grasp else None),
            "success_rule": task,
            "grasp_error_mean_m": float(np.mean(errors)) if errors else None,
            "ee_target_distance_mean_m": float(np.mean(dist)) if dist else None,
            "failures": failures, "rows": sorted(rows, key=lambda r: r["seed"])}


def plot_summary(summary: dict[str, Any], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    seeds = [r["seed"] for r in rows]
    ge = [r.get("grasp_error_m") or np.nan for r in rows]
    colors = ["tab:green" if r.get("grasp_success") else "tab:red" for r in rows]
    ax[0].bar(range(len(rows)), ge, color=colors)
    ax[0].set_xticks(range(len(rows)), seeds, fontsize=7)
    ax[0].set_xlabel("trial seed")
    ax[0].set_ylabel("grasp error (m)")
    ax[0].set_title(f"success {summary['success_rate']:.0%} (green)")
    ax[1].hist([r.get("ee_target_distance_mean_m") or np.nan for r in rows], bins=15, color="tab:blue")
    ax[1].set_xlabel("ee-target distance mean (m)")
    ax[1].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
