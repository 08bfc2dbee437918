"""A sweep loses nothing and never fails silently: a resume validates every finished trial and reruns
damaged ones, a disk error stops the sweep at once without temporary files, a folder in use is
refused, and a Ray address that does not answer is one line before any trial folder exists.
Kinematic-world trials: a fraction of a second each."""

import builtins
import errno
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from quadtrack.cli import main
from quadtrack.experiments.campaigns.sweep_trials import comparable
from quadtrack.output_lock import OutputLock

SEEDS = (7, 8, 9)


def _argv(out, *extra):
    return ["sweep", "static", "--world", "kinematic", "--trials", "3", "--workers", "1", "--seed", "7",
            "--duration", "2", "--out", str(out), *extra]


def _metrics(out, seed):
    return out / f"trial_{seed:04d}" / "metrics.json"


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished three-trial sweep and its summary."""
    out = tmp_path_factory.mktemp("sweep") / "kin"
    assert main(_argv(out)) == 0
    return out, json.loads((out / "summary.json").read_text())


def _copy(finished, tmp_path):
    import shutil

    out = tmp_path / "kin"
    shutil.copytree(finished[0], out)
    return out


@pytest.mark.system  # a local sweep spawns its workers
def test_a_resume_reruns_damaged_trials_and_names_them(finished, tmp_path, capsys):
    out = _copy(finished, tmp_path)
    good = _metrics(out, 9).stat().st_mtime_ns
    text = _metrics(out, 7).read_text()
    _metrics(out, 7).write_text(text[: len(text) // 2])  # a truncated metrics.json
    log = out / "trial_0008" / "log.npz"
    log.write_bytes(log.read_bytes()[:-100])  # a truncated log.npz
    capsys.readouterr()
    assert main(_argv(out)) == 0
    err = capsys.readouterr().err
    assert f"{out / 'trial_0007'}: metrics.json unreadable (JSONDecodeError); running it again" in err
    assert f"{out / 'trial_0008'}: log.npz unreadable (BadZipFile); running it again" in err
    assert "Traceback" not in err and "trial_0009" not in err
    assert _metrics(out, 9).stat().st_mtime_ns == good  # the whole trial is kept
    summary = json.loads((out / "summary.json").read_text())
    assert comparable(summary) == comparable(finished[1])


@pytest.mark.system  # a local sweep spawns its workers
def test_another_run_s_metrics_are_not_taken_for_the_trial_s(finished, tmp_path, capsys):
    """A metrics.json of the same seed but another configuration (what two sweeps writing one folder
    left) beside this trial's config.json: rerun, whatever it says."""
    out = _copy(finished, tmp_path)
    other = tmp_path / "other"
    assert main(_argv(other)[:-2] + ["--duration", "3", "--out", str(other)]) == 0
    _metrics(out, 8).write_bytes(_metrics(other, 8).read_bytes())
    capsys.readouterr()
    assert main(_argv(out)) == 0
    assert "trial_0008: metrics.json is another run's; running it again" in capsys.readouterr().err
    assert json.loads(_metrics(out, 8).read_text())["duration_s"] == 2.0


@pytest.mark.system  # a local sweep spawns its workers
def test_a_disk_error_stops_the_sweep_at_once_and_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "kin"
    real_open = builtins.open

    def full_disk(file, mode="r", *args, **kwargs):
        if "w" in str(mode) and str(file).endswith(".tmp") and ".log.csv." in str(file):
            real_open(file, mode, *args, **kwargs).close()  # the file is created, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device", str(file))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", full_disk)
    assert main(_argv(out)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"quadtrack: error: No space left on device (the sweep stopped: 0 of 3 trials done, kept in "
                       f"{out}; the same command resumes): {out / 'trial_0007' / 'log.csv'}")
    assert not list(out.rglob("*.tmp")) and not list(out.rglob("metrics.json"))
    # the queued trials never ran: only the first trial's folder holds more than its config
    assert sorted(p.name for p in (out / "trial_0008").iterdir()) == ["config.json"]
    monkeypatch.setattr(builtins, "open", real_open)
    assert main(_argv(out)) == 0  # room again: the same command finishes the sweep
    assert all(_metrics(out, s).is_file() for s in SEEDS)


