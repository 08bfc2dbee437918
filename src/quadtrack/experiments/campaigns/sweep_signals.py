"""SIGINT and SIGTERM during a sweep, on either backend: one exception, :class:`SweepInterrupted`,
that says which signal it was (the command line exits with ``128 + signum``)."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


class SweepInterrupted(KeyboardInterrupt):
    """A sweep ended by SIGINT or SIGTERM; ``signum`` says which (exit status ``128 + signum``)."""

    def __init__(self, signum: int, detail: str = ""):
        super().__init__(f"{signal.Signals(signum).name}{detail}")
        self.signum = signum


#: the signal :func:`signals_raise` last turned into :class:`SweepInterrupted` (Ray's C++ calls
#: hand the exception back as a plain ``KeyboardInterrupt``: this says which signal it was)
_last_signal: int | None = None


@contextmanager
def signals_raise() -> Iterator[None]:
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


def last_signal() -> int | None:
    """The signal :func:`signals_raise` last turned into :class:`SweepInterrupted` (None: none yet)."""
    return _last_signal


def forget_signal() -> None:
    global _last_signal
    _last_signal = None
