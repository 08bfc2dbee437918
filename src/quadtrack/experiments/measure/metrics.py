"""Metrics of a run, computed from its 30 Hz log against the ground truth.

Averages over a window
    "mean" metrics (``ee_target_distance_mean_m``, ``velocity_error_mean_mps``,
    ``arm_active_fraction``) average over ``t >= settle``; a run that ended before ``settle``
    (a grasp run stops once the grasp has been judged) averages over the whole run instead.
    ``mean_window_s = [t_first, t_last]`` says which samples were actually averaged.  "final"
    is the last sample.  The velocity error is ``|v_T_hat - v_T|`` with both in the world frame
    (the estimate is zero while the target is lost).

Acquisition and loss episodes
    A sample has *features* when the servo used a detection (neither ``lost`` nor ``coasting``,
    the bridged dropout).  The target is *acquired* at the first sample with features
    (``target_acquired_at_s``, ``None`` if never); the frames before it (start-up, camera latency,
    a target that starts out of view) are acquisition, not a loss.  A *loss episode* is a maximal
    run of ``lost`` samples after acquisition: ``start_s`` is its first sample, ``end_s`` the
    first sample with features after it (``None`` if never regained), ``duration_s`` the
    difference (to the end of the run if never regained), ``reason`` the servo's reason at its
    start.  ``lost_events`` lists every episode; ``acquisitions = 1 + reacquisitions`` where
    ``reacquisitions`` counts the episodes that were regained.

Convergence (radius ``r = CONVERGENCE_RADIUS`` = 0.05 m on the end-effector-target distance)
    An episode is *the target's doing* when it was regained and the target could not be seen
    when it began: the log's ground-truth ``target_visible`` channel was 0 at its start (the target
    was hidden — its motion's ``hidden`` intervals — or not wholly inside the image).
    Such an episode is *excused* from its start until the distance is first back within ``r``
    after the target was regained (no tracker can be within ``r`` of what it cannot see, nor
    be back the instant it sees it again).  The *judged* samples are those after acquisition
    that are not excused.

    ``convergence_time_s = t_c - t_acquired`` where ``t_c`` is the first judged sample, with the
    distance ``<= r``, from which every judged sample of the next ``CONVERGENCE_HOLD_S`` (2 s,
    which must lie inside the run) is within ``r``; ``None`` if there is none.  A hold window, not
    "within ``r`` for the rest of the run": with the latter one late excursion would move the
    convergence time to the end and leave ``tracked_fraction`` nothing to measure.
    ``tracked_fraction`` is the fraction of judged samples with ``t >= t_c`` within ``r``;
    ``distance_mean_after_convergence_m`` and ``velocity_error_mean_after_convergence_mps``
    average over the same samples; all three are ``None`` if the run never converged.  A loss
    that is not the target's doing (a detector failure with the target in view, an episode never
    regained) stays judged and counts against them.

``velocity_convergence_time_s`` is the same for the velocity error ``|v_T_hat - v_T|`` with the
radius ``VELOCITY_RADIUS`` = 0.03 m/s: how long after acquisition the observer's estimate takes to
settle within 0.03 m/s of the truth (the issue's target for line-0.3: within 4 s).

Search
    ``search_time_s`` lists, per loss episode, how long the target went unseen: its ``duration_s``
    (from the loss until the servo used a detection again, or to the run's end if never).
    ``search_episodes`` gives each with ``found`` (regained) and ``target_distance_max_m``, the
    largest end-effector-target distance during it (ground truth: whether the target stayed
    within reach of a search).

``state_fractions`` gives the fraction of the run's samples spent in each behaviour
(``servo.behaviours.BEHAVIOURS``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.servo.behaviours import BEHAVIOURS

#: End-effector-target distance (m) within which the target counts as tracked.
CONVERGENCE_RADIUS = 0.05
#: How long (s) the distance must stay within the radius for the run to count as converged.
CONVERGENCE_HOLD_S = 2.0
#: Velocity error (m/s) within which the target's velocity estimate counts as converged.
VELOCITY_RADIUS = 0.03


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last + 1), ...]`` of the maximal runs of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def loss_episodes(log: RunLog) -> list[dict[str, Any]]:
    """Every loss episode after acquisition (see the module docstring), in time order.

    Each: ``start_s``, ``end_s`` (``None`` if never regained), ``duration_s``, ``reason``, and
    ``target_caused`` (the target could not be seen when it began), with the sample indices
    ``_start``, ``_end`` (``None`` if never regained) for :func:`compute_metrics`."""
    d = log.data
    t = d["t"]
    if len(t) == 0:
        return []
    lost = d["lost"] > 0.5
    features = ~lost & ~(d["coasting"] > 0.5)
    if not features.any():
        return []
    first = int(np.argmax(features))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    visible = d.get("target_visible")
    episodes = []
    for i0, i1 in _runs(lost):
        if i0 < first:
            continue  # the pre-acquisition stretch is acquisition
        later = np.flatnonzero(features[i1:])
        end = i1 + int(later[0]) if later.size else None
        reasons = [r for tr, r in log.reasons if t[i0] - 1e-9 <= tr <= t[i1 - 1] + 1e-9]
        caused = visible is not None and visible[i0] < 0.5
        stop = float(t[end]) if end is not None else float(t[-1] + dt)
        episodes.append({"start_s": float(t[i0]), "end_s": None if end is None else float(t[end]),
                         "duration_s": stop - float(t[i0]), "reason": reasons[0] if reasons else "lost",
                         "target_caused": bool(caused), "_start": i0, "_end": end})
    return episodes


def convergence(t: np.ndarray, dist: np.ndarray, judged: np.ndarray, radius: float = CONVERGENCE_RADIUS,
                hold: float = CONVERGENCE_HOLD_S) -> int | None:
    """Index of ``t_c``: the first judged sample within ``radius`` from which every judged sample
    of the next ``hold`` s is within ``radius`` (the window inside the run); ``None`` if none."""
    bad = judged & (dist > radius)
    n = len(t)
    # next_bad[k]: the first bad index >= k (n if none)
    idx = np.where(bad, np.arange(n), n)
    next_bad = np.minimum.accumulate(idx[::-1])[::-1]
    t_next_bad = np.append(t, np.inf)[next_bad]
    ok = judged & ~bad & (t_next_bad > t + hold) & (t + hold <= t[-1] + 1e-9)
    return int(np.argmax(ok)) if ok.any() else None


def compute_metrics(log: RunLog, settle: float) -> dict[str, Any]:
    """Every metric of the module docstring."""
    d = log.data
    t = d["t"]
    after = t >= settle
    if not np.any(after):
        after = np.ones_like(t, dtype=bool)
    dist = np.linalg.norm(d["ee"] - d["target"], axis=1)
    vel_err = np.linalg.norm(d["v_T_hat"] - d["target_velocity"], axis=1)
    lost = d["lost"] > 0.5
    valid = ~lost & ~(d["coasting"] > 0.5)
    first = int(np.argmax(valid)) if valid.any() else len(t)
    lost_after_acquired = lost.copy()
    lost_after_acquired[:first] = False
    metrics: dict[str, Any] = {
        "ee_target_distance_mean_m": float(dist[after].mean()),
        "ee_target_distance_final_m": float(dist[-1]),
        "ee_target_distance_max_after_settle_m": float(dist[after].max()),
        "velocity_error_mean_mps": float(vel_err[after].mean()),
        "velocity_error_final_mps": float(vel_err[-1]),
        "mean_window_s": [float(t[after][0]), float(t[after][-1])],
        "target_in_view_fraction": float(1.0 - np.mean(lost | (d["coasting"] > 0.5))),
        "dropout_frames": int((d["coasting"] > 0.5).sum()),
        "target_lost": bool(lost_after_acquired.any()) or not valid.any(),
        "target_acquired_at_s": float(t[first]) if valid.any() else None,
        "arm_active_fraction": float(d["arm_active"][after].mean()),
        "roll_pitch_rms_rad": float(np.sqrt(np.mean(d["roll"] ** 2 + d["pitch"] ** 2))),
    }
    state = np.rint(d["state"]).astype(int)
    metrics["state_fractions"] = {name: float(np.mean(state == i)) for i, name in enumerate(BEHAVIOURS)}
    episodes = loss_episodes(log)
    regained = sum(e["end_s"] is not None for e in episodes)
    metrics["acquisitions"] = (1 + regained) if valid.any() else 0
    metrics["reacquisitions"] = regained
    judged = np.arange(len(t)) >= first
    for e in episodes:
        if e["target_caused"] and e["_end"] is not None:
            back = np.flatnonzero(dist[e["_end"]:] <= CONVERGENCE_RADIUS)
            judged[e["_start"]:e["_end"] + int(back[0]) if back.size else len(t)] = False
    k_c = convergence(t, dist, judged) if valid.any() else None
    post = judged & (np.arange(len(t)) >= (k_c if k_c is not None else len(t)))
    metrics.update(
        convergence_time_s=None if k_c is None else float(t[k_c] - t[first]),
        converged_at_s=None if k_c is None else float(t[k_c]),
        tracked_fraction=float(np.mean(dist[post] <= CONVERGENCE_RADIUS)) if post.any() else None,
        distance_mean_after_convergence_m=float(dist[post].mean()) if post.any() else None,
        velocity_error_mean_after_convergence_mps=float(vel_err[post].mean()) if post.any() else None,
        judged_fraction=float(judged.mean()) if len(t) else 0.0,
    )
    k_v = convergence(t, vel_err, judged, VELOCITY_RADIUS) if valid.any() else None
    metrics["velocity_convergence_time_s"] = None if k_v is None else float(t[k_v] - t[first])
    metrics["lost_events"] = [{k: v for k, v in e.items() if not k.startswith("_")} for e in episodes]
    metrics["search_time_s"] = [e["duration_s"] for e in episodes]
    metrics["search_episodes"] = [
        {"start_s": e["start_s"], "search_time_s": e["duration_s"], "found": e["end_s"] is not None,
         "target_distance_max_m": float(dist[e["_start"]:(e["_end"] if e["_end"] is not None else len(t))].max())}
        for e in episodes]
    return metrics