def test_a_sweep_into_a_folder_in_use_is_refused(tmp_path, capsys):
    out = tmp_path / "kin"
    out.mkdir()
    with OutputLock(out):
        assert main(_argv(out)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quadtrack: error: --out {out} is in use by process ") and "\n" not in err
    assert list(out.iterdir()) == []


def test_prepare_keeps_only_a_whole_result_of_this_very_trial(tmp_path):
    """``prepare`` (what a resume runs on each trial folder), on a trial run in this process: a
    whole result is kept; a truncated metrics.json or log.npz, a bit flip in the log, another
    configuration's metrics are each named and the folder is emptied for a rerun."""
    import dataclasses

    from quadtrack.experiments.campaigns.sweep_trials import Trial, commit, prepare, run_trial
    from quadtrack.experiments.run.config import resolve

    trial = Trial(resolve([{"world": "kinematic", "duration": 2.0, "seed": 7}], "static"))
    files = run_trial(trial)
    other = run_trial(Trial(dataclasses.replace(trial.config, duration=3.0)))

    def fresh():
        assert prepare(trial, tmp_path) == (False, None)  # no result yet
        commit(trial, tmp_path, files)
        assert prepare(trial, tmp_path) == (True, None)
        return tmp_path / trial.name

    log = np.load(io.BytesIO(files["log.npz"]))
    flipped = bytearray(files["log.npz"])
    flipped[len(flipped) // 2] ^= 0xFF
    damages = [("metrics.json", files["metrics.json"][:40], "metrics.json unreadable (JSONDecodeError)"),
               ("log.npz", files["log.npz"][:-100], "log.npz unreadable (BadZipFile)"),
               ("log.npz", bytes(flipped), "log.npz unreadable ("),
               ("metrics.json", other["metrics.json"], "metrics.json is another run's")]
    for name, data, says in damages:
        folder = fresh()
        (folder / name).write_bytes(data)
        done, damaged = prepare(trial, tmp_path)
        assert not done and damaged.startswith(says), (name, damaged)
        assert sorted(p.name for p in folder.iterdir()) == ["config.json"]
    assert len(log.files) > 10


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, says", [
    ("127.0.0.1:FREE", "nothing listening at 127.0.0.1:"),  # a port free now (not in the id: xdist)
    ("no-such-host.invalid:6379", "unknown host 'no-such-host.invalid'"),
    ("10.0.0.1", "allowed: HOST:PORT, ray://HOST:PORT or auto"),
])
def test_a_ray_address_that_does_not_answer_is_one_line_before_any_trial_folder(tmp_path, capsys, address, says):
    address = address.replace("FREE", str(_free_port()))
    out = tmp_path / "kin"
    assert main(_argv(out, "--backend", "ray", "--address", address)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quadtrack: error: --address {address}") and says in err and "\n" not in err
    assert not out.exists()  # no trial folder, nor the sweep's


def test_a_ray_address_that_never_answers_times_out_as_configured(tmp_path, capsys, monkeypatch):
    """A host that drops packets (injected: the machine's network cannot be relied on for one)."""
    seen = {}

    def silent(address, timeout):
        seen["timeout"] = timeout
        raise TimeoutError

    monkeypatch.setattr(socket, "create_connection", silent)
    assert main(_argv(tmp_path / "kin", "--backend", "ray", "--address", "192.0.2.1:6379",
                      "--connect-timeout", "2.5")) == 2
    assert seen["timeout"] == 2.5
    assert "no answer from 192.0.2.1:6379 within 2.5 s (--connect-timeout)" in capsys.readouterr().err


@pytest.mark.system
@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143)])
def test_a_signalled_ray_sweep_ends_like_a_local_one_and_leaves_no_token_behind(tmp_path, signum, status):
    """A private Ray instance: SIGTERM (or Ctrl-C) ends the sweep with 128 + signum and one line, the
    finished trial is kept, and no ``~/.ray/auth_token`` appears in the (temporary) home."""
    home, out = tmp_path / "home", tmp_path / "kin"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")} | {"HOME": str(home)}
    argv = [sys.executable, "-m", "quadtrack.cli", "sweep", "line-0.3", "--world", "kinematic", "--trials", "2",
            "--workers", "1", "--seed", "5", "--duration", "40", "--out", str(out), "--backend", "ray"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 300
    while not _metrics(out, 5).is_file():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the first trial never finished"
        time.sleep(0.05)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == status, stderr
    assert f"quadtrack: interrupted ({signal.Signals(signum).name}: 1 of 2 trials done" in stderr
    assert "Traceback" not in stderr
    assert not (home / ".ray").exists()
    assert _metrics(out, 5).is_file() and not _metrics(out, 6).exists()


@pytest.mark.system
def test_a_resume_after_kill_9_gives_the_summary_of_an_uninterrupted_sweep(finished, tmp_path):
    """SIGKILL to the sweep (no handler runs: workers die with it, the lock is released by the
    kernel, a commit may be cut anywhere): the same command finishes it, with the same summary."""
    out = tmp_path / "kin"
    argv = [sys.executable, "-m", "quadtrack.cli", *_argv(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not _metrics(out, 7).is_file():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the first trial never finished"
        time.sleep(0.01)
    proc.kill()
    proc.communicate(timeout=60)
    assert not (out / "summary.json").exists()
    again = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "3 trials (1 already done)" in again.stdout or "3 trials (2 already done)" in again.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert comparable(summary) == comparable(finished[1])
    for seed in SEEDS:
        assert comparable(json.loads(_metrics(out, seed).read_text())) == \
            comparable(json.loads(_metrics(finished[0], seed).read_text()))
    assert not list(out.rglob("*.tmp")) and not list(tmp_path.glob(".*.lock"))


def test_a_cluster_that_wants_a_token_is_one_line_before_any_trial_folder(tmp_path, capsys, monkeypatch):
    """Something listens at the address and Ray's handshake asks for a token this machine lacks
    (injected: no cluster with token authentication runs here)."""
    ray = pytest.importorskip("ray")

    def wants_token(*args, **kwargs):
        raise ray.exceptions.AuthenticationError("Token authentication is enabled on this client, but it has no token")

    monkeypatch.setattr(ray, "init", wants_token)
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        out = tmp_path / "kin"
        assert main(_argv(out, "--backend", "ray", "--address", address)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quadtrack: error: --address {address}: the cluster wants a token") and "\n" not in err
    assert "~/.ray/auth_token" in err and not out.exists()
