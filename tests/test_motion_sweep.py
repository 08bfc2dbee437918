"""``quadtrack sweep motions|grasp-motions``: trial configurations, judging and summaries (known
answers on made-up results), bad input, and a tiny end-to-end sweep that replays from its files."""

import json

import numpy as np
import pytest

from quadtrack.cli import main
from quadtrack.experiments.campaigns import motion_families as mf
from quadtrack.experiments.campaigns import motion_sweep as ms
from quadtrack.experiments.run.config import load_config


def test_trial_configs_cycle_the_families_and_hold_the_drawn_motion():
    configs = ms.trial_configs("motions", 10, seed=5)
    assert [ms.family_of(c) for c in configs] == [*mf.FAMILIES, mf.FAMILIES[0]]
    assert [c.seed for c in configs] == list(range(5, 15))
    assert configs[3].target == mf.motion_trial(5, 3).spec
    assert configs[7].duration == mf.DURATIONS["far-start"] and configs[0].settle == 10.0
    short = ms.trial_configs("motions", 1, seed=0, duration=6.0)[0]
    assert short.duration == 6.0 and short.settle == 3.0 and short.target["waypoints"][-1][0] == 6.0
    grasps = ms.trial_configs("grasp-motions", 3, seed=0)
    assert all(c.grasp and c.duration == mf.GRASP_DURATION for c in grasps)


def metrics(**kw):
    base = {"fell": False, "acquisitions": 1, "convergence_time_s": 3.0, "tracked_fraction": 0.97,
            "distance_mean_after_convergence_m": 0.02, "velocity_error_mean_after_convergence_mps": 0.03,
            "target_acquired_at_s": 0.1, "reacquisitions": 0, "lost_events": [], "wall_time_s": 20.0}
    return base | kw


def test_motion_summary_known_answers():
    configs = ms.trial_configs("motions", 5, seed=0, duration=2.0)
    far = {"start_s": 9.0, "search_time_s": 30.0, "found": False, "target_distance_max_m": 4.0}
    near = [{"start_s": 4.0, "search_time_s": t, "found": True, "target_distance_max_m": 1.0} for t in (1.0, 2.0)]
    results = [(metrics(search_episodes=[near[0], far]), None),                     # line: success
               (metrics(tracked_fraction=0.8, distance_mean_after_convergence_m=0.06, reacquisitions=2,
                        search_episodes=near[1:]), None),
               (metrics(convergence_time_s=None, tracked_fraction=None, distance_mean_after_convergence_m=None,
                        velocity_error_mean_after_convergence_mps=None), None),   # curve
               (metrics(fell=True, convergence_time_s=7.0), None),                 # stop-and-go
               (None, "RuntimeError: boom")]                                       # random-smooth
    s = ms.summarize_motions(configs, results, seed=0)
    assert s["trials"] == 5 and s["success_rate"] == pytest.approx(0.2)
    assert [(f["family"], f["reason"]) for f in s["failures"]] == [
        ("accelerate", "tracked_fraction 0.80 < 0.9"), ("curve", "never converged"), ("stop-and-go", "fell"),
        ("random-smooth", "error: RuntimeError: boom")]
    # over the trials that converged: line, accelerate, stop-and-go
    assert s["distance_mean_m"] == pytest.approx((0.02 + 0.06 + 0.02) / 3)
    assert s["convergence_time_median_s"] == pytest.approx(3.0)
    assert s["reacquisitions"] == 2 and s["falls"] == 1 and s["safe_stops"] == 0 and s["errors"] == 1
    # the episode whose target went 4 m away is not a search that could have found it
    assert s["search_time_median_s"] == pytest.approx(1.5) and s["search_episodes_near"] == 2
    assert s["success_ci95"][0] < 0.2 < s["success_ci95"][1]
    assert s["per_family"]["line"]["success_rate"] == 1.0 and s["per_family"]["accelerate"]["success_rate"] == 0.0
    assert s["per_family"]["stop-and-go"]["convergence_time_mean_s"] == pytest.approx(7.0)
    assert set(s["per_family"]) == set(mf.FAMILIES[:5])


