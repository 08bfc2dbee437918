"""An in-process transport: nodes in one process (threads) exchanging the same CDR bytes as over
DDS or Zenoh, with no socket.  What the tests run both nodes on, and a recording tap's stand-in
for a middleware.

Delivery is synchronous: ``publish`` calls every subscription of the topic on the publisher's
thread, in subscription order; a publisher is matched once the topic has a subscription.  Nodes
share a ``bus`` (a dict, topic -> callbacks); each node has its own ``MemoryTransport`` on it.
"""

from __future__ import annotations

import threading
import time

from quadtrack.ros2.transport import Publisher, Received, Transport, TransportConfig


class _MemoryPublisher(Publisher):
    def __init__(self, transport: MemoryTransport, topic: str):
        self.transport, self.topic = transport, topic

    def publish(self, cdr: bytes) -> None:
        now = time.time_ns()
        for callback in self.transport.subscribers(self.topic):
            callback(bytes(cdr), Received(now, time.time_ns()))

    def matched(self) -> bool:
        return bool(self.transport.subscribers(self.topic))


class MemoryTransport(Transport):
    """A node on the in-process ``bus`` (see the module docstring)."""

    def __init__(self, bus: dict, node: str = "memory"):
        super().__init__(TransportConfig(), node)
        self.bus = bus
        self._lock = bus.setdefault("__lock__", threading.Lock())

    def subscribers(self, topic: str) -> list:
        with self._lock:
            return list(self.bus.get(topic, ()))

    def publisher(self, topic: str, msgtype: str, qos=None) -> Publisher:
        return _MemoryPublisher(self, topic)

    def subscribe(self, topic: str, msgtype: str, callback, qos=None) -> None:
        with self._lock:
            self.bus.setdefault(topic, []).append(callback)

    def close(self) -> None:
        """Nothing to leave (the bus goes with its last node)."""
