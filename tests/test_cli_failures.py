"""The failures a new user meets are one line and exit status 2 (or, for a run cut short, the
previous complete run kept): a renderer that cannot render, damaged logs, export targets that cannot
be written, an empty fault selection, an output folder in use, Ctrl-C during an ``--overwrite``.
Read-only folders and full disks are injected (``OSError``): the tests run as root."""

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quadtrack import mujoco_runtime
from quadtrack.cli import main
from quadtrack.experiments.run.config import resolve, save_config
from quadtrack.output_lock import lock_path


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_a_renderer_that_cannot_render_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    """The in-process render fails (as GLX does without a display): exit 2, one line naming the
    setting and the backends that work here, and no output folder."""
    mujoco = mujoco_runtime.import_mujoco()

    class NoContext:
        def __init__(self, *args, **kwargs):
            raise mujoco.FatalError("an OpenGL platform library has not been loaded into this process")

    monkeypatch.setattr(mujoco, "Renderer", NoContext)
    monkeypatch.setattr(mujoco_runtime, "_checked", {})
    monkeypatch.setattr(mujoco_runtime, "backend_works", lambda backend: backend == "egl")
    monkeypatch.setenv("MUJOCO_GL", "glx")
    out = tmp_path / "run"
    assert main(["run", "line-0.3", "--duration", "1", "--out", str(out)]) == 2
    assert _one_line(capsys) == (
        "quadtrack: error: MUJOCO_GL=glx cannot render here (FatalError: an OpenGL platform library has not been "
        "loaded into this process), needed by image features; allowed: MUJOCO_GL=egl (works here)")
    assert not out.exists()
    monkeypatch.setattr(mujoco_runtime, "backend_works", lambda backend: False)
    assert main(["sweep", "line-0.3", "--trials", "2", "--duration", "1", "--out", str(out)]) == 2
    assert "no renderer works here (tried egl, osmesa, glfw)" in _one_line(capsys)
    assert not out.exists() or not list(out.iterdir())  # no trial folder


@pytest.mark.system
@pytest.mark.parametrize("gl, says", [("bogus", "MUJOCO_GL='bogus' is not a renderer MuJoCo knows"),
                                      ("glx", "MUJOCO_GL=glx cannot render here"),
                                      ("osmesa", "MUJOCO_GL=osmesa cannot render here")])
def test_a_broken_mujoco_gl_is_a_setup_error_in_a_real_process(tmp_path, gl, says):
    if gl == "osmesa" and mujoco_runtime.backend_works("osmesa"):
        pytest.skip("OSMesa is installed here")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "PYOPENGL_PLATFORM")} | {"MUJOCO_GL": gl}
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "quadtrack.cli", "run", "line-0.3", "--duration", "1", "--out",
                           str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2, done.stderr
    err = done.stderr.strip()
    assert "\n" not in err and says in err, err
    works = [b for b in mujoco_runtime.BACKENDS if b != gl and mujoco_runtime.backend_works(b)]
    assert all(f"MUJOCO_GL={b}" in err for b in works)
    assert not out.exists()


def _dynamic_run_dir(tmp_path) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    save_config(resolve([{"duration": 1.0}], "line-0.3"), run / "config.json")
    return run


def test_export_of_a_damaged_log_is_one_line(tmp_path, capsys):
    run = _dynamic_run_dir(tmp_path)
    np.savez_compressed(run / "log.npz", t=np.arange(1000.0))
    (run / "log.npz").write_bytes((run / "log.npz").read_bytes()[:-40])  # cut short
    assert main(["export", str(run), "--to", "rrd"]) == 2
    assert _one_line(capsys) == (f"quadtrack: error: log {run / 'log.npz'} is damaged or not a .npz file (BadZipFile: "
                                 "File is not a zip file); allowed: a whole .npz written by quadtrack")
    assert sorted(p.name for p in run.iterdir()) == ["config.json", "log.npz"]


def _refuse_probes(monkeypatch):
    """Make every folder creation that probes for write access fail as on a read-only folder."""
    real_mkdir = Path.mkdir

    def read_only(self, *args, **kwargs):
        if self.name.endswith(".probe"):
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", read_only)


def test_export_into_a_read_only_run_folder_is_one_line(tmp_path, capsys, monkeypatch):
    run = _dynamic_run_dir(tmp_path)
    np.savez_compressed(run / "log.npz", t=np.zeros(3), qpos=np.zeros((3, 2)), qvel=np.zeros((3, 2)),
                        mocap_pos=np.zeros((3, 3)))
    _refuse_probes(monkeypatch)
    assert main(["export", str(run), "--to", "mcap"]) == 2
    assert _one_line(capsys) == (f"quadtrack: error: RUN_DIR {run}: cannot create a folder there (Permission denied); "
                                 "allowed: a writable location")


