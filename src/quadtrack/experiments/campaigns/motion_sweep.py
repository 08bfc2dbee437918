"""``quadtrack sweep motions|grasp-motions``: the motion-family benchmark of issue 9.

``motions``: trial ``i`` tracks a target motion of family ``i mod 9`` drawn from its own random
stream (``motion_families.trial_rng(S, i)``), with run seed ``S + i``; the drawn waypoints are in
the trial's ``config.json``, so ``quadtrack run --config`` replays it exactly.  A trial *succeeds*
when the target was acquired, the run converged and ``tracked_fraction >= TRACKED_MIN`` (0.9)
after convergence, with no fall and no safe stop (``experiments.metrics`` defines each term,
``experiments.trial_judge`` judges every sweep's trials).

``grasp-motions``: trial ``i`` grasps a target started anywhere in the envelope's range and height
band, moving in a line at 0-0.3 m/s (``motion_families.draw_grasp_motion``); it succeeds when the
object is still in the hand after the hold time, with no fall and no safe stop.

``summary.json`` (what each average is over is written into it, under ``averages``):

Both also give ``success_ci95`` (95 % Wilson interval), ``falls``, ``safe_stops``, ``errors`` and
``other_failures`` (``trial_judge.tally``); ``grasp-motions`` the time to grasp, median and p90.

* ``motions``: ``trials``, ``success_rate``, ``per_family`` (per family: trials, success rate, the
  means below, convergence time mean and median, reacquisitions, mean wall time per trial),
  ``distance_mean_m`` and ``velocity_error_mean_mps`` (mean over the trials that converged of each
  trial's mean after convergence), ``convergence_time_median_s`` (over the trials that converged),
  ``reacquisitions`` (total), ``search_time_median_s`` (over the loss episodes whose target stayed
  within ``SEARCH_RANGE`` = 3 m), ``falls``, ``failures`` (trial, family, reason) and one row per trial;
  ``summary_<family>.png``: each trial's end-effector-target distance over time, its convergence
  marked.
* ``grasp-motions``: ``trials``, ``success_rate``, ``grasp_error_mean_m`` (over the successful
  grasps), ``grasp_error_mean_closed_m`` (over every trial whose gripper closed), ``failures``
  and rows; ``summary.png``: grasp error against start range and height.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.campaigns import motion_families as mf
from quadtrack.experiments.measure.metrics import CONVERGENCE_RADIUS
from quadtrack.experiments.measure.trial_judge import TRACKED_MIN, Verdict, judge_trial, tally
from quadtrack.experiments.run.config import RunConfig

#: the search time is summarised over the loss episodes whose target stayed within this distance (m)
SEARCH_RANGE = 3.0

SWEEPS = ("motions", "grasp-motions")
#: tracked fraction after convergence a trial needs to succeed


def trial_configs(sweep: str, trials: int, seed: int, world: str = "dynamic", observer: str = "kalman",
                  features: str = "image", duration: float | None = None,
                  settle: float | None = None, behaviours: str = "auto") -> list[RunConfig]:
    """The configurations of a sweep's trials (see the module docstring); ``duration`` (s)
    replaces each family's own length (short checks); ``settle`` (s) defaults to 10 s, at most
    half the duration."""
    if sweep not in SWEEPS:
        raise ConfigError(f"unknown motion sweep {sweep!r}; allowed: {', '.join(SWEEPS)}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"--trials must be an integer >= 1, got {trials!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {seed!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration must be a positive number of seconds, got {duration!r}")
    if settle is not None and not (math.isfinite(settle) and settle >= 0):
        raise ConfigError(f"--settle must be a number of seconds >= 0, got {settle!r}")
    if sweep == "grasp-motions" and world != "dynamic":
        raise ConfigError(f"grasp-motions needs --world dynamic (a gripper and contacts), got {world!r}")
    configs = []
    for i in range(trials):
        rng = mf.trial_rng(seed, i)
        if sweep == "motions":
            drawn = mf.draw_motion(mf.FAMILIES[i % len(mf.FAMILIES)], rng, duration)
        else:
            drawn = mf.draw_grasp_motion(rng, duration)
        label = "grasp-motion" if sweep == "grasp-motions" else f"motion-{drawn.family}"
        if settle is not None and settle >= drawn.duration:
            raise ConfigError(f"--settle {settle} must be below the trial duration {drawn.duration} s")
        configs.append(RunConfig(scenario=label, world=world, observer=observer, behaviours=behaviours, seed=seed + i,
                                 duration=drawn.duration,
                                 settle=min(RunConfig.settle, 0.5 * drawn.duration) if settle is None else settle,
                                 target=drawn.spec, grasp=sweep == "grasp-motions", features=features))
    return configs


def family_of(config: RunConfig) -> str:
    return config.scenario.removeprefix("motion-")


def _verdict(row: dict[str, Any]):
    """A summary row's verdict again (``trial_judge.Verdict``)."""
    return Verdict(row["outcome"], row["why"] or "")


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def read_trial(trial_dir: Path, error: str | None = None) -> tuple[dict[str, Any] | None, str | None]:
    """``(metrics, None)`` of a finished trial, or ``(None, why not)``; ``error`` is what the
    sweep's runner reported for it, if anything."""
    metrics, error_file = trial_dir / "metrics.json", trial_dir / "error.json"
    if error is None and metrics.is_file():
        return json.loads(metrics.read_text()), None
    if error is None and error_file.is_file():
        return None, json.loads(error_file.read_text()).get("error", "error")
    return None, error or "no result"


