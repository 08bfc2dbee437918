"""Received messages, per topic, in arrival order: what a node's loop waits on.

A transport's callbacks (on the middleware's threads) queue each message's bytes with its arrival
time; the node's loop takes them in order, blocking with a timeout, and decodes them with the
project's serializer as it takes them (on its own thread: a callback that decoded would hold the
interpreter's lock against the loop for the decoding of every message).  Every message's
publish-to-receive latency is kept per topic (``latency_stats``).
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque

import numpy as np

from quadtrack.errors import QuadtrackError
from quadtrack.experiments.recording.ros_messages import serializer


class LinkTimeout(QuadtrackError, TimeoutError):
    """A message a lockstep loop needs did not arrive in time (the other node stopped or never came)."""


class Inbox:
    """Per-topic FIFO queues of decoded messages.

    Args:
        transport: the node's ``Transport``.  topics: topic -> message type to subscribe to.
        timeout_s: how long :meth:`take` waits (s).
    """

    def __init__(self, transport, topics: dict[str, str], timeout_s: float = 30.0):
        self.timeout_s = timeout_s
        #: ``f() -> bool``: whether the peer still runs (set by a caller that started it), or None
        self.alive = None
        self.cond = threading.Condition()
        self.queues: dict[str, deque] = {topic: deque() for topic in topics}
        self.latency: dict[str, list[float]] = defaultdict(list)
        self.counts: dict[str, int] = dict.fromkeys(topics, 0)
        #: topic -> when the message last taken arrived (``time.perf_counter``, s)
        self.last_arrival: dict[str, float] = {}
        self.ser, self.types = serializer(), dict(topics)
        for topic, msgtype in topics.items():
            transport.subscribe(topic, msgtype, self._on_message(topic))

    def _on_message(self, topic: str):
        def on_message(cdr: bytes, info) -> None:
            arrived = time.perf_counter()
            with self.cond:
                self.queues[topic].append((cdr, arrived))
                self.counts[topic] += 1
                self.latency[topic].append(info.latency_s)
                self.cond.notify_all()

        return on_message

    def take(self, topic: str, timeout_s: float | None = None):
        """The oldest queued message of ``topic``, waiting for one up to ``timeout_s`` (default the
        inbox's); raises ``LinkTimeout``, at once when ``alive()`` (if set) says the peer has gone."""
        return self.ser.deserialize(self.types[topic], self._pop(topic, timeout_s))

    def take_cdr(self, topic: str, timeout_s: float | None = None) -> bytes:
        """The oldest queued message of ``topic`` undecoded (waiting as :meth:`take`): for a caller
        that decodes it itself (``ros2.sensor_decoder``), or drops it (a stale step's sensors)."""
        return self._pop(topic, timeout_s)

    def queued(self, topic: str) -> int:
        """How many messages of ``topic`` are queued now (none waited for)."""
        with self.cond:
            return len(self.queues[topic])

    def _pop(self, topic: str, timeout_s: float | None) -> bytes:
        wait = self.timeout_s if timeout_s is None else timeout_s
        end = time.monotonic() + wait
        with self.cond:
            while not self.queues[topic]:
                left = end - time.monotonic()
                if left <= 0:
                    raise LinkTimeout(f"no message on {topic} for {wait:.1f} s (is the other node running?)")
                if self.alive is not None and not self.alive():
                    raise LinkTimeout(f"the other node has stopped (waiting for {topic})")
                self.cond.wait(min(left, 0.5))
            cdr, self.last_arrival[topic] = self.queues[topic].popleft()
        return cdr

    def take_newest(self, topic: str, count: int, until: float):
        """The newest queued message of ``topic`` (older ones are dropped), once ``count`` messages
        of it have arrived in all or at the wall-clock time ``until`` (``time.perf_counter``, s),
        whichever comes first; None when none is queued then.  A driver on the wall clock: it waits
        for a command only up to the step's deadline and then acts on the newest it holds."""
        with self.cond:
            while self.counts[topic] < count:
                left = until - time.perf_counter()
                if left <= 0:
                    break
                self.cond.wait(left)
            queue = self.queues[topic]
            if not queue:
                return None
            cdr, self.last_arrival[topic] = queue[-1]
            queue.clear()
        return self.ser.deserialize(self.types[topic], cdr)

    def drain(self, topic: str) -> list:
        """Every queued message of ``topic`` (none waited for)."""
        with self.cond:
            out = [cdr for cdr, _ in self.queues[topic]]
            self.queues[topic].clear()
        return [self.ser.deserialize(self.types[topic], cdr) for cdr in out]

    def latency_stats(self) -> dict[str, dict[str, float]]:
        """Per topic: message count and latency p50 / p99 / max (ms), wall clock."""
        out = {}
        with self.cond:
            for topic, values in self.latency.items():
                v = np.asarray(values) * 1e3
                out[topic] = {"messages": int(v.size), "p50_ms": float(np.percentile(v, 50)),
                              "p99_ms": float(np.percentile(v, 99)), "max_ms": float(v.max())}
        return out
