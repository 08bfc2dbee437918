"""Ctrl-C stops a real `quadtrack run` process (and a walk) at its next tick: exit 130, the log and the
metrics so far, ``"status": "interrupted"``, in the --out folder."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest


def _interrupt_run(tmp_path: Path, argv: list[str], after_s: float) -> tuple[subprocess.CompletedProcess, Path]:
    """Start ``quadtrack run ARGV --out OUT``, send SIGINT ``after_s`` after its config is written
    (it is, into the temporary folder, just before the simulation starts), and wait for it."""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "quadtrack.cli", "run", *argv, "--no-plots", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 240
    while not list(tmp_path.glob(".out.*.partial/config.json")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never started"
        time.sleep(0.05)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=240)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), out


def _check_interrupted(result: subprocess.CompletedProcess, out: Path, duration: float) -> dict:
    assert result.returncode == 130, result.stderr
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1, result.stderr
    assert "interrupted" in result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    assert metrics["simulated_s"] < duration
    log = np.load(out / "log.npz")
    assert len(log["t"]) > 1 and np.all(np.diff(log["t"]) > 0) and log["t"][-1] < metrics["simulated_s"]
    assert (out / "log.csv").stat().st_size > 0
    assert not list(out.parent.glob(".out.*"))  # the temporary folder became --out
    return metrics


@pytest.mark.system
def test_sigint_stops_a_kinematic_run_with_its_outputs(tmp_path):
    # 8 s: past the imports and the kernels' loading even on a loaded machine (the log must not be empty)
    result, out = _interrupt_run(tmp_path, ["line-0.3", "--world", "kinematic", "--duration", "3600"], 8.0)
    metrics = _check_interrupted(result, out, 3600.0)
    assert metrics["simulated_s"] > 0 and "ee_target_distance_mean_m" in metrics


@pytest.mark.system
def test_sigint_stops_a_dynamic_run_with_its_outputs(tmp_path):
    result, out = _interrupt_run(tmp_path, ["line-0.3", "--features", "ground-truth", "--duration", "600"], 40.0)
    metrics = _check_interrupted(result, out, 600.0)
    assert metrics["simulated_s"] > 0 and metrics["fell"] is False


def test_a_run_that_is_not_interrupted_is_complete(tmp_path):
    from quadtrack.cli import main

    assert main(["run", "static", "--world", "kinematic", "--duration", "2", "--no-plots",
                 "--out", str(tmp_path / "r")]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["simulated_s"] == pytest.approx(2.0)


@pytest.mark.system
def test_sigint_stops_a_walk_with_its_outputs(tmp_path):
    """In this process: a thread sends SIGINT once the walk has installed its handler."""
    import threading

    from quadtrack.cli import main

    def send_when_armed() -> None:
        deadline = time.monotonic() + 120
        while signal.getsignal(signal.SIGINT) is before and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(3.0)
        os.kill(os.getpid(), signal.SIGINT)

    # what the walk must restore: Python's default, or SIG_IGN when the tests were started in the
    # background of a non-interactive shell (which ignores SIGINT for its background jobs)
    before = signal.getsignal(signal.SIGINT)
    sender = threading.Thread(target=send_when_armed, daemon=True)
    sender.start()
    assert main(["walk", "--duration", "600", "--no-plot", "--out", str(tmp_path / "walk")]) == 130
    sender.join()
    metrics = json.loads((tmp_path / "walk" / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and 0 < metrics["sim_time_s"] < 600
    assert signal.getsignal(signal.SIGINT) is before  # restored
