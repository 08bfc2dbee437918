"""Where a sweep's trials run: local processes, or Ray (a local instance or an existing cluster).

Both backends call the same ``sweep_trials.run_trial`` on each trial and hand its files to
``on_result`` in the driving process as they come, so the per-trial files — and the summary built
from them — do not depend on the backend.  Both re-run a trial whose worker died or hit a
transient error (``sweep_trials.TRANSIENT``) up to ``sweep_trials.MAX_RETRIES`` times; after
that the trial is recorded as failed ("worker lost").

The Ray backend (a private loopback instance, or a cluster at ``--address``) is
:mod:`quadtrack.experiments.campaigns.sweep_ray`.

*Interruption* (both backends).  SIGINT (Ctrl-C) or SIGTERM to the sweep's process ends it: its
workers are terminated (each removes its scratch directory first), finished trials stay committed,
and ``sweep_signals.SweepInterrupted`` is raised, which the command line turns into exit status 130
(SIGINT) or 143 (SIGTERM); the same command again resumes.  Workers ignore SIGINT (a terminal's
Ctrl-C reaches the whole process group; the parent decides) and, on Linux, get SIGTERM when the
parent dies, even by SIGKILL, so none is left running.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
from collections.abc import Callable, Sequence

from quadtrack.experiments.campaigns.sweep_ray import CONNECT_TIMEOUT_S, connect, run_ray, shutdown
from quadtrack.experiments.campaigns.sweep_signals import SweepInterrupted, signals_raise
from quadtrack.experiments.campaigns.sweep_trials import (
    MAX_RETRIES,
    TRANSIENT,
    Trial,
    commit,
    error_files,
    prepare,
    run_trial,
)

BACKENDS = ("local", "ray")
#: a worker's errors that retrying on the same machine cannot help (its disk is full or read-only)
DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EROFS)

#: how long (s) terminated workers get to remove their scratch directories before SIGKILL
TERMINATE_GRACE_S = 5.0

OnResult = Callable[[Trial, dict[str, bytes]], None]


def run_trials(trials: Sequence[Trial], out, workers: int, backend: str, address: str | None, desc: str,
               connect_timeout: float = CONNECT_TIMEOUT_S) -> int:
    """Run the trials of ``out`` that have no whole result yet on ``backend`` (``local`` or ``ray``),
    with a progress bar; each result is committed into its trial folder as it arrives (resume: a
    rerun skips the finished ones and reruns damaged ones, each named on stderr).  Returns how many
    were already done.

    Before any trial folder is touched: the renderer is checked (on this machine, unless the trials
    run on a cluster) and the Ray backend is up.  A disk error while committing a result stops
    the sweep at once (the running trials are ended) and is raised as an ``OSError`` that says how
    far the sweep got."""
    from tqdm import tqdm

    from quadtrack.experiments.run.run_scenario import check_renderer, rendering_needs

    rendering = [t.config for t in trials if rendering_needs(t.config) is not None]
    if address is None and rendering:
        check_renderer(rendering[0])
    ray = connect(workers, address, connect_timeout) if backend == "ray" else None
    try:
        todo = []
        for t in trials:
            done, damaged = prepare(t, out)
            if damaged is not None:
                print(f"quadtrack: {out / t.name}: {damaged}; running it again", file=sys.stderr)
            if not done:
                todo.append(t)
        with tqdm(total=len(trials), initial=len(trials) - len(todo), desc=desc) as bar:
            def on_result(trial: Trial, files: dict[str, bytes]) -> None:
                commit(trial, out, files)
                bar.update()

            try:
                if todo and ray is not None:
                    run_ray(todo, ray, on_result)
                elif todo:
                    run_local(todo, workers, on_result)
            except SweepInterrupted as exc:
                raise SweepInterrupted(exc.signum, f": {bar.n} of {len(trials)} trials done, kept in {out}; the "
                                       "same command resumes") from None
            except OSError as exc:
                raise OSError(exc.errno, f"{exc.strerror or exc} (the sweep stopped: {bar.n} of {len(trials)} "
                              f"trials done, kept in {out}; the same command resumes)", exc.filename) from None
    finally:
        if ray is not None:
            shutdown(ray)
    return len(trials) - len(todo)


def run_local(trials: Sequence[Trial], workers: int, on_result: OnResult) -> None:
    """Run ``trials`` in ``workers`` spawned processes.  A worker that dies breaks the pool: the
    trials it left unfinished go to a fresh pool (at most ``MAX_RETRIES`` times).  SIGINT or
    SIGTERM terminates the pool and raises :class:`SweepInterrupted` (module docstring)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing import get_context

    pending = list(trials)
    attempts = {t.name: 0 for t in trials}
    with signals_raise():
        while pending:
            retry: list[Trial] = []
            pool = ProcessPoolExecutor(min(workers, len(pending)), mp_context=get_context("spawn"),
                                       initializer=_worker_init, initargs=(os.getpid(),))
            try:
                futures = {pool.submit(_worker_run, t): t for t in pending}
                for future in as_completed(futures):
                    trial = futures[future]
                    try:
                        files = future.result()
                    except (BrokenProcessPool, *TRANSIENT) as exc:
                        if isinstance(exc, OSError) and exc.errno in DISK_FULL:
                            raise  # this machine's disk: every retry here would fail the same way
                        attempts[trial.name] += 1
                        if attempts[trial.name] <= MAX_RETRIES:
                            retry.append(trial)
                            continue
                        files = error_files(trial.config.seed, f"worker lost: {type(exc).__name__}: {exc}")
                    on_result(trial, files)
            except BaseException:  # SIGINT / SIGTERM, or a disk error committing a result: stop now
                _terminate(pool)
                raise
            pool.shutdown()
            pending = retry


def _terminate(pool) -> None:
    """End ``pool`` now: drop its queued trials, SIGTERM its workers, SIGKILL those still there after
    ``TERMINATE_GRACE_S``.  (``ProcessPoolExecutor`` has no public way to stop running work before
    Python 3.14's ``terminate_workers``; the pool's workers are this process's only
    ``multiprocessing`` children.)"""
    from multiprocessing import active_children

    processes = active_children()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.terminate()
    for proc in processes:
        proc.join(TERMINATE_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
    pool.shutdown(wait=True)


#: in a worker: whether a trial is running (SIGTERM then unwinds it, so that its scratch
#: directory is removed, instead of exiting at once)
_in_trial = False


class _Terminated(BaseException):
    """SIGTERM inside a worker's trial (a BaseException: the trial's own error handling lets it by)."""


def _worker_init(parent_pid: int) -> None:
    """Set up a local worker: ignore SIGINT, unwind and exit on SIGTERM, and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass  # no prctl: the parent's own clean-up still ends the workers
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        _die(signal.SIGTERM)


def _worker_sigterm(signum, frame) -> None:
    if _in_trial:
        raise _Terminated
    _die(signum)


def _die(signum: int) -> None:
    """End this worker by ``signum``'s default action (no Python clean-up, no traceback)."""
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _worker_run(trial: Trial) -> dict[str, bytes]:
    """``run_trial`` in a local worker; SIGTERM during it removes the scratch directory, then exits."""
    global _in_trial
    _in_trial = True
    try:
        return run_trial(trial)
    except _Terminated:
        _die(signal.SIGTERM)
        raise  # not reached: the signal's default action ends the process
    finally:
        _in_trial = False


