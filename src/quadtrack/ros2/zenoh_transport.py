"""rmw_zenoh transport (``eclipse-zenoh``), speaking the wire format of ``rmw_zenoh_format``: data
on ``<domain>/<topic>/<DDS type>/<RIHS01 hash>``, a liveliness token per node, publisher and
subscription (so ``ros2 topic list`` under rmw_zenoh sees the nodes), and the 33-byte attachment on
every sample.

The session is a Zenoh peer, router or client (``TransportConfig.zenoh_mode``).  ROS 2's own
arrangement is a router (``ros2 run rmw_zenoh_cpp rmw_zenohd``, listening on tcp/localhost:7447)
that every node's session connects to; ``quadtrack run --via zenoh`` makes the simulator's
session that router.  Loopback by default: multicast and gossip scouting off, endpoints on
127.0.0.1 only (``session_config``).
"""

from __future__ import annotations

import itertools
import json
import os
import time

from quadtrack.experiments.recording.ros_messages import dds_type_name, serializer
from quadtrack.ros2.rmw_zenoh_format import DEFAULT_QOS, Attachment, NodeId, Qos, entity_token, node_token, topic_key
from quadtrack.ros2.transport import Publisher, Received, Transport, TransportConfig


def session_config(config: TransportConfig) -> dict:
    """The Zenoh configuration (key -> JSON value) of a node's session."""
    out = {"mode": config.zenoh_mode, "connect/endpoints": list(config.zenoh_connect),
           "listen/endpoints": list(config.zenoh_listen)}
    if not config.lan:
        out.update({"scouting/multicast/enabled": False, "scouting/gossip/enabled": False})
    if config.zenoh_mode == "router" and not config.zenoh_listen:
        out["listen/endpoints"] = ["tcp/127.0.0.1:7447"]
    if config.zenoh_mode != "router" and not config.zenoh_listen:
        # a peer listens too unless told not to: keep it on loopback
        out["listen/endpoints"] = ["tcp/127.0.0.1:0"]
    return out


class _ZenohPublisher(Publisher):
    def __init__(self, publisher, gid: bytes, topic: str):
        self.publisher, self.gid, self.topic = publisher, gid, topic
        self.sequence = itertools.count(1)  # rmw_zenoh numbers a publisher's samples from 1

    def matched(self) -> bool:
        return bool(self.publisher.matching_status.matching)

    def publish(self, cdr: bytes) -> None:
        attachment = Attachment(next(self.sequence), time.time_ns(), self.gid).encode()
        self.publisher.put(cdr, attachment=attachment)


class ZenohTransport(Transport):
    """A Zenoh session as one ROS 2 node (see the module docstring)."""

    def __init__(self, config: TransportConfig, node: str):
        super().__init__(config, node)
        import zenoh

        self.zenoh = zenoh
        zconf = zenoh.Config()
        for key, value in session_config(config).items():
            zconf.insert_json5(key, json.dumps(value))
        self.session = zenoh.open(zconf)
        self.zid = str(self.session.info.zid())
        self.node_id = NodeId(config.domain_id, self.zid, 0, node)
        self.entity_ids = itertools.count(1)
        self.handles = [self.session.liveliness().declare_token(node_token(self.node_id))]

    def _key(self, topic: str, msgtype: str) -> tuple[str, str, str]:
        dds_type, type_hash = dds_type_name(msgtype), serializer().type_hash(msgtype)
        return topic_key(self.config.domain_id, topic, dds_type, type_hash), dds_type, type_hash

    def _token(self, kind: str, topic: str, dds_type: str, type_hash: str, qos: Qos) -> None:
        token = entity_token(self.node_id, next(self.entity_ids), kind, topic, dds_type, type_hash, qos)
        self.handles.append(self.session.liveliness().declare_token(token))

    def publisher(self, topic: str, msgtype: str, qos: Qos = DEFAULT_QOS) -> Publisher:
        key, dds_type, type_hash = self._key(topic, msgtype)
        publisher = self.session.declare_publisher(key, congestion_control=self.zenoh.CongestionControl.BLOCK)
        self.handles.append(publisher)
        self._token("MP", topic, dds_type, type_hash, qos)
        return _ZenohPublisher(publisher, os.urandom(16), topic)

    def subscribe(self, topic: str, msgtype: str, callback, qos: Qos = DEFAULT_QOS) -> None:
        key, dds_type, type_hash = self._key(topic, msgtype)

        def on_sample(sample) -> None:
            now = time.time_ns()
            if sample.attachment is None:
                return  # rmw_zenoh drops a sample without its attachment; so do we
            meta = Attachment.decode(sample.attachment.to_bytes())
            callback(sample.payload.to_bytes(), Received(meta.source_timestamp_ns, now))

        self.handles.append(self.session.declare_subscriber(key, on_sample))
        self._token("MS", topic, dds_type, type_hash, qos)

    def close(self) -> None:
        if self.session is None:
            return
        for handle in reversed(self.handles):
            handle.undeclare()
        self.handles.clear()
        self.session.close()
        self.session = None