def _trial_rows(configs: list[RunConfig], results: list[tuple[dict | None, str | None]], kind: str,
                fields: Callable[[RunConfig, dict[str, Any]], dict[str, Any]],
                lead: Callable[[RunConfig], dict[str, Any]] = lambda config: {}) -> list[dict[str, Any]]:
    """One summary row per trial: its index, seed, ``lead(config)``, the verdict of
    ``trial_judge.judge_trial`` for ``kind`` ("follow" or "grasp"), then ``fields(config, metrics)``
    (``metrics`` ``{}`` for a trial without a result)."""
    rows = []
    for i, (config, (m, error)) in enumerate(zip(configs, results, strict=True)):
        verdict = judge_trial(m, kind, error)
        rows.append({"trial": i, "seed": config.seed, **lead(config), "success": verdict.success,
                     "outcome": verdict.outcome, "why": verdict.reason or None, **fields(config, m or {})})
    return rows


def _failures(rows: list[dict[str, Any]], *keys: str) -> list[dict[str, Any]]:
    """The failed trials of a summary: index, seed, ``keys`` of the row and the reason."""
    return [{"trial": r["trial"], "seed": r["seed"], **{k: r[k] for k in keys}, "reason": r["why"]}
            for r in rows if not r["success"]]


def summarize_motions(configs: list[RunConfig], results: list[tuple[dict | None, str | None]],
                      seed: int) -> dict[str, Any]:
    """The ``motions`` summary from each trial's configuration and ``read_trial`` result."""
    def fields(config: RunConfig, m: dict[str, Any]) -> dict[str, Any]:
        return {"search_episodes": m.get("search_episodes") or [], "tracked_fraction": m.get("tracked_fraction"),
                "convergence_time_s": m.get("convergence_time_s"),
                "distance_mean_after_convergence_m": m.get("distance_mean_after_convergence_m"),
                "velocity_error_mean_after_convergence_mps": m.get("velocity_error_mean_after_convergence_mps"),
                "acquired_at_s": m.get("target_acquired_at_s"), "reacquisitions": m.get("reacquisitions") or 0,
                "lost_events": len(m.get("lost_events") or []), "fell": m.get("fell"),
                "state_fractions": m.get("state_fractions"), "simulated_s": m.get("simulated_s"),
                "wall_time_s": m.get("wall_time_s")}

    rows = _trial_rows(configs, results, "follow", fields, lead=lambda config: {"family": family_of(config)})

    def block(rs: list[dict]) -> dict[str, Any]:
        return {**tally([_verdict(r) for r in rs]),
                "distance_mean_m": _mean([r["distance_mean_after_convergence_m"] for r in rs]),
                "velocity_error_mean_mps": _mean([r["velocity_error_mean_after_convergence_mps"] for r in rs]),
                "convergence_time_mean_s": _mean([r["convergence_time_s"] for r in rs]),
                "convergence_time_median_s": _median([r["convergence_time_s"] for r in rs]),
                "reacquisitions": int(sum(r["reacquisitions"] for r in rs)),
                "wall_time_mean_s": _mean([r["wall_time_s"] for r in rs])}

    total = block(rows)
    near = [e for r in rows for e in r["search_episodes"] if e["target_distance_max_m"] <= SEARCH_RANGE]
    per_family = {f: block([r for r in rows if r["family"] == f]) for f in mf.FAMILIES
                  if any(r["family"] == f for r in rows)}
    return {
        "sweep": "motions", "seed": seed, "trials": len(rows), "success_rate": total["success_rate"],
        "success_ci95": total["success_ci95"], "safe_stops": total["safe_stops"], "errors": total["errors"],
        "success_rule": f"acquired, converged, tracked_fraction >= {TRACKED_MIN} after convergence, no fall, "
                        "no safe stop",
        "per_family": per_family,
        "distance_mean_m": total["distance_mean_m"], "velocity_error_mean_mps": total["velocity_error_mean_mps"],
        "convergence_time_median_s": total["convergence_time_median_s"],
        "reacquisitions": total["reacquisitions"], "falls": total["falls"],
        "search_time_median_s": _median([e["search_time_s"] for e in near]), "search_episodes_near": len(near),
        "averages": {
            "distance_mean_m": "mean over the trials that converged (successful or not) of each trial's "
                               "distance_mean_after_convergence_m",
            "velocity_error_mean_mps": "the same for velocity_error_mean_after_convergence_mps",
            "convergence_time_median_s": "median over the trials that converged",
            "search_time_median_s": f"median over every trial's loss episodes whose target stayed within "
                                    f"{SEARCH_RANGE} m of the end effector (metrics.search_episodes)",
            "per_family": "the same, over the family's trials",
        },
        "failures": _failures(rows, "family"),
        "rows": rows,
    }


