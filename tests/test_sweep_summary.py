"""The sweep's summary counts a latched safe stop as a failed trial, with its cause."""

from quadtrack.experiments.sweep_summary import summarize


def _row(seed, **kw):
    return {"seed": seed, "ee_target_distance_mean_m": 0.01, "target_lost": False, "fell": False,
            "safe_stop": None, "grasp_success": True, "grasp_error_m": 0.01} | kw


def test_a_safe_stop_is_a_failure_with_its_cause():
    stop = {"t_s": 3.2, "cause": "non_finite", "action": "stand", "detail": "non-finite IMU reading"}
    rows = [_row(0), _row(1, safe_stop=stop), _row(2, fell=True, grasp_success=False), _row(3, target_lost=True)]
    grasp = summarize(rows, grasp=True)
    assert grasp["success_rate"] == 0.5
    assert grasp["failures"] == [{"seed": 1, "why": "safe stop (non_finite)"}, {"seed": 2, "why": "fell"}]
    track = summarize(rows, grasp=False)
    assert [f["seed"] for f in track["failures"]] == [1, 2, 3] and track["success_rate"] == 0.25
    assert track["failures"][0]["why"] == "safe stop (non_finite)"
