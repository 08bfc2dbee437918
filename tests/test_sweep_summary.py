"""The scenario sweep's summary: every trial judged by experiments.trial_judge, falls and safe stops apart."""

from quadtrack.experiments.campaigns.sweep_summary import summarize


def _row(seed, **kw):
    return {"seed": seed, "ee_target_distance_mean_m": 0.01, "target_lost": False, "fell": False,
            "safe_stop": None, "grasp_success": True, "grasp_error_m": 0.01, "grasp_closed_at_s": 4.0 + seed,
            "acquisitions": 1, "convergence_time_s": 3.0, "tracked_fraction": 0.97} | kw


def test_a_safe_stop_is_a_failure_with_its_cause():
    stop = {"t_s": 3.2, "cause": "non_finite", "action": "stand", "detail": "non-finite IMU reading"}
    rows = [_row(0), _row(1, safe_stop=stop), _row(2, fell=True, grasp_success=False),
            _row(3, tracked_fraction=0.5, grasp_closed_at_s=None, grasp_success=False)]
    grasp = summarize(rows, grasp=True)
    assert grasp["success_rate"] == 0.25 and grasp["falls"] == 1 and grasp["safe_stops"] == 1
    assert grasp["other_failures"] == 1 and grasp["time_to_grasp_median_s"] == 4.0
    assert [(f["seed"], f["why"]) for f in grasp["failures"]] == [
        (1, "safe stop (non_finite)"), (2, "fell"), (3, "gripper never closed")]
    track = summarize(rows, grasp=False)
    assert [f["seed"] for f in track["failures"]] == [1, 2, 3] and track["success_rate"] == 0.25
    assert track["failures"][2]["outcome"] == "failed" and "tracked_fraction" in track["failures"][2]["why"]
    assert track["success_ci95"][0] < 0.25 < track["success_ci95"][1]


def test_an_error_row_is_counted_as_an_error():
    summary = summarize([_row(0), {"seed": 1, "error": "worker died", "grasp_success": False}], grasp=True)
    assert summary["errors"] == 1 and summary["failures"][0]["outcome"] == "error"