def test_robot_export_onto_a_file_or_a_read_only_folder_is_one_line(tmp_path, capsys, monkeypatch):
    afile = tmp_path / "robot.xml"
    afile.write_text("mine")
    assert main(["robot", "export", "--out", str(afile)]) == 2
    assert _one_line(capsys) == (f"quadtrack: error: --out {afile} exists and is not a folder; allowed: a folder")
    assert afile.read_text() == "mine"
    _refuse_probes(monkeypatch)
    folder = tmp_path / "robots"
    folder.mkdir()
    assert main(["robot", "export", "--out", str(folder)]) == 2
    assert "cannot create a folder there (Permission denied)" in _one_line(capsys)
    assert list(folder.iterdir()) == []


def test_robot_export_that_hits_a_full_disk_leaves_no_half_file(tmp_path, capsys, monkeypatch):
    real_write = Path.write_text

    def full(self, *args, **kwargs):
        if self.name.endswith(".yaml.tmp") or ".yaml." in self.name:
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "robots"
    assert main(["robot", "export", "--out", str(out)]) == 2
    assert "cannot write aliengo-kinova.yaml (No space left on device)" in _one_line(capsys)
    assert [p.name for p in out.iterdir()] == ["aliengo-kinova.xml"]  # whole, and no temporary file


@pytest.mark.parametrize("only", [",", " , ,"])
def test_faults_with_an_empty_selection_is_refused(tmp_path, capsys, only):
    out = tmp_path / "faults"
    assert main(["faults", "--only", only, "--out", str(out)]) == 2
    assert "names no fault class" in _one_line(capsys)
    assert not (out / "faults.json").exists()


def _kinematic_run(out: Path, *extra: str) -> subprocess.Popen:
    """A long kinematic run (a few seconds of wall time per 100 s simulated)."""
    return subprocess.Popen([sys.executable, "-m", "quadtrack.cli", "run", "line-0.3", "--world", "kinematic",
                             "--duration", "3000", "--no-plots", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_lock(proc: subprocess.Popen, out: Path) -> None:
    deadline = time.monotonic() + 120
    while not lock_path(out).exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    time.sleep(1.0)  # into the simulation


@pytest.mark.system
def test_ctrl_c_during_overwrite_keeps_the_complete_run(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "line-0.3", "--world", "kinematic", "--duration", "3", "--no-plots", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = _kinematic_run(out, "--overwrite")
    _wait_for_lock(proc, out)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().endswith(f"{out} still holds the previous run (an interrupted run never replaces one)")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.system
def test_a_second_run_into_a_folder_in_use_is_refused_and_the_first_one_keeps_it(tmp_path):
    out = tmp_path / "run"
    first = _kinematic_run(out)
    _wait_for_lock(first, out)
    second = subprocess.run([sys.executable, "-m", "quadtrack.cli", "run", "static", "--world", "kinematic",
                             "--duration", "2", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert second.returncode == 2
    assert second.stderr.strip().startswith(f"quadtrack: error: --out {out} is in use by process {first.pid} "
                                            "(quadtrack run line-0.3")
    first.send_signal(signal.SIGINT)  # (a partial run into a new folder is kept, and says so)
    _, stderr = first.communicate(timeout=120)
    assert first.returncode == 130 and f"the log and metrics so far are in {out}" in stderr
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "line-0.3"


class _FullDisk:
    """A file object whose disk fills up after ``room`` bytes."""

    def __init__(self, f, room: int):
        self._f, self._room = f, room

    def write(self, data):
        self._room -= len(data)
        if self._room < 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._f.write(data)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


@pytest.mark.parametrize("fmt", ["rrd", "mcap"])
def test_a_full_disk_while_recording_stops_the_run_with_one_line(tmp_path, capsys, monkeypatch, fmt):
    """MCAP is written through Python's files: its file fills up.  rerun writes from its own thread
    and only stops: its sink fails (as rerun reports it, at a flush) and a write beside it finds the
    disk full."""
    import builtins

    real_open = builtins.open
    full = (f"recording.{fmt}",) if fmt == "mcap" else (".probe",)

    def opener(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        return _FullDisk(f, 200_000 if fmt == "mcap" else 0) if str(file).endswith(full) else f

    monkeypatch.setattr(builtins, "open", opener)
    if fmt == "rrd":
        rr = pytest.importorskip("rerun")
        flushes = {"n": 0}

        def flush(self, *args, **kwargs):
            flushes["n"] += 1
            if flushes["n"] >= 2:
                raise RuntimeError("File-writer thread shut down prematurely")

        monkeypatch.setattr(rr.RecordingStream, "flush", flush)
    out = tmp_path / "run"
    assert main(["run", "line-0.3", "--features", "ground-truth", "--duration", "3", "--no-plots", "--record", fmt,
                 "--out", str(out)]) == 1
    assert _one_line(capsys) == (f"quadtrack: error: No space left on device (the run was not saved; --out {out} not "
                                 f"created): {out / f'recording.{fmt}'}")
    assert list(tmp_path.iterdir()) == []
