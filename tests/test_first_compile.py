"""A first run's kernels compiled on two cores (``jit.compile_aside``) and the empty-cache test."""

import os

import pytest

from quadtrack import jit

needs_numba = pytest.mark.skipif(not (jit.ENABLED and jit.CACHING), reason="compiled, cached kernels only")


def test_the_cache_is_empty_until_an_index_is_written(tmp_path):
    assert jit.cache_is_empty(tmp_path)
    (tmp_path / "servo").mkdir()
    (tmp_path / "servo" / "kernel.f-10.py311.nbc").write_bytes(b"")
    assert jit.cache_is_empty(tmp_path)  # machine code without its index is not loaded
    (tmp_path / "servo" / "kernel.f-10.py311.nbi").write_bytes(b"")
    assert not jit.cache_is_empty(tmp_path)
    assert not jit.cache_is_empty(None)  # no cache at all: nothing to share


def test_a_warm_cache_runs_nothing_aside(monkeypatch):
    monkeypatch.setattr(jit, "COLD_START", False)
    ran = []
    jit.compile_aside(lambda: ran.append(1))()
    assert ran == []


@needs_numba
@pytest.mark.system
@pytest.mark.skipif(not hasattr(os, "fork") or jit.usable_cpus() < 2, reason="fork and two CPUs")
def test_a_cold_cache_runs_the_calls_in_another_process_and_waits_for_it(tmp_path, monkeypatch):
    monkeypatch.setattr(jit, "COLD_START", True)
    mark = tmp_path / "pid"
    wait = jit.compile_aside(lambda: mark.write_text(str(os.getpid())))
    wait()
    assert int(mark.read_text()) != os.getpid()
