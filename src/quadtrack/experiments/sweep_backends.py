"""Where a sweep's trials run: local processes, or Ray (a local instance or an existing cluster).

Both backends call the same ``sweep_trials.run_trial`` on each trial and hand its files to
``on_result`` in the driving process as they come, so the per-trial files — and the summary built
from them — do not depend on the backend.  Both re-run a trial whose worker died or hit a
transient error (``sweep_trials.TRANSIENT``) up to ``sweep_trials.MAX_RETRIES`` times; after
that the trial is recorded as failed ("worker lost").

Ray without an address starts a private instance on this machine: every Ray process listens on
loopback (127.0.0.1) only, the dashboard is off, usage statistics are off, ``num_cpus`` is the
number of workers, and it is shut down at the end.  With an address it joins that cluster as a
driver and starts no Ray node, GCS or dashboard of its own (a driver runs on a node that has
joined the cluster, or goes through Ray Client at ``ray://HOST:10001``); the cluster's nodes need
quadtrack installed at the same version.

*Interruption* (both backends).  SIGINT (Ctrl-C) or SIGTERM to the sweep's process ends it: its
workers are terminated (each removes its scratch directory first), finished trials stay committed,
and :class:`SweepInterrupted` is raised, which the command line turns into exit status 130
(SIGINT) or 143 (SIGTERM); the same command again resumes.  Workers ignore SIGINT (a terminal's
Ctrl-C reaches the whole process group; the parent decides) and, on Linux, get SIGTERM when the
parent dies, even by SIGKILL, so none is left running.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from quadtrack.errors import ConfigError, QuadtrackError
from quadtrack.experiments.sweep_trials import MAX_RETRIES, TRANSIENT, Trial, commit, error_files, prepare, run_trial

BACKENDS = ("local", "ray")
#: Ray's shared-memory object store for a local instance (bytes): a trial's result is a few hundred kB
LOCAL_OBJECT_STORE_BYTES = 200 * 1024**2

#: how long (s) an ``--address`` may take to accept a connection (``--connect-timeout``)
CONNECT_TIMEOUT_S = 10.0
#: how often (s) a Ray sweep wakes to handle SIGINT / SIGTERM while it waits for results
RAY_POLL_S = 0.5

#: a worker's errors that retrying on the same machine cannot help (its disk is full or read-only)
DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EROFS)

#: how long (s) terminated workers get to remove their scratch directories before SIGKILL
TERMINATE_GRACE_S = 5.0

OnResult = Callable[[Trial, dict[str, bytes]], None]


class SweepInterrupted(KeyboardInterrupt):
    """A sweep ended by SIGINT or SIGTERM; ``signum`` says which (exit status ``128 + signum``)."""

    def __init__(self, signum: int, detail: str = ""):
        super().__init__(f"{signal.Signals(signum).name}{detail}")
        self.signum = signum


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

    from quadtrack.experiments.run_scenario import check_renderer, rendering_needs

    rendering = [t.config for t in trials if rendering_needs(t.config) is not None]
    if address is None and rendering:
        check_renderer(rendering[0])
    ray = _connect(workers, address, connect_timeout) if backend == "ray" else None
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
            _shutdown(ray)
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
    with _signals_raise():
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


#: the signal :func:`_signals_raise` last turned into :class:`SweepInterrupted` (Ray's C++ calls
#: hand the exception back as a plain ``KeyboardInterrupt``: this says which signal it was)
_last_signal: int | None = None


@contextmanager
def _signals_raise() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`SweepInterrupted` in the main thread for the block; the
    cleanup after the first one is not interrupted by a second."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        global _last_signal
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        _last_signal = signum
        raise SweepInterrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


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


def run_ray(trials: Sequence[Trial], ray, on_result: OnResult) -> None:
    """Run ``trials`` as Ray tasks (one CPU each) on the initialised ``ray``; Ray itself re-runs a
    task whose worker died (``max_retries``) or raised a transient error (``retry_exceptions``).
    SIGINT and SIGTERM end it like the local backend (the pending tasks are cancelled)."""
    global _last_signal
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=list(TRANSIENT))(run_trial)
    pending = {task.remote(t): t for t in trials}
    _last_signal = None
    try:
        with _signals_raise():
            while pending:
                # a bounded wait: Python runs signal handlers only between Ray's C++ calls
                done, _ = ray.wait(list(pending), num_returns=1, timeout=RAY_POLL_S)
                for ref in done:
                    trial = pending.pop(ref)
                    try:
                        files = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # retries exhausted
                        files = error_files(trial.config.seed, f"worker lost: {type(exc).__name__}: {exc}")
                    on_result(trial, files)
    except BaseException as exc:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # an already finished task, or a cluster that went away
                pass
        if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, SweepInterrupted) and _last_signal:
            raise SweepInterrupted(_last_signal) from None
        raise


def _connect(workers: int, address: str | None, timeout: float):
    """``ray``, initialised: a private loopback instance, or a client of the cluster at ``address``
    (checked to answer within ``timeout`` s first: Ray itself retries an address for good)."""
    import logging

    if address is None:
        # Ray resolves a node's address to the machine's outward IP, and its servers bind to it, unless
        # cluster mode is off (what it does itself on macOS/Windows): then every process binds 127.0.0.1.
        # Read once, when ray is first imported.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        # and a private instance reports nothing home (Ray's usage statistics are on by default)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    else:
        check_reachable(address, timeout)
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install -e '.[cluster]'") from None
    if address is None:
        _private_token(ray)
        ray.init(address="local", num_cpus=workers, include_dashboard=False,
                 object_store_memory=LOCAL_OBJECT_STORE_BYTES, logging_level=logging.WARNING)
        node_ip = ray.util.get_node_ip_address()
        if node_ip not in ("127.0.0.1", "::1"):
            _shutdown(ray)
            raise QuadtrackError(f"the local Ray instance came up on {node_ip}, not on loopback; refusing to run "
                                 "(was ray imported before the sweep started?)")
    else:
        try:
            ray.init(address=address, logging_level=logging.WARNING)
        except ray.exceptions.AuthenticationError:
            raise ConfigError(f"--address {address}: the cluster wants a token (or has token authentication off): "
                              "copy `ray get-auth-token` from its head node to ~/.ray/auth_token or a file "
                              "RAY_AUTH_TOKEN_PATH names, or set RAY_AUTH_MODE=disabled if the cluster has it "
                              "off") from None
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise ConfigError(f"--address {address}: cannot join a Ray cluster there "
                              f"({' '.join(str(exc).split())[:200]})") from None
    return ray


def check_reachable(address: str, timeout: float) -> None:
    """Refuse ``address`` (``HOST:PORT`` or ``ray://HOST:PORT``) unless something accepts a TCP
    connection there within ``timeout`` s; ``auto`` (Ray's own lookup of a local cluster) passes."""
    import socket

    if address == "auto":
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--address {address}: allowed: HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except socket.gaierror as exc:
        raise ConfigError(f"--address {address}: unknown host {host!r} ({exc.strerror}); allowed: the address "
                          "of a Ray cluster's head node") from None
    except TimeoutError:
        raise ConfigError(f"--address {address}: no answer from {host}:{port} within {timeout:g} s (--connect-"
                          "timeout); is the cluster up and the port open?") from None
    except OSError as exc:
        raise ConfigError(f"--address {address}: nothing listening at {host}:{port} ({exc.strerror or exc}); "
                          "allowed: the address of a running Ray cluster's head node") from None


#: the private instance's token file (a temporary folder of our own), removed at shutdown
_token_dir: str | None = None


def _private_token(ray) -> None:
    """Give a private instance that uses token authentication a token of its own, in a temporary
    folder removed at shutdown, rather than let Ray write one into ``~/.ray/auth_token`` (which
    later ``--address`` sweeps would then present to other clusters).  A token the user set up
    (``RAY_AUTH_TOKEN``, ``RAY_AUTH_TOKEN_PATH``, ``~/.ray/auth_token``) is used as it is."""
    global _token_dir
    import secrets
    import tempfile
    from pathlib import Path

    if os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH"):
        return
    if (Path.home() / ".ray" / "auth_token").is_file():
        return
    _token_dir = tempfile.mkdtemp(prefix="quadtrack-ray-")  # mode 0700
    path = Path(_token_dir) / "auth_token"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(path)


def _shutdown(ray) -> None:
    """``ray.shutdown()``, and the private token (if any) removed."""
    global _token_dir
    import shutil

    ray.shutdown()
    if _token_dir is not None:
        os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        shutil.rmtree(_token_dir, ignore_errors=True)
        _token_dir = None
