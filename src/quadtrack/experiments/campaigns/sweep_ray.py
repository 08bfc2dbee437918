"""The Ray backend of a sweep: a private loopback instance, or a client of an existing cluster.

Ray without an address starts a private instance on this machine: every Ray process listens on
loopback (127.0.0.1) only, the dashboard is off, usage statistics are off, ``num_cpus`` is the
number of workers, and it is shut down at the end.  If Ray uses token authentication, the private
instance gets a token of its own in a temporary folder (never ``~/.ray/auth_token`` as a side
effect).  With an address it joins that cluster as a driver and starts no Ray node, GCS or dashboard
of its own (a driver runs on a node that has joined the cluster, or goes through Ray Client at
``ray://HOST:10001``); the cluster's nodes need quadtrack installed at the same version.  The address
must accept a TCP connection within ``--connect-timeout`` s first (Ray itself retries for good), and
a cluster that wants a token this machine lacks is one line, before any trial folder exists.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from quadtrack.errors import ConfigError, QuadtrackError
from quadtrack.experiments.campaigns.sweep_signals import SweepInterrupted, forget_signal, last_signal, signals_raise
from quadtrack.experiments.campaigns.sweep_trials import MAX_RETRIES, TRANSIENT, Trial, error_files, run_trial

#: Ray's shared-memory object store for a local instance (bytes): a trial's result is a few hundred kB
LOCAL_OBJECT_STORE_BYTES = 200 * 1024**2

#: how long (s) an ``--address`` may take to accept a connection (``--connect-timeout``)
CONNECT_TIMEOUT_S = 10.0
#: how often (s) a Ray sweep wakes to handle SIGINT / SIGTERM while it waits for results
RAY_POLL_S = 0.5


def run_ray(trials: Sequence[Trial], ray, on_result) -> None:
    """Run ``trials`` as Ray tasks (one CPU each) on the initialised ``ray`` (:func:`connect`),
    handing each result to ``on_result(trial, files)``; Ray itself re-runs a task whose worker died
    (``max_retries``) or raised a transient error (``retry_exceptions``).
    SIGINT and SIGTERM end it like the local backend (the pending tasks are cancelled)."""
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=list(TRANSIENT))(run_trial)
    pending = {task.remote(t): t for t in trials}
    forget_signal()
    try:
        with signals_raise():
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
        if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, SweepInterrupted) and last_signal():
            raise SweepInterrupted(last_signal()) from None
        raise


def connect(workers: int, address: str | None, timeout: float):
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
            shutdown(ray)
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


def shutdown(ray) -> None:
    """``ray.shutdown()``, and the private token (if any) removed."""
    global _token_dir
    import shutil

    ray.shutdown()
    if _token_dir is not None:
        os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        shutil.rmtree(_token_dir, ignore_errors=True)
        _token_dir = None
