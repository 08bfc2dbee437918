"""Replay a node's bag into the controller (``quadtrack node control --from BAG.mcap``).

The bag (``ros2.bag``, ``--bag`` of either node) holds the sensors of every physics step
(``/joint_states``, ``/imu``, ``/clock``; ``/camera/image_raw``, or ``/camera/features``, each
camera tick) and the commands
the controller sent back.  The replay builds the controller of the bag's configuration (its MCAP
metadata ``config``) in its one place and runs it with the one multi-rate runner
(``control_node.run_control``), exactly as the live node, but its robot reads the recorded
sensors in order (``BagInbox``) and its commands are kept (``ReplayTransport``) and compared,
message by message, with the recorded ones.

Tolerance: ``TORQUE_TOL`` on every torque and opening.  The controller is deterministic and the
floats cross CDR exactly, so on the machine that recorded the bag the replay is bit-identical
(docs/ros2.md gives the measured difference: 0).  The margin is for another machine: a different
BLAS or CPU may order the MPC's sums differently (about 1e-12 relative); open loop, with the
recorded sensors, such a difference does not grow through the plant.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.ros_messages import serializer
from quadtrack.ros2 import topics as T
from quadtrack.ros2.inbox import LinkTimeout
from quadtrack.ros2.transport import Publisher, Transport, TransportConfig

#: largest difference between a replayed and a recorded command (N m for torques, m for the opening)
TORQUE_TOL = 1e-6
#: what a bag needs for a replay
NEEDED = (*T.CONTROL_INPUTS, *T.COMMAND_TOPICS)


def _reader(path: Path):
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    f = open(path, "rb")  # noqa: SIM115 (closed by the caller, or on error here)
    try:
        reader = make_reader(f)
        reader.get_summary()
    except (McapError, ValueError, EOFError, OSError) as exc:
        f.close()
        raise ConfigError(f"--from {path}: not a readable MCAP file ({exc})") from None
    return f, reader


def bag_config(path: Path) -> dict:
    """The run configuration kept in the bag (a ``ConfigError`` naming what it lacks)."""
    if not Path(path).is_file():
        raise ConfigError(f"--from {path}: no such file")
    f, reader = _reader(path)
    with f:
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()} if summary is not None else set()
        counts = summary.statistics.channel_message_counts if summary and summary.statistics else {}
        present = {summary.channels[cid].topic for cid, n in counts.items() if n > 0} if counts else topics
        missing = [t for t in NEEDED if t not in present and not (t == T.IMAGE and T.FEATURES in present)]
        if missing:
            raise ConfigError(f"--from {path}: no {', '.join(missing)} messages; a replay needs a node's bag of "
                              "every physics step (quadtrack node sim|control --bag PATH), not a run's recording")
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    if "config_json" not in meta.get("config", {}):
        raise ConfigError(f"--from {path}: no config metadata (a bag written by quadtrack node --bag has it)")
    return json.loads(meta["config"]["config_json"])


class BagInbox:
    """The recorded messages of each topic, in order: an ``Inbox`` whose sender is the bag."""

    def __init__(self, path: Path, topics: dict[str, str]):
        self.path, self.types = Path(path), topics
        self.alive = None
        self.ser = serializer()
        self._files, self._iters = [], {}
        for topic in topics:
            f, reader = _reader(self.path)
            self._files.append(f)
            self._iters[topic] = reader.iter_messages(topics=[topic], log_time_order=True)
        self.counts = dict.fromkeys(topics, 0)
        self.last_arrival: dict[str, float] = {}  # topic -> when its last message was read (perf_counter, s)

    def take(self, topic: str, timeout_s: float | None = None):
        """The next recorded message of ``topic``; ``LinkTimeout`` when the bag has no more."""
        return self.ser.deserialize(self.types[topic], self.take_cdr(topic, timeout_s))

    def take_cdr(self, topic: str, timeout_s: float | None = None) -> bytes:
        """The next recorded message of ``topic``, undecoded."""
        try:
            _, _, message = next(self._iters[topic])
        except StopIteration:
            raise LinkTimeout(f"{self.path} has no more {topic} messages (after {self.counts[topic]})") from None
        self.counts[topic] += 1
        self.last_arrival[topic] = time.perf_counter()
        return bytes(message.data)

    def drain(self, topic: str) -> list:
        return []

    def latency_stats(self) -> dict:
        return {}

    def close(self) -> None:
        for f in self._files:
            f.close()


class _Kept(Publisher):
    def __init__(self, topic: str, store: list):
        self.topic, self.store = topic, store

    def matched(self) -> bool:
        return True

    def publish(self, cdr: bytes) -> None:
        self.store.append(bytes(cdr))


class ReplayTransport(Transport):
    """A transport that sends nothing: what the controller publishes is kept per topic (``sent``)."""

    def __init__(self):
        super().__init__(TransportConfig(), "quadtrack_replay")
        self.sent: dict[str, list[bytes]] = {}

    def publisher(self, topic: str, msgtype: str, qos=None) -> Publisher:
        return _Kept(topic, self.sent.setdefault(topic, []))

    def subscribe(self, topic: str, msgtype: str, callback, qos=None) -> None:
        """Nothing arrives: the robot reads the bag (``BagInbox``)."""

    def close(self) -> None:
        """Nothing to leave."""


def compare_commands(path: Path, sent: dict[str, list[bytes]]) -> dict:
    """Per command topic: messages compared and the largest difference from the recorded ones."""
    ser = serializer()
    f, reader = _reader(path)
    recorded: dict[str, list] = {t: [] for t in T.COMMAND_TOPICS}
    with f:
        for _, channel, message in reader.iter_messages(topics=list(T.COMMAND_TOPICS), log_time_order=True):
            recorded[channel.topic].append(ser.deserialize(T.F64, message.data).data)
    out, worst = {}, 0.0
    for topic in T.COMMAND_TOPICS:
        mine = [ser.deserialize(T.F64, cdr).data for cdr in sent.get(topic, [])]
        n = min(len(mine), len(recorded[topic]))
        if any(np.shape(a) != np.shape(b) for a, b in zip(mine[:n], recorded[topic][:n], strict=True)):
            raise ConfigError(f"{topic}: a replayed command has another length than the recorded one")
        diff = max((float(np.max(np.abs(a - b), initial=0.0)) for a, b in zip(mine[:n], recorded[topic][:n],
                                                                              strict=True)), default=0.0)
        worst = max(worst, diff)
        out[topic] = {"replayed": len(mine), "recorded": len(recorded[topic]), "compared": n, "max_abs_diff": diff}
    complete = all(v["compared"] == v["replayed"] > 0 for v in out.values())
    return {"topics": out, "max_abs_diff": worst, "tolerance": TORQUE_TOL,
            "match": bool(complete and worst <= TORQUE_TOL)}


def replay(path: Path, config) -> dict:
    """Run the controller of ``config`` on the bag's sensors; its report with ``replay`` added (the
    comparison of its commands with the bag's, ``compare_commands``)."""
    from quadtrack.ros2.control_node import run_control

    transport = ReplayTransport()
    inbox = BagInbox(path, {t: T.TYPES[t] for t in T.control_inputs(config.features)})
    try:
        report = run_control(config, transport, inbox=inbox)
    finally:
        inbox.close()
    report["replay"] = compare_commands(path, transport.sent)
    return report