def summarize_grasps(configs: list[RunConfig], results: list[tuple[dict | None, str | None]],
                     seed: int) -> dict[str, Any]:
    """The ``grasp-motions`` summary."""
    def fields(config: RunConfig, m: dict[str, Any]) -> dict[str, Any]:
        w = np.array(config.target["waypoints"])
        return {"start_range_m": math.hypot(w[0, 1] - mf.CAMERA_XY[0], w[0, 2] - mf.CAMERA_XY[1]),
                "start_height_m": float(w[0, 3]),
                "speed_mps": float(np.linalg.norm(w[-1, 1:] - w[-2, 1:]) * mf.SAMPLE_RATE),
                "grasp_error_m": m.get("grasp_error_m"), "grasp_closed_at_s": m.get("grasp_closed_at_s"),
                "fell": m.get("fell"), "wall_time_s": m.get("wall_time_s")}

    rows = _trial_rows(configs, results, "grasp", fields)
    total = tally([_verdict(r) for r in rows], [r["grasp_closed_at_s"] for r in rows])
    return {
        "sweep": "grasp-motions", "seed": seed, **total,
        "success_rule": "object still in the hand after the hold time, no fall, no safe stop",
        "grasp_error_mean_m": _mean([r["grasp_error_m"] for r in rows if r["success"]]),
        "grasp_error_mean_closed_m": _mean([r["grasp_error_m"] for r in rows]),
        "averages": {"grasp_error_mean_m": "over the successful grasps",
                     "grasp_error_mean_closed_m": "over every trial whose gripper closed",
                     "time_to_grasp_median_s": "grasp_closed_at_s over the successful grasps (and its p90)"},
        "failures": _failures(rows),
        "rows": rows,
    }