def test_never_acquired_or_a_safe_stop_fails():
    from quadtrack.experiments.measure.trial_judge import judge_trial

    assert judge_trial(metrics(acquisitions=0, convergence_time_s=None), "follow").reason == "never acquired"
    stop = judge_trial(metrics(safe_stop={"cause": "non-finite state"}), "follow")
    assert stop.outcome == "safe_stop" and stop.reason == "safe stop (non-finite state)"
    assert judge_trial(metrics(), "follow").success


def test_grasp_summary_known_answers():
    configs = ms.trial_configs("grasp-motions", 3, seed=0, duration=2.0)
    results = [({"fell": False, "acquisitions": 1, "grasp_closed_at_s": 5.0, "grasp_success": True,
                 "grasp_error_m": 0.01}, None),
               ({"fell": False, "acquisitions": 1, "grasp_closed_at_s": 6.0, "grasp_success": False,
                 "grasp_error_m": 0.05}, None),
               ({"fell": False, "acquisitions": 1, "grasp_closed_at_s": None, "grasp_success": False,
                 "grasp_error_m": None}, None)]
    s = ms.summarize_grasps(configs, results, seed=0)
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert s["grasp_error_mean_m"] == pytest.approx(0.01)
    assert s["grasp_error_mean_closed_m"] == pytest.approx(0.03)
    assert [f["reason"] for f in s["failures"]] == ["object not held", "gripper never closed"]
    w = np.array(configs[0].target["waypoints"])
    assert s["rows"][0]["start_height_m"] == pytest.approx(w[0, 3])
    assert 0.8 <= s["rows"][0]["start_range_m"] <= 3.0


@pytest.mark.parametrize("argv, match", [
    (["sweep", "motions", "--trials", "0"], "--trials"),
    (["sweep", "motions", "--seed", "-1"], "--seed"),
    (["sweep", "motions", "--duration", "-2"], "--duration"),
    (["sweep", "motions", "--duration", "nan"], "--duration"),
    (["sweep", "motions", "--duration", "5", "--settle", "6"], "--settle 6.0 must be below the trial duration"),
    (["sweep", "grasp-motions", "--world", "kinematic"], "grasp-motions needs --world dynamic"),
])
def test_bad_input_is_one_line_and_exit_2(argv, match, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.system
def test_tiny_motion_sweep_end_to_end_replays_from_its_files(tmp_path, capsys):
    """Two 8 s trials (line, accelerate) in full dynamics with ground-truth features."""
    out = tmp_path / "sweep"
    assert main(["sweep", "motions", "--trials", "2", "--workers", "1", "--seed", "3", "--duration", "8",
                 "--features", "ground-truth", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 2 and set(summary["per_family"]) == {"line", "accelerate"}
    for key in ("success_rate", "distance_mean_m", "velocity_error_mean_mps", "convergence_time_median_s",
                "reacquisitions", "failures", "averages"):
        assert key in summary
    assert (out / "summary_line.png").stat().st_size > 0 and (out / "summary_accelerate.png").stat().st_size > 0
    assert len(summary["failures"]) == 2 - round(summary["success_rate"] * 2)
    trial = out / "trial_0003"
    first = json.loads((trial / "metrics.json").read_text())
    assert first["target_acquired_at_s"] is not None and first["state_fractions"]
    assert summary["rows"][0]["tracked_fraction"] == first["tracked_fraction"]
    # the trial's config.json replays the drawn motion and the run exactly
    config = load_config(trial / "config.json")
    assert config.target == mf.draw_motion("line", mf.trial_rng(3, 0), 8.0).spec
    assert main(["run", "--config", str(trial / "config.json"), "--out", str(tmp_path / "again"), "--no-plots"]) == 0
    again = json.loads((tmp_path / "again" / "metrics.json").read_text())
    for key in ("ee_target_distance_mean_m", "convergence_time_s", "tracked_fraction", "lost_events",
                "distance_mean_after_convergence_m"):
        assert again[key] == first[key]
    assert "motions: 2 trials" in capsys.readouterr().out
