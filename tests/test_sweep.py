"""`quadtrack sweep` on both backends: the same seeds give the same trial files, a killed worker's
trial is re-run and counted once, a rerun skips finished trials, and a local Ray instance listens on
loopback only.  The Ray sweeps run in a child process (a real local Ray instance, no mock)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from quadtrack.cli import main
from quadtrack.experiments.campaigns.sweep_trials import TIMING_CHANNELS, TIMING_FIELDS, comparable

#: two short full-dynamics trials (ground-truth features: a few seconds each)
SWEEP = ["sweep", "line-0.3", "--trials", "2", "--workers", "2", "--seed", "3", "--features", "ground-truth",
         "--duration", "3"]
SEEDS = (3, 4)
LOOPBACK = {"127.0.0.1", "::1", "::ffff:127.0.0.1"}


def _sweep_process(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "quadtrack.cli", *SWEEP, "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _watch(proc: subprocess.Popen, kill_title: str | None = None) -> tuple[str, set[str], list[int]]:
    """Wait for ``proc``; meanwhile note every listening address of its descendants and, if
    ``kill_title`` is given, SIGKILL the first descendant whose command line contains it once
    it has run a second (so mid-trial).  Returns (output, listening addresses, killed pids)."""
    listening: set[str] = set()
    killed: list[int] = []
    root = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            children = root.children(recursive=True)
        except psutil.NoSuchProcess:
            break
        for child in children:
            try:
                listening |= {f"{c.laddr.ip}:{c.laddr.port}" for c in child.net_connections("inet")
                              if c.status == psutil.CONN_LISTEN}
                title = " ".join(child.cmdline())
                if kill_title and not killed and kill_title in title \
                        and time.time() - child.create_time() > 1.0:
                    os.kill(child.pid, signal.SIGKILL)
                    killed.append(child.pid)
            except (psutil.NoSuchProcess, psutil.AccessDenied, ProcessLookupError):
                pass
        time.sleep(0.05)
    output = proc.communicate()[0]
    assert proc.returncode == 0, output
    return output, listening, killed


def _trial(out: Path, seed: int, name: str):
    return (out / f"trial_{seed:04d}" / name).read_bytes()


def _assert_same_trials(a: Path, b: Path) -> None:
    for seed in SEEDS:
        ma, mb = (json.loads(_trial(d, seed, "metrics.json")) for d in (a, b))
        assert comparable(ma) == comparable(mb), seed
        assert set(TIMING_FIELDS) <= set(ma)  # the fields left out exist: the rest is what is compared
        la, lb = (np.load(d / f"trial_{seed:04d}" / "log.npz") for d in (a, b))
        assert la.files == lb.files and set(TIMING_CHANNELS) <= set(la.files)
        for name in set(la.files) - set(TIMING_CHANNELS):
            assert la[name].tobytes() == lb[name].tobytes(), (seed, name)
        assert _trial(a, seed, "config.json") == _trial(b, seed, "config.json")
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert comparable(sa) == comparable(sb)
    assert sa["trials"] == 2 and sorted(r["seed"] for r in sa["rows"]) == list(SEEDS)
    assert not any("error" in r for r in sa["rows"])


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "local"
    assert main([*SWEEP, "--out", str(out)]) == 0
    return out


@pytest.mark.system
def test_ray_sweep_gives_the_local_trials_bit_for_bit_on_a_loopback_instance(local_sweep, tmp_path):
    out = tmp_path / "ray"
    output, listening, _ = _watch(_sweep_process(out, "--backend", "ray"))
    _assert_same_trials(local_sweep, out)
    assert listening, "no Ray process seen listening: the check saw nothing"
    assert {a.rsplit(":", 1)[0] for a in listening} <= LOOPBACK, listening
    assert not any(a.endswith(":8265") for a in listening)  # no dashboard
    assert "2 trials (0 already done)" in output


@pytest.mark.system
@pytest.mark.parametrize("backend, worker_title", [("ray", "ray::run_trial"),
                                                    ("local", "from multiprocessing.spawn import")])
def test_a_killed_worker_s_trial_is_rerun_and_counted_once(local_sweep, tmp_path, backend, worker_title):
    out = tmp_path / backend
    _, _, killed = _watch(_sweep_process(out, "--backend", backend), kill_title=worker_title)
    assert len(killed) == 1
    _assert_same_trials(local_sweep, out)
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    # rerunning the same command finds both trials finished and touches none of their files
    before = {p: p.stat().st_mtime_ns for p in out.glob("trial_*/*")}
    output, _, _ = _watch(_sweep_process(out, "--backend", backend))
    assert "2 trials (2 already done)" in output
    assert before == {p: p.stat().st_mtime_ns for p in out.glob("trial_*/*")}


@pytest.mark.system
def test_resume_reruns_only_unfinished_or_changed_trials(tmp_path):
    out = tmp_path / "kin"
    argv = ["sweep", "static", "--world", "kinematic", "--trials", "3", "--workers", "1", "--seed", "7",
            "--duration", "2", "--out", str(out)]
    assert main(argv) == 0
    first = {s: _trial(out, s, "metrics.json") for s in (7, 8, 9)}
    stamps = {s: (out / f"trial_{s:04d}" / "metrics.json").stat().st_mtime_ns for s in (7, 8, 9)}
    (out / "trial_0008" / "metrics.json").unlink()  # as if the sweep had been stopped before it finished
    assert main(argv) == 0
    assert {s: (out / f"trial_{s:04d}" / "metrics.json").stat().st_mtime_ns for s in (7, 9)} == \
        {s: stamps[s] for s in (7, 9)}
    assert comparable(json.loads(_trial(out, 8, "metrics.json"))) == comparable(json.loads(first[8]))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 3 and [r["seed"] for r in summary["rows"]] == [7, 8, 9]
    # the same folder with another duration: every trial's config differs, so every trial runs again
    assert main([*argv[:-4], "--duration", "3", "--out", str(out)]) == 0
    assert all(json.loads(_trial(out, s, "metrics.json"))["duration_s"] == 3.0 for s in (7, 8, 9))


def test_address_without_ray_backend_is_refused(tmp_path, capsys):
    assert main([*SWEEP, "--address", "10.0.0.1:6379", "--out", str(tmp_path / "x")]) == 2
    assert "--backend ray" in capsys.readouterr().err


def _gone(pids: list[int], within_s: float = 10.0) -> list[int]:
    """Those of ``pids`` still running (not a zombie) after up to ``within_s``."""
    deadline = time.monotonic() + within_s
    while True:
        alive = []
        for pid in pids:
            try:
                if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                    alive.append(pid)
            except psutil.NoSuchProcess:
                pass
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


@pytest.mark.system
@pytest.mark.parametrize("signum, group, status", [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)])
def test_a_signalled_local_sweep_ends_its_workers_and_resumes(tmp_path, signum, group, status):
    """SIGINT to the whole process group (a terminal's Ctrl-C) or SIGTERM to the sweep alone (its
    workers would be orphans): the sweep exits with 128 + signum and no traceback, no worker is left,
    the running trial leaves no scratch directory, the finished trial is kept and the rerun resumes."""
    out, scratch = tmp_path / "kin", tmp_path / "scratch"
    scratch.mkdir()
    # kinematic trials of 30 s: about 0.5 s each unloaded, long enough to be signalled half way
    argv = [sys.executable, "-m", "quadtrack.cli", "sweep", "line-0.3", "--world", "kinematic", "--trials", "2",
            "--workers", "1", "--seed", "5", "--duration", "30", "--out", str(out)]
    env = {**os.environ, "TMPDIR": str(scratch)}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while not (out / "trial_0005" / "metrics.json").is_file():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the first trial never finished"
        time.sleep(0.02)
    children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    assert children  # the worker (and multiprocessing's resource tracker)
    os.killpg(proc.pid, signum) if group else proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == status, stderr
    assert "Traceback" not in stderr and "Error" not in stderr, stderr
    assert f"interrupted ({signal.Signals(signum).name}: 1 of 2 trials done" in stderr
    assert _gone(children) == []
    assert not list(scratch.iterdir())  # the interrupted trial removed its scratch directory
    assert (out / "trial_0005" / "metrics.json").is_file() and not (out / "trial_0006" / "metrics.json").exists()
    stamp = (out / "trial_0005" / "metrics.json").stat().st_mtime_ns
    again = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "2 trials (1 already done)" in again.stdout
    assert (out / "trial_0005" / "metrics.json").stat().st_mtime_ns == stamp
    assert json.loads((out / "trial_0006" / "metrics.json").read_text())["status"] == "complete"
