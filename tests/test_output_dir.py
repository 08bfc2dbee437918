"""Output folders appear only when complete; a failure leaves nothing, not even the parents it created."""

import os
from pathlib import Path

import pytest

from quadtrack.errors import ConfigError
from quadtrack.output_dir import AtomicOutputDir
from quadtrack.output_lock import OutputLock, lock_path


def test_the_folder_appears_only_when_complete(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with AtomicOutputDir(out) as tmp:
        (tmp / "metrics.json").write_text("{}")
        assert not out.exists() and tmp.parent == out.parent
    assert (out / "metrics.json").read_text() == "{}"
    assert [p.name for p in out.parent.iterdir()] == ["run"]


def test_a_failure_leaves_nothing_behind(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with pytest.raises(KeyboardInterrupt):
        with AtomicOutputDir(out) as tmp:
            (tmp / "config.json").write_text("{}")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_overwrite_replaces_only_when_complete(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "old").write_text("old")
    with pytest.raises(ConfigError, match="--overwrite"):
        AtomicOutputDir(out).__enter__()
    with pytest.raises(RuntimeError):
        with AtomicOutputDir(out, overwrite=True) as tmp:
            (tmp / "new").write_text("new")
            raise RuntimeError("crash")
    assert [p.name for p in out.iterdir()] == ["old"]  # a failed run keeps the old one
    with AtomicOutputDir(out, overwrite=True) as tmp:
        (tmp / "new").write_text("new")
    assert [p.name for p in out.iterdir()] == ["new"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_an_empty_folder_is_used(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    with AtomicOutputDir(out) as tmp:
        (tmp / "x").write_text("x")
    assert (out / "x").exists()


def test_unusable_locations_are_refused(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("file")
    refused = ((afile, "not a folder"), (afile / "run", "not a folder"), (Path("/proc/x/run"), "cannot create"))
    for out, match in refused:
        with pytest.raises(ConfigError, match=match):
            AtomicOutputDir(out).__enter__()
    assert afile.read_text() == "file" and [p.name for p in tmp_path.iterdir()] == ["afile"]


def test_an_interrupted_run_never_replaces_a_complete_one(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("complete")
    output = AtomicOutputDir(out, overwrite=True)
    with output as tmp:
        (tmp / "metrics.json").write_text("interrupted")
        output.complete = False
    assert output.kept_old and (out / "metrics.json").read_text() == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # the partial folder and the lock are gone
    fresh = AtomicOutputDir(tmp_path / "new")
    with fresh as tmp:  # with nothing to keep, the partial run is the output
        (tmp / "metrics.json").write_text("interrupted")
        fresh.complete = False
    assert not fresh.kept_old and (tmp_path / "new" / "metrics.json").read_text() == "interrupted"


def test_a_folder_in_use_is_refused_and_left_alone(tmp_path):
    out = tmp_path / "run"
    with AtomicOutputDir(out) as tmp:
        (tmp / "first").write_text("1")
        with pytest.raises(ConfigError, match=rf"--out {out} is in use by process {os.getpid()} "):
            AtomicOutputDir(out).__enter__()
        with pytest.raises(ConfigError, match="in use"):
            OutputLock(out).__enter__()
    assert [p.name for p in out.iterdir()] == ["first"]
    with OutputLock(out):  # released once the first run is done
        assert lock_path(out).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_stale_lock_file_is_taken_over(tmp_path):
    out = tmp_path / "sweep"
    lock_path(out).write_text("process 1 (quadtrack sweep, killed)\n")  # what a kill -9 leaves
    with OutputLock(out):
        assert f"process {os.getpid()}" in lock_path(out).read_text()
    assert not lock_path(out).exists()
