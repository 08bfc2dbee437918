"""The wire format of rmw_zenoh (ROS 2's Zenoh middleware), as pure functions.

The format followed is that of ``rmw_zenoh_cpp`` 0.6.0 and later (rolling, kilted, jazzy branches),
described in its ``docs/design.md`` (sections "Topic and Service name mapping to Zenoh key
expressions", "Graph Cache", "Publishers"); the 33-byte attachment was introduced by 0.6.0
("Change serialization format in attachment_helpers.cpp", #601).  Earlier builds carried a
string-keyed attachment (``"sequence_number"``, ``"source_timestamp"``, ``"source_gid"``): they do
not interoperate with this module.

* Data key expression ``<domain_id>/<fully qualified topic without the leading />/<DDS type
  name>/<RIHS01 type hash>``, e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``.
* Liveliness token (graph discovery) ``@ros2_lv/<domain>/<session zid>/<node id>/<entity id>/<kind>/
  <enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``, names "mangled" (every ``/``
  replaced by ``%``; an empty one is ``%``); kinds ``NN`` node, ``MP`` publisher, ``MS``
  subscription.  For a node, the entity id is the node id.
* QoS in a token: ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,
  <ns>:<liveliness>,<s>,<ns>``, each field empty where it equals rmw_zenoh's default (reliable,
  volatile, keep-last, depth 42, infinite durations, automatic liveliness); values are the
  ``rmw_qos_*_policy_e`` enums of ``rmw/types.h`` (reliable 1, best effort 2; transient local 1,
  volatile 2; keep last 1, keep all 2).
* Attachment of every sample, 33 bytes: sequence number (int64 little-endian, from 1 per
  publisher), source timestamp (int64 LE, ns since the UNIX epoch), a 1-byte length (16, the LEB128
  prefix zenoh-ext writes before a sequence), the 16-byte publisher GID.
* Payload: the message's CDR with its encapsulation header (no Zenoh encoding is set).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from quadtrack.errors import ConfigError

#: the rmw_zenoh_cpp release whose format this module follows (and later ones with the same format)
RMW_ZENOH_VERSION = "0.6.0"
LIVELINESS_PREFIX = "@ros2_lv"
GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
#: rmw_zenoh's default QoS (``qos.cpp``): what a token leaves out
DEFAULT_DEPTH = 42
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2


def mangle(name: str) -> str:
    """A name with every ``/`` replaced by ``%`` (``%`` alone for an empty name)."""
    return name.replace("/", "%") if name else "%"


def topic_key(domain_id: int, topic: str, dds_type: str, type_hash: str) -> str:
    """The data key expression of ``topic`` (fully qualified, e.g. ``/joint_states``)."""
    name = topic.strip("/")
    if not name or "//" in name:
        raise ConfigError(f"topic {topic!r}: a ROS 2 name like /joint_states is allowed")
    return f"{domain_id}/{name}/{dds_type}/{type_hash}"


@dataclass(frozen=True)
class Qos:
    """The QoS of a publisher or subscription, as far as the nodes set it."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10

    def keyexpr(self) -> str:
        """The compact QoS of a liveliness token (defaults left empty)."""
        def part(value: int, default: int) -> str:
            return "" if value == default else str(value)

        return (f"{part(self.reliability, RELIABLE)}:{part(self.durability, VOLATILE)}:"
                f"{part(self.history, KEEP_LAST)},{part(self.depth, DEFAULT_DEPTH)}:,:,:,,")


@dataclass(frozen=True)
class NodeId:
    """Who a node is on the graph: domain, Zenoh session id (hex), node id in its session, name."""

    domain_id: int
    zid: str
    node_id: int
    name: str


def node_token(node: NodeId, namespace: str = "", enclave: str = "") -> str:
    """Liveliness token of a node (kind ``NN``)."""
    return (f"{LIVELINESS_PREFIX}/{node.domain_id}/{node.zid}/{node.node_id}/{node.node_id}/NN/{mangle(enclave)}/"
            f"{mangle(namespace)}/{node.name}")


def entity_token(node: NodeId, entity_id: int, kind: str, topic: str, dds_type: str, type_hash: str,
                 qos: Qos) -> str:
    """Liveliness token of a publisher (``kind="MP"``) or subscription (``"MS"``) of ``node``, in the
    root namespace and enclave."""
    if kind not in ("MP", "MS"):
        raise ConfigError(f"entity kind {kind!r}: allowed MP (publisher), MS (subscription)")
    return (f"{LIVELINESS_PREFIX}/{node.domain_id}/{node.zid}/{node.node_id}/{entity_id}/{kind}/%/%/{node.name}/"
            f"{mangle('/' + topic.strip('/'))}/{dds_type}/{type_hash}/{qos.keyexpr()}")


@dataclass(frozen=True)
class Attachment:
    """The metadata rmw_zenoh attaches to a sample.

    Attributes:
        sequence_number: per publisher, from 1.  source_timestamp_ns: ns since the UNIX epoch.
        gid: the publisher's 16-byte global id.
    """

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_SIZE:
            raise ConfigError(f"a GID has {GID_SIZE} bytes, got {len(self.gid)}")
        return struct.pack("<qqB", self.sequence_number, self.source_timestamp_ns, GID_SIZE) + bytes(self.gid)

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """The attachment of ``data`` (33 bytes); ``ConfigError`` on any other layout (an rmw_zenoh
        older than 0.6.0)."""
        data = bytes(data)
        if len(data) != ATTACHMENT_SIZE or data[16] != GID_SIZE:
            raise ConfigError(f"an rmw_zenoh attachment has {ATTACHMENT_SIZE} bytes with a GID length 16 at "
                              f"byte 16 (rmw_zenoh >= {RMW_ZENOH_VERSION}); got {len(data)} bytes")
        seq, ts = struct.unpack_from("<qq", data)
        return cls(seq, ts, data[17:])


#: ROS 2's default QoS for topics (reliable, volatile, keep last 10)
DEFAULT_QOS = Qos()
