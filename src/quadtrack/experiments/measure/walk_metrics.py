"""Figures of merit of a locomotion run, from the runner's log (ground truth used here only).

Velocity figures are taken in the steady window (after the stand, the command ramp and ``settle``
s) and averaged over whole gait periods first: a trot's body velocity oscillates within each stride
by several cm/s, and the requirement ("steady-state velocity error") is about the mean motion.

* ``velocity_tracking_error_mean_mps``: mean over gait periods of ``|mean(v_B,xy) - v_cmd|``
  (body frame, planar).
* ``velocity_error_instantaneous_mean_mps``: the same without period averaging.
* ``yaw_rate_error_mean_rps``: mean over gait periods of ``|mean(omega_z) - r_cmd|``.
* ``estimator_velocity_rmse_mps``: RMS of ``|v_est - v_true|`` (world, 3-D) after the stand.
* ``estimator_position_drift_fraction``: ``|p_est - p_true|`` at the end divided by the distance
  walked (the true base's horizontal path length); leg odometry has no absolute position, so this
  says how consistently the estimator integrates its own velocity.  ``None`` below 0.1 m walked.
* ``roll_pitch_rms_rad``: RMS of ``sqrt(roll^2 + pitch^2)`` over the run.
* ``fell``: the robot fell at some instant (``sim.fall.fallen``: base below a fraction of its
  standing height, or tipped beyond the rule's tilt), on the ground truth.
* ``safe_stop``: the latched safe stop in words (``""`` without one), counted apart from falls.
"""

from __future__ import annotations

import numpy as np

from quadtrack.locomotion.mpc import STATUS_OK
from quadtrack.sim.fall import body_up_z, ever_fallen

Array = np.ndarray


def _period_means(t: Array, x: Array, period: float) -> Array:
    bins = np.floor((t - t[0]) / period).astype(int)
    full = [b for b in np.unique(bins) if np.sum(bins == b) > 1 and (b + 1) * period <= t[-1] - t[0] + 1e-9]
    return np.array([x[bins == b].mean(axis=0) for b in full]) if full else x.mean(axis=0, keepdims=True)


#: Below this distance walked (m) the drift fraction is not reported: it would divide by the sway.
MIN_DRIFT_DISTANCE = 0.1


def position_drift_fraction(est_position: Array, true_position: Array) -> float | None:
    """Final estimated-position error over the distance walked.

    Args:
        est_position, true_position: base positions (world, m), (n, 3), same instants.

    Returns:
        ``|p_est[-1] - p_true[-1]| / sum |Δ p_true,xy|``, or ``None`` when less than
        :data:`MIN_DRIFT_DISTANCE` was walked (or there are no samples).
    """
    drift = PositionDrift()
    for est, true in zip(np.asarray(est_position, float), np.asarray(true_position, float), strict=True):
        drift.add(est, true)
    return drift.fraction()


class PositionDrift:
    """:func:`position_drift_fraction` one sample at a time, in constant memory (a run's loop)."""

    def __init__(self) -> None:
        self.walked = 0.0
        self._est: Array | None = None
        self._true: Array | None = None

    def add(self, est: Array, true: Array) -> None:
        """The estimated and true base positions (world, m), (3,), of the next instant."""
        true = np.array(true, float)
        if self._true is not None:
            self.walked += float(np.linalg.norm(true[:2] - self._true[:2]))
        self._est, self._true = np.array(est, float), true

    def fraction(self) -> float | None:
        if self._true is None or self.walked < MIN_DRIFT_DISTANCE:
            return None
        return float(np.linalg.norm(self._est - self._true) / self.walked)


class RunningRms:
    """The root mean square of a stream of numbers (NaN before the first), in constant memory."""

    def __init__(self) -> None:
        self.total, self.count = 0.0, 0

    def add(self, value: float) -> None:
        self.total += float(value) ** 2
        self.count += 1

    def value(self) -> float:
        return float(np.sqrt(self.total / self.count)) if self.count else float("nan")


