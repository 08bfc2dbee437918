"""One judge of a trial, for every sweep: did it succeed, and if not, how did it fail.

A trial's outcome is one of :data:`OUTCOMES`, decided in this order from its ``metrics.json``
(``experiments.metrics``, ``run_scenario``) or the error its runner reported:

1. ``error``: the run raised or left no result;
2. ``fell``: the metrics' ``fell`` (``sim.fall``'s rule, relative to the robot; never a second rule here);
3. ``safe_stop``: a safe stop latched (even without a fall);
4. ``failed``: the task was not done — for a **grasp** trial the object is not in the hand after
   the hold time (``grasp_success``); for a **follow** trial the target was never acquired, the
   run never converged, or ``tracked_fraction`` < :data:`TRACKED_MIN` after convergence;
5. ``success`` otherwise.

:func:`tally` sums verdicts into what every summary reports: the success rate with its 95 % Wilson
score interval (:func:`wilson_interval`), falls and safe stops counted apart from the other
failures, and the time to grasp (``grasp_closed_at_s`` of the successful grasps) median and p90.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

#: what a trial is asked to do
TASKS = ("follow", "grasp")
#: a trial's outcome, worst first
OUTCOMES = ("error", "fell", "safe_stop", "failed", "success")
#: least fraction of the judged time within the convergence radius after convergence (follow trials)
TRACKED_MIN = 0.9
#: two-sided 95 % normal quantile
Z95 = 1.959963984540054


class Verdict(NamedTuple):
    """Attributes: outcome: one of :data:`OUTCOMES`.  reason: why it failed, in words ('' on success)."""

    outcome: str
    reason: str = ""

    @property
    def success(self) -> bool:
        return self.outcome == "success"


def judge_trial(metrics: dict[str, Any] | None, task: str, error: str | None = None) -> Verdict:
    """The verdict on one trial of ``task`` (:data:`TASKS`) from its metrics, or the runner's ``error``."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    if error is not None or metrics is None:
        return Verdict("error", f"error: {error or 'no result'}")
    if metrics.get("fell"):
        return Verdict("fell", "fell")
    if metrics.get("safe_stop"):
        return Verdict("safe_stop", f"safe stop ({(metrics['safe_stop'] or {}).get('cause', '?')})")
    if task == "grasp":
        if metrics.get("grasp_closed_at_s") is None:
            return Verdict("failed", "gripper never closed")
        if not metrics.get("grasp_success"):
            return Verdict("failed", "object not held")
        return Verdict("success")
    if not metrics.get("acquisitions"):
        return Verdict("failed", "never acquired")
    if metrics.get("convergence_time_s") is None:
        return Verdict("failed", "never converged")
    tracked = metrics.get("tracked_fraction")
    if tracked is None or tracked < TRACKED_MIN:
        shown = "None" if tracked is None else f"{tracked:.2f}"
        return Verdict("failed", f"tracked_fraction {shown} < {TRACKED_MIN}")
    return Verdict("success")


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float] | None:
    """Wilson score interval of a binomial proportion ``successes / trials`` (``None`` for no trials)::

        (p + z^2/2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n),   p = k / n
    """
    if trials <= 0:
        return None
    p, n = successes / trials, trials
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    scale = 1 + z * z / n
    return (max(0.0, (centre - half) / scale), min(1.0, (centre + half) / scale))


def tally(verdicts: list[Verdict], grasp_times: list[float | None] | None = None) -> dict[str, Any]:
    """What a summary reports of ``verdicts``; ``grasp_times``: each trial's ``grasp_closed_at_s``
    (same order; only the successful trials' count)."""
    n = len(verdicts)
    counts = {o: sum(v.outcome == o for v in verdicts) for o in OUTCOMES}
    ci = wilson_interval(counts["success"], n)
    out: dict[str, Any] = {
        "trials": n, "successes": counts["success"], "success_rate": counts["success"] / max(n, 1),
        "success_ci95": None if ci is None else [ci[0], ci[1]],
        "falls": counts["fell"], "safe_stops": counts["safe_stop"], "errors": counts["error"],
        "other_failures": counts["failed"],
    }
    if grasp_times is not None:
        times = [t for v, t in zip(verdicts, grasp_times, strict=True) if v.success and t is not None]
        out["time_to_grasp_median_s"] = float(np.median(times)) if times else None
        out["time_to_grasp_p90_s"] = float(np.percentile(times, 90)) if times else None
    return out
