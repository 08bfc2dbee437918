"""`quadtrack run` writes a re-runnable config, a log, plots and metrics; bad input exits with 2."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from quadtrack.cli import main

REQUIRED_METRICS = {"scenario", "world", "observer", "seed", "duration_s", "settle_s", "wall_time_s",
                    "real_time_factor", "ee_target_distance_mean_m", "ee_target_distance_final_m",
                    "velocity_error_mean_mps", "velocity_error_final_mps", "target_in_view_fraction",
                    "target_lost"}


def test_run_writes_everything_and_reruns_from_its_config(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "static", "--world", "kinematic", "--duration", "4", "--seed", "3", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert REQUIRED_METRICS <= set(metrics)
    assert metrics["seed"] == 3 and metrics["settle_s"] == 2.0
    for name in ("config.json", "log.npz", "log.csv", "velocity.png", "distance.png", "visual_error.png",
                 "centroids.png", "trajectory_xy.png", "commands.png"):
        assert (out / name).stat().st_size > 0, name
    again = tmp_path / "again"
    assert main(["run", "--config", str(out / "config.json"), "--out", str(again), "--no-plots"]) == 0
    a, b = np.load(out / "log.npz"), np.load(again / "log.npz")
    np.testing.assert_array_equal(a["ee"], b["ee"])
    assert "static" in capsys.readouterr().out


def test_target_file_and_baseline(tmp_path):
    target = tmp_path / "t.yaml"
    target.write_text("start: [1.3, 0, 0.57]\nsegments:\n  - {duration: 100, velocity: [0.2, 0, 0]}\n")
    out = tmp_path / "custom"
    assert main(["run", "--target", str(target), "--world", "kinematic", "--duration", "6", "--out", str(out),
                 "--compare-baseline"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "custom" and "baseline_woSTO" in metrics
    config = json.loads((out / "config.json").read_text())
    assert config["target"]["segments"][0]["velocity"] == [0.2, 0.0, 0.0]


@pytest.mark.parametrize("argv, match", [
    (["run", "zigzag"], "unknown scenario"),
    (["run"], "SCENARIO"),
    (["run", "static", "--duration", "-1"], "duration"),
])
def test_bad_input_exits_with_a_clear_message(argv, match, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    assert match in capsys.readouterr().err


def test_dynamic_run_writes_a_video_and_dynamic_metrics(tmp_path):
    out = tmp_path / "dyn"
    assert main(["run", "line-0.3", "--duration", "2", "--video", "--no-plots", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["world"] == "dynamic" and metrics["features"] == "image"
    for key in ("fell", "mpc_solve_ms_median", "mpc_solve_ms_p99", "features_lost_fraction", "grasp_success"):
        assert key in metrics
    assert metrics["fell"] is False
    assert (out / "video.mp4").stat().st_size > 10_000


def test_malformed_target_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0]\nsegments: []\n")
    assert main(["run", "--target", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "start" in capsys.readouterr().err


@pytest.mark.system
def test_console_script_lists_scenarios():
    exe = shutil.which("quadtrack") or f"{sys.executable} -m quadtrack.cli"
    result = subprocess.run([*exe.split(), "scenarios"], capture_output=True, text=True, check=True)
    assert "line-0.3" in result.stdout and "s-curve" in result.stdout


def test_a_dynamic_run_repeats_bit_for_bit_from_its_config(tmp_path):
    """``quadtrack run line-0.3 --config runs/x/config.json`` reproduces ``runs/x``: every logged
    channel and every metric but the wall-clock ones (the file holds every rate and limit)."""
    pytest.importorskip("mujoco")
    first, again = tmp_path / "x", tmp_path / "again"
    assert main(["run", "line-0.3", "--duration", "0.5", "--settle", "0", "--out", str(first), "--no-plots"]) == 0
    assert main(["run", "line-0.3", "--config", str(first / "config.json"), "--out", str(again),
                 "--no-plots"]) == 0
    assert (first / "config.json").read_text() == (again / "config.json").read_text()
    a, b = np.load(first / "log.npz"), np.load(again / "log.npz")
    assert sorted(a.files) == sorted(b.files)
    timed = {"mpc_ms"}  # the MPC's update time (ms), a wall-clock reading
    for name in sorted(set(a.files) - timed):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    wall = {"wall_time_s", "real_time_factor", "mpc_solve_ms_median", "mpc_solve_ms_p99", "kernel_warmup_s"}
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (first, again))
    assert {k: v for k, v in ma.items() if k not in wall} == {k: v for k, v in mb.items() if k not in wall}
