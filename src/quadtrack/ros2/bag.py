"""A node's traffic as an MCAP bag (``quadtrack node sim|control --bag PATH``): what ``ros2 bag
record`` of the node's topics would write, without a ROS install.

``BagTransport`` wraps a node's ``Transport``: every message the node publishes and every message
it receives is also written to the bag, as it crossed the middleware (the CDR bytes of the one
serializer, ``experiments.recording.ros_messages``), on a channel per topic with message encoding
``cdr`` and the ROS 2 Jazzy definition (the nodes' distribution) as its ``ros2msg`` schema.  Log
time and publish time are the node's wall clock (ns since the epoch) when the message left or
arrived; the messages' own stamps stay the simulator's clock.  The run's configuration is the
MCAP metadata ``config`` (``config_json``), so a replay (``ros2.replay``) rebuilds the same
controller.  Chunks are LZ4-compressed: raw images would make zstd the loop's bottleneck.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from quadtrack.experiments.recording.ros_messages import serializer
from quadtrack.ros2.rmw_zenoh_format import DEFAULT_QOS, Qos
from quadtrack.ros2.transport import Publisher, Transport


class _TappedPublisher(Publisher):
    def __init__(self, inner: Publisher, record):
        self.inner, self.record = inner, record
        self.topic = getattr(inner, "topic", "")

    def matched(self) -> bool:
        return self.inner.matched()

    def publish(self, cdr: bytes) -> None:
        self.inner.publish(cdr)
        self.record(cdr)


class BagTransport(Transport):
    """``inner`` with every message it sends or receives also written to ``path`` (see the module
    docstring); ``config_json``: the run's configuration (``config.json``'s text)."""

    def __init__(self, inner: Transport, path: Path, config_json: str):
        from mcap.writer import CompressionType, Writer

        super().__init__(inner.config, inner.node)
        self.inner, self.path = inner, Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self.writer = Writer(self._file, compression=CompressionType.LZ4)
        self.writer.start(profile="ros2", library="quadtrack")
        self.writer.add_metadata("config", {"config_json": config_json})
        self.writer.add_metadata("quadtrack", {"node": inner.node, "stamps": "the simulator's clock (use_sim_time)",
                                               "log_time": "the node's wall clock at sending or receiving"})
        self.ser = serializer()
        self._lock = threading.Lock()  # subscriptions record on the middleware's threads
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False

    def _channel(self, topic: str, msgtype: str) -> int:
        with self._lock:
            if topic not in self._channels:
                if msgtype not in self._schemas:
                    self._schemas[msgtype] = self.writer.register_schema(msgtype, "ros2msg",
                                                                         self.ser.msgdef(msgtype).encode())
                self._channels[topic] = self.writer.register_channel(topic, "cdr", self._schemas[msgtype])
            return self._channels[topic]

    def _recorder(self, topic: str, msgtype: str):
        channel = self._channel(topic, msgtype)

        def record(cdr: bytes) -> None:
            now = time.time_ns()
            with self._lock:
                if not self._closed:
                    self.writer.add_message(channel, log_time=now, data=bytes(cdr), publish_time=now)

        return record

    def publisher(self, topic: str, msgtype: str, qos: Qos = DEFAULT_QOS) -> Publisher:
        return _TappedPublisher(self.inner.publisher(topic, msgtype, qos), self._recorder(topic, msgtype))

    def subscribe(self, topic: str, msgtype: str, callback, qos: Qos = DEFAULT_QOS) -> None:
        record = self._recorder(topic, msgtype)

        def tapped(cdr: bytes, info) -> None:
            record(cdr)
            callback(cdr, info)

        self.inner.subscribe(topic, msgtype, tapped, qos)

    def close(self) -> None:
        self.inner.close()
        with self._lock:
            if not self._closed:
                self._closed = True
                self.writer.finish()
                self._file.close()