def walk_metrics(log: dict[str, Array], *, command: Array, steady_start: float, gait_period: float,
                 stand_time: float, standing_height: float, fall_rule, safe_stop: str | None, mpc_ms: list[float],
                 mpc_status: list[str], wall_s: float, sim_s: float) -> dict:
    t = log["t"]
    cmd = np.asarray(command, float)
    steady = t >= steady_start
    walking = t >= stand_time
    out: dict = {}
    if np.sum(steady) > 2:
        v_xy = log["true_velocity_body"][steady, :2]
        wz = log["true_omega_body"][steady, 2]
        vm = _period_means(t[steady], v_xy, gait_period)
        wm = _period_means(t[steady], wz[:, None], gait_period)[:, 0]
        out["velocity_tracking_error_mean_mps"] = float(np.mean(np.linalg.norm(vm - cmd[:2], axis=1)))
        out["velocity_error_instantaneous_mean_mps"] = float(np.mean(np.linalg.norm(v_xy - cmd[:2], axis=1)))
        out["yaw_rate_error_mean_rps"] = float(np.mean(np.abs(wm - cmd[2])))
        out["mean_velocity_body_mps"] = [float(v) for v in v_xy.mean(axis=0)]
        out["mean_yaw_rate_rps"] = float(wz.mean())
    else:
        out["velocity_tracking_error_mean_mps"] = float("nan")
        out["velocity_error_instantaneous_mean_mps"] = float("nan")
        out["yaw_rate_error_mean_rps"] = float("nan")
    ev = log["est_velocity"][walking] - log["true_velocity"][walking]
    out["estimator_velocity_rmse_mps"] = float(np.sqrt(np.mean(np.sum(ev ** 2, axis=1)))) if len(ev) else float("nan")
    out["estimator_position_drift_fraction"] = position_drift_fraction(log["est_position"], log["true_position"])
    out["fell"] = ever_fallen(log["true_position"][:, 2], body_up_z(log["true_rpy"]), standing_height, fall_rule)
    out["safe_stop"] = safe_stop or ""
    rp = log["true_rpy"][:, :2]
    out["roll_pitch_rms_rad"] = float(np.sqrt(np.mean(np.sum(rp ** 2, axis=1))))
    ms = np.asarray(mpc_ms, float)
    out["mpc_solve_ms_median"] = float(np.median(ms)) if ms.size else float("nan")
    out["mpc_solve_ms_p99"] = float(np.percentile(ms, 99)) if ms.size else float("nan")
    out["mpc_updates"] = int(ms.size)
    out["mpc_failures"] = int(sum(s != STATUS_OK for s in mpc_status))
    out["distance_m"] = float(np.linalg.norm(log["true_position"][-1, :2] - log["true_position"][0, :2]))
    out["sim_time_s"] = float(sim_s)
    out["wall_time_s"] = float(wall_s)
    out["real_time_factor"] = float(sim_s / wall_s) if wall_s > 0 else float("nan")
    return out


def push_recovery(log: dict[str, Array], start: float, duration: float, command: Array,
                  tolerance: float = 0.1, window: float = 1.0) -> dict:
    """After a push ending at ``start + duration``: peak planar velocity error and the time until the
    period-free velocity error stays below ``tolerance`` (m/s) for ``window`` s (NaN if never)."""
    t = log["t"]
    after = t >= start
    err = np.linalg.norm(log["true_velocity_body"][:, :2] - np.asarray(command, float)[:2], axis=1)
    # smooth over 0.2 s so the trot's own ripple is not counted as a disturbance
    k = max(1, int(round(0.2 / np.median(np.diff(t)))))
    smooth = np.convolve(err, np.ones(k) / k, mode="same")
    peak = float(err[after].max()) if np.any(after) else float("nan")
    recovered = float("nan")
    idx = np.flatnonzero(after)
    for j in idx:
        if t[j] < start + duration:
            continue
        span = (t >= t[j]) & (t <= t[j] + window)
        if t[j] + window <= t[-1] and np.all(smooth[span] < tolerance):
            recovered = float(t[j] - start)
            break
    return {"push_peak_velocity_error_mps": peak, "push_recovery_time_s": recovered}