def plot_families(summary: dict[str, Any], trial_dirs: list[Path], out: Path) -> list[Path]:
    """``summary_<family>.png``: each trial's distance over time (from its ``log.npz``), the
    convergence time marked, the 0.05 m radius dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for family in summary["per_family"]:
        fig, ax = plt.subplots(figsize=(8, 4))
        for row, trial_dir in zip(summary["rows"], trial_dirs, strict=True):
            if row["family"] != family or not (trial_dir / "log.npz").is_file():
                continue
            log = np.load(trial_dir / "log.npz")
            dist = np.linalg.norm(log["ee"] - log["target"], axis=1)
            line, = ax.plot(log["t"], np.maximum(dist, 1e-4), lw=0.8,
                            label=f"trial {row['trial']}" + ("" if row["success"] else " (failed)"))
            if row["convergence_time_s"] is not None:
                t_c = row["acquired_at_s"] + row["convergence_time_s"]
                ax.plot([t_c], [CONVERGENCE_RADIUS], "o", color=line.get_color(), ms=5)
        ax.axhline(CONVERGENCE_RADIUS, ls="--", color="k", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("ee-target distance (m)")
        block = summary["per_family"][family]
        ax.set_title(f"{family}: {block['trials']} trials, success {block['success_rate']:.0%} "
                     "(dot: convergence)")
        ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        path = out / f"summary_{family}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def plot_grasps(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for k, key, label in ((0, "start_range_m", "start range from the camera (m)"),
                          (1, "start_height_m", "grasp-point height (m)")):
        for ok, colour in ((True, "tab:green"), (False, "tab:red")):
            sel = [r for r in rows if r["success"] == ok and r["grasp_error_m"] is not None]
            ax[k].scatter([r[key] for r in sel], [r["grasp_error_m"] for r in sel], c=colour, s=14,
                          label="held" if ok else "closed, not held")
        never = [r for r in rows if r["grasp_error_m"] is None]  # the gripper never closed: at 0
        ax[k].scatter([r[key] for r in never], [0.0] * len(never), c="tab:red", marker="x", s=20,
                      label="never closed")
        ax[k].set_xlabel(label)
        ax[k].set_ylabel("grasp error (m)")
    ax[0].legend()
    ax[0].set_title(f"grasp-motions: {summary['trials']} trials, success {summary['success_rate']:.0%}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_summary(sweep: str, configs: list[RunConfig], trial_dirs: list[Path], out: Path, seed: int,
                  errors: dict[int, str] | None = None) -> dict[str, Any]:
    """Read every trial's result from its directory (``errors``: run seed -> what the runner
    reported for a trial that raised); write ``summary.json`` and the plots."""
    errors = errors or {}
    results = [read_trial(d, errors.get(c.seed)) for c, d in zip(configs, trial_dirs, strict=True)]
    if sweep == "motions":
        summary = summarize_motions(configs, results, seed)
        summary["plots"] = [p.name for p in plot_families(summary, trial_dirs, out)]
    else:
        summary = summarize_grasps(configs, results, seed)
        plot_grasps(summary, out / "summary.png")
        summary["plots"] = ["summary.png"]
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def headline(summary: dict[str, Any]) -> str:
    """One line for the terminal."""
    if summary["sweep"] == "motions":
        fams = ", ".join(f"{f} {b['success_rate']:.0%}" for f, b in summary["per_family"].items())
        return (f"motions: {summary['trials']} trials, success {summary['success_rate']:.0%} ({fams}); "
                f"distance mean {summary['distance_mean_m']}, velocity error mean "
                f"{summary['velocity_error_mean_mps']}, convergence median {summary['convergence_time_median_s']}, "
                f"reacquisitions {summary['reacquisitions']}, falls {summary['falls']}")
    return (f"grasp-motions: {summary['trials']} trials, success {summary['success_rate']:.0%}, "
            f"grasp error mean {summary['grasp_error_mean_m']}, falls {summary['falls']}")
