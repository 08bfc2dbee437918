"""Metrics of a run, computed from its log against the ground truth.

"mean" metrics average over ``t >= settle``; "final" is the last sample.  ``target_in_view_fraction``
counts the steps with usable features; ``target_lost`` says whether the servo declared the target
lost (features missing for longer than the dropout it bridges) after it had first seen it — the
steps before the first detection (camera latency at start-up) are acquisition, timed by
``target_acquired_at_s`` (``None`` if it never was).  The velocity error is
``|v_T_hat - v_T|`` with both in the world frame (the estimate is zero while the target is lost).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadtrack.experiments.run_log import RunLog


def compute_metrics(log: RunLog, settle: float) -> dict[str, Any]:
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
    return {
        "ee_target_distance_mean_m": float(dist[after].mean()),
        "ee_target_distance_final_m": float(dist[-1]),
        "ee_target_distance_max_after_settle_m": float(dist[after].max()),
        "velocity_error_mean_mps": float(vel_err[after].mean()),
        "velocity_error_final_mps": float(vel_err[-1]),
        "target_in_view_fraction": float(1.0 - np.mean(lost | (d["coasting"] > 0.5))),
        "dropout_frames": int((d["coasting"] > 0.5).sum()),
        "target_lost": bool(lost_after_acquired.any()) or not valid.any(),
        "target_acquired_at_s": float(t[first]) if valid.any() else None,
        "arm_active_fraction": float(d["arm_active"][after].mean()),
        "roll_pitch_rms_rad": float(np.sqrt(np.mean(d["roll"] ** 2 + d["pitch"] ** 2))),
    }
