"""Run metrics on synthetic 30 Hz logs with known answers (no simulation)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack.experiments.measure.metrics import CONVERGENCE_HOLD_S, CONVERGENCE_RADIUS, compute_metrics
from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.servo.behaviours import BEHAVIOURS, LOST, SEARCHING, TRACKING

RATE = 30.0


def synthetic_log(duration: float, distance, lost=(), coasting=(), reasons=(), visible=None) -> RunLog:
    """A log whose end effector is ``distance(t)`` m from a target that moves along +x at 0.3 m/s;
    ``lost``/``coasting``: ``[(t0, t1), ...]`` intervals (s, t0 <= t < t1) of those flags;
    ``reasons``: ``[(t, reason)]`` as the servo would log them; ``visible``: ``[(t0, t1)]`` where
    the ground-truth ``target_visible`` channel is 0 (no channel if ``None``)."""
    n = int(round(duration * RATE))
    log = RunLog(n, 6)
    d = log.data
    t = np.arange(n) / RATE
    d["t"][:] = t
    d["target"][:, 0] = 1.3 + 0.3 * t
    d["target"][:, 2] = 0.57
    d["ee"][:] = d["target"]
    d["ee"][:, 1] += np.array([distance(x) for x in t])
    d["target_velocity"][:, 0] = 0.3
    d["v_T_hat"][:, 0] = 0.3 + 0.01  # a constant 0.01 m/s estimation error while seen
    d["state"][:] = TRACKING
    for t0, t1 in lost:
        m = (t >= t0) & (t < t1)
        d["lost"][m] = 1.0
        d["state"][m] = LOST
        d["v_T_hat"][m] = 0.0
    for t0, t1 in coasting:
        d["coasting"][(t >= t0) & (t < t1)] = 1.0
    if visible is not None:
        d["target_visible"] = np.ones(n)
        for t0, t1 in visible:
            d["target_visible"][(t >= t0) & (t < t1)] = 0.0
    log.reasons = list(reasons)
    return log


def near(x: float) -> float:
    """Index-aligned sample time of ``x`` (s)."""
    return round(x * RATE) / RATE


def test_exponential_approach_converges_when_it_enters_the_radius():
    # d(t) = 0.3 exp(-t / 1.5): enters 0.05 m at t = 1.5 ln 6 and stays
    log = synthetic_log(20.0, lambda t: 0.3 * np.exp(-t / 1.5))
    m = compute_metrics(log, settle=10.0)
    t_enter = 1.5 * np.log(0.3 / CONVERGENCE_RADIUS)
    assert m["target_acquired_at_s"] == 0.0
    assert m["convergence_time_s"] == pytest.approx(t_enter, abs=1.0 / RATE)
    assert m["tracked_fraction"] == 1.0
    assert m["velocity_error_mean_after_convergence_mps"] == pytest.approx(0.01)
    assert m["acquisitions"] == 1 and m["reacquisitions"] == 0 and m["lost_events"] == []
    assert m["mean_window_s"] == [10.0, pytest.approx(20.0 - 1.0 / RATE)]
    assert m["state_fractions"]["tracking"] == 1.0 and set(m["state_fractions"]) == set(BEHAVIOURS)


def test_a_dip_shorter_than_the_hold_is_not_convergence():
    # within the radius for 1.5 s (< the 2 s hold) at 2 s, then out, then in for good from 6 s
    log = synthetic_log(15.0, lambda t: 0.02 if 2.0 <= t < 3.5 or t >= 6.0 else 0.2)
    m = compute_metrics(log, settle=5.0)
    assert m["convergence_time_s"] == pytest.approx(6.0)
    assert m["tracked_fraction"] == 1.0
    assert m["distance_mean_after_convergence_m"] == pytest.approx(0.02)


def test_late_excursion_shows_in_tracked_fraction_not_convergence():
    log = synthetic_log(20.0, lambda t: 0.2 if t < 3.0 or 12.0 <= t < 14.0 else 0.01)
    m = compute_metrics(log, settle=10.0)
    assert m["convergence_time_s"] == pytest.approx(3.0)
    assert m["tracked_fraction"] == pytest.approx(1.0 - 2.0 / 17.0, abs=1.0 / (17 * RATE))
    assert m["distance_mean_after_convergence_m"] == pytest.approx((2 * 0.2 + 15 * 0.01) / 17, rel=1e-2)


def test_never_within_radius_never_converges():
    m = compute_metrics(synthetic_log(10.0, lambda t: 0.08), settle=5.0)
    assert m["convergence_time_s"] is None and m["tracked_fraction"] is None
    assert m["distance_mean_after_convergence_m"] is None
    assert m["velocity_error_mean_after_convergence_mps"] is None
    # within the radius only at the very end: the hold window would leave the run
    m = compute_metrics(synthetic_log(10.0, lambda t: 0.01 if t > 9.0 else 0.2), settle=5.0)
    assert m["convergence_time_s"] is None


def test_pre_acquisition_stretch_is_acquisition_not_a_loss():
    log = synthetic_log(12.0, lambda t: 0.3 if t < 3.0 else 0.01, lost=[(0.0, 1.0)],
                        reasons=[(0.0, "no detection")])
    m = compute_metrics(log, settle=5.0)
    assert m["target_acquired_at_s"] == pytest.approx(1.0)
    assert m["lost_events"] == [] and not m["target_lost"]
    assert m["acquisitions"] == 1
    assert m["convergence_time_s"] == pytest.approx(2.0)  # from acquisition (1 s) to 3 s


def test_never_acquired():
    log = synthetic_log(5.0, lambda t: 0.01, lost=[(0.0, 5.0)], reasons=[(0.0, "no detection")])
    m = compute_metrics(log, settle=2.0)
    assert m["target_acquired_at_s"] is None and m["acquisitions"] == 0 and m["reacquisitions"] == 0
    assert m["convergence_time_s"] is None and m["tracked_fraction"] is None and m["lost_events"] == []
    assert m["target_lost"]


def three_losses(**kw) -> RunLog:
    """Converged by 2 s; loss 1 (5-7 s) while hidden, back within the radius 1 s after regaining;
    loss 2 (10-11 s) a detector failure with the target at 0.2 m; loss 3 from 20 s, never regained."""
    def distance(t):
        if t < 2.0:
            return 0.2
        if 5.0 <= t < 8.0:
            return 0.4  # fell behind while it could not see the target, and re-converging
        if 10.0 <= t < 11.0:
            return 0.2
        if t >= 20.0:
            return 0.5
        return 0.01
    return synthetic_log(25.0, distance, lost=[(5.0, 7.0), (10.0, 11.0), (20.0, 25.0)],
                         coasting=[(4.9, 5.0), (9.9, 10.0)],
                         reasons=[(5.0, "no detection"), (10.0, "need all 4 feature points"), (20.0, "no detection")],
                         **kw)


def test_three_loss_episodes():
    # the target cannot be seen (hidden, or out of the image) at the first and the third
    m = compute_metrics(three_losses(visible=[(4.8, 6.8), (19.5, 25.0)]), settle=10.0)
    ev = m["lost_events"]
    assert [e["start_s"] for e in ev] == [pytest.approx(5.0), pytest.approx(10.0), pytest.approx(20.0)]
    assert [e["end_s"] for e in ev] == [pytest.approx(7.0), pytest.approx(11.0), None]
    assert [e["duration_s"] for e in ev] == [pytest.approx(2.0), pytest.approx(1.0), pytest.approx(5.0)]
    assert [e["reason"] for e in ev] == ["no detection", "need all 4 feature points", "no detection"]
    # only the first is excused: the target hid, then was regained (the third never was)
    assert [e["target_caused"] for e in ev] == [True, False, True]
    assert m["reacquisitions"] == 2 and m["acquisitions"] == 3 and m["target_lost"]
    assert m["convergence_time_s"] == pytest.approx(2.0)
    # judged after 2 s: 23 s minus the excused 5-8 s = 20 s; out of the radius: 10-11 s and 20-25 s
    assert m["tracked_fraction"] == pytest.approx(14.0 / 20.0, abs=2.0 / (20 * RATE))
    assert m["state_fractions"]["lost"] == pytest.approx(8.0 / 25.0, abs=1.0 / (25 * RATE))
    assert m["state_fractions"]["tracking"] == pytest.approx(17.0 / 25.0, abs=1.0 / (25 * RATE))
    assert m["state_fractions"][BEHAVIOURS[SEARCHING]] == 0.0
    # each episode's search time, whether it was found, the farthest the target got meanwhile
    assert m["search_time_s"] == [pytest.approx(2.0), pytest.approx(1.0), pytest.approx(5.0)]
    assert [e["found"] for e in m["search_episodes"]] == [True, True, False]
    assert [e["target_distance_max_m"] for e in m["search_episodes"]] == [pytest.approx(0.4), pytest.approx(0.2),
                                                                          pytest.approx(0.5)]


def test_unexcused_loss_counts_against_tracking():
    # the same log with nothing saying the target hid: the 5-8 s stretch is judged
    m = compute_metrics(three_losses(), settle=10.0)
    assert not any(e["target_caused"] for e in m["lost_events"])
    assert m["tracked_fraction"] == pytest.approx(14.0 / 23.0, abs=2.0 / (23 * RATE))


def test_grasp_run_ending_before_settle_averages_the_whole_run():
    log = synthetic_log(6.0, lambda t: 0.1 if t < 1.0 else 0.01)
    m = compute_metrics(log, settle=10.0)
    assert m["mean_window_s"] == [0.0, pytest.approx(6.0 - 1.0 / RATE)]
    assert m["ee_target_distance_mean_m"] == pytest.approx((1.0 * 0.1 + 5.0 * 0.01) / 6.0, rel=1e-2)


def oracle_convergence(t, dist, judged):
    """The definition, literally: the first judged k within the radius with every judged sample of
    [t_k, t_k + hold] within it and t_k + hold inside the run."""
    for k in range(len(t)):
        if not judged[k] or dist[k] > CONVERGENCE_RADIUS or t[k] + CONVERGENCE_HOLD_S > t[-1] + 1e-9:
            continue
        window = judged & (t >= t[k]) & (t <= t[k] + CONVERGENCE_HOLD_S)
        if np.all(dist[window] <= CONVERGENCE_RADIUS):
            return k
    return None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.12), st.integers(1, 90)), min_size=1, max_size=12),
       st.integers(0, 60))
def test_convergence_matches_its_definition(pieces, lost_from):
    """Piecewise-constant distances of random lengths against the literal definition."""
    dist = np.concatenate([np.full(n, x) for x, n in pieces])
    n = len(dist)
    log = synthetic_log(n / RATE, lambda t: dist[min(int(round(t * RATE)), n - 1)],
                        lost=[(0.0, lost_from / RATE)])
    m = compute_metrics(log, settle=0.0)
    t = log.data["t"]
    first = min(lost_from, n)
    judged = np.arange(n) >= first
    measured = np.linalg.norm(log.data["ee"] - log.data["target"], axis=1)
    k = oracle_convergence(t, measured, judged) if first < n else None
    if k is None:
        assert m["convergence_time_s"] is None
    else:
        assert m["convergence_time_s"] == pytest.approx(t[k] - t[first])
        post = judged & (np.arange(n) >= k)
        assert m["tracked_fraction"] == pytest.approx(np.mean(measured[post] <= CONVERGENCE_RADIUS))


def test_run_log_records_a_reason_at_every_loss_episode():
    """Two episodes with the same reason are two entries (the metrics need one per episode)."""
    from quadtrack.servo.ibvs_controller import IbvsOutput
    from quadtrack.servo.reference_law import ReferenceCommand
    from quadtrack.state import BaseState

    cmd = ReferenceCommand(np.zeros(3), np.zeros(3), np.zeros(6), False)
    z = np.zeros(3)
    seen = IbvsOutput(cmd, False, "", z, z, z, z, z, np.eye(3))
    gone = IbvsOutput(cmd, True, "no detection", z, z, z, z, z, np.eye(3))
    base = BaseState(R_I_B=np.eye(3), omega_B=z, v_B=z)
    pattern = [seen, gone, gone, seen, gone, seen]
    log = RunLog(len(pattern), 6)
    for k, out in enumerate(pattern):
        log.record(k, t=k / RATE, out=out, base=base, q_arm=np.zeros(6), ee=z, target=z, target_velocity=z, p_B=z)
    assert log.reasons == [(1 / RATE, "no detection"), (4 / RATE, "no detection")]
    m = compute_metrics(log, settle=0.0)
    assert [(e["start_s"], e["end_s"]) for e in m["lost_events"]] == [(1 / RATE, 3 / RATE), (4 / RATE, 5 / RATE)]


def test_velocity_convergence_time_is_when_the_estimate_settles_within_the_radius():
    log = synthetic_log(20.0, lambda t: 0.0)
    d = log.data
    # the estimate rises from 0 toward 0.3 m/s with a 1 s time constant: within 0.03 at t = ln 10
    d["v_T_hat"][:, 0] = 0.3 * (1.0 - np.exp(-d["t"]))
    m = compute_metrics(log, settle=10.0)
    assert m["velocity_convergence_time_s"] == pytest.approx(np.log(10.0), abs=1.0 / RATE)
    d["v_T_hat"][:, 0] = 0.0  # never: woSTO
    assert compute_metrics(log, settle=10.0)["velocity_convergence_time_s"] is None
