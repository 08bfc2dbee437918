"""One trial judge (experiments.trial_judge): outcomes in order, Wilson intervals, tallies."""

import math

import numpy as np
import pytest

from quadtrack.experiments.measure.trial_judge import judge_trial, tally, wilson_interval

GOOD = {"fell": False, "safe_stop": None, "acquisitions": 1, "convergence_time_s": 2.0, "tracked_fraction": 0.95,
        "grasp_closed_at_s": 5.0, "grasp_success": True}


def test_outcomes_in_their_order():
    assert judge_trial(GOOD, "follow").success and judge_trial(GOOD, "grasp").success
    assert judge_trial(None, "grasp", "boom").outcome == "error"
    # a fall outranks a safe stop, which outranks the task
    both = GOOD | {"fell": True, "safe_stop": {"cause": "tilt"}, "grasp_success": False}
    assert judge_trial(both, "grasp").outcome == "fell"
    assert judge_trial(GOOD | {"safe_stop": {"cause": "tilt"}}, "follow").reason == "safe stop (tilt)"
    assert judge_trial(GOOD | {"tracked_fraction": 0.89}, "follow").outcome == "failed"
    assert judge_trial(GOOD | {"convergence_time_s": None}, "follow").reason == "never converged"
    assert judge_trial(GOOD | {"grasp_success": False}, "grasp").reason == "object not held"
    with pytest.raises(ValueError):
        judge_trial(GOOD, "dance")


def test_wilson_interval_matches_its_definition_and_coverage():
    lo, hi = wilson_interval(98, 100)
    assert lo == pytest.approx(0.9300, abs=1e-4) and hi == pytest.approx(0.9945, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) is None
    # coverage (exact, from the binomial pmf): averaged over true rates the 95 % interval holds the
    # rate about 95 % of the time (Wilson's is close to nominal on average, unlike the Wald interval)
    n = 50
    cover = []
    for p in np.linspace(0.5, 0.98, 49):
        pmf = [math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(n + 1)]
        cover.append(sum(w for k, w in enumerate(pmf) if wilson_interval(k, n)[0] <= p <= wilson_interval(k, n)[1]))
    assert 0.94 < np.mean(cover) < 0.96 and min(cover) > 0.85


def test_tally_counts_falls_and_safe_stops_apart():
    verdicts = [judge_trial(m, "grasp") for m in (GOOD, GOOD | {"grasp_closed_at_s": 9.0}, GOOD | {"fell": True},
                                                  GOOD | {"safe_stop": {"cause": "exception"}},
                                                  GOOD | {"grasp_success": False})]
    t = tally(verdicts, [5.0, 9.0, 1.0, 1.0, 3.0])
    assert (t["successes"], t["falls"], t["safe_stops"], t["other_failures"], t["errors"]) == (2, 1, 1, 1, 0)
    assert t["time_to_grasp_median_s"] == 7.0 and t["time_to_grasp_p90_s"] == pytest.approx(8.6)
    assert math.isclose(t["success_rate"], 0.4)
