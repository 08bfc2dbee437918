"""DDS transport (Cyclone DDS, the ``cyclonedds`` wheel, which bundles ``libddsc``), with ROS 2's
conventions: the topic ``/x`` is the DDS topic ``rt/x``, a message ``pkg/msg/T`` is the DDS type
``pkg::msg::dds_::T_``, payloads are XCDR1 (plain CDR, the bytes ROS 2 nodes exchange) and the
QoS is ROS 2's default (reliable, volatile, keep last 10).

Cyclone DDS needs an IDL type per topic for its discovery (type name and XTypes type
information): :func:`idl_type` builds it from the ``rosbags`` definition of the message, field by
field.  Its own CDR coder is not used: a sample carries the bytes of the project's one serializer
(``experiments.recording.ros_messages``), and received samples are handed on as bytes.

Loopback by default: the participant's configuration names the interface ``lo``, turns multicast
off and discovers peers by unicast on 127.0.0.1 (``participant_config``).
"""

from __future__ import annotations

import time
from functools import cache

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.ros_messages import dds_type_name, serializer
from quadtrack.ros2.rmw_zenoh_format import BEST_EFFORT, DEFAULT_QOS, KEEP_ALL, TRANSIENT_LOCAL, Qos
from quadtrack.ros2.transport import Publisher, Received, Transport, TransportConfig

#: the domains this process has created (Cyclone allows one per id): id -> (Domain, its XML)
_DOMAINS: dict[int, tuple[object, str]] = {}
#: participants per domain on one host that unicast discovery probes (ports 7410 + 2 i)
MAX_PARTICIPANTS = 20


def participant_config(config: TransportConfig) -> str:
    """Cyclone DDS's XML configuration of a participant (see the module docstring)."""
    if config.lan:
        interface, multicast, peers = config.interface, "true", ""
    else:
        interface, multicast = "lo", "false"
        peers = "<Peers><Peer address=\"127.0.0.1\"/></Peers>"
    return ("<CycloneDDS><Domain Id=\"any\"><General><Interfaces>"
            f"<NetworkInterface name=\"{interface}\"/></Interfaces>"
            f"<AllowMulticast>{multicast}</AllowMulticast></General>"
            f"<Discovery>{peers}<ParticipantIndex>auto</ParticipantIndex>"
            f"<MaxAutoParticipantIndex>{MAX_PARTICIPANTS}</MaxAutoParticipantIndex></Discovery>"
            "</Domain></CycloneDDS>")


@cache
def idl_type(msgtype: str):
    """The Cyclone DDS IDL struct of ``msgtype`` (type name ``pkg::msg::dds_::T_``), from rosbags."""
    from cyclonedds.idl import make_idl_struct
    from cyclonedds.idl import types as t
    from rosbags.typesys.base import Nodetype

    base = {"float64": t.float64, "float32": t.float32, "uint8": t.uint8, "int8": t.int8, "uint16": t.uint16,
            "int16": t.int16, "uint32": t.uint32, "int32": t.int32, "uint64": t.uint64, "int64": t.int64,
            "bool": bool, "octet": t.byte, "char": t.char, "byte": t.byte}

    def element(kind, detail):
        if kind == Nodetype.NAME:
            return idl_type(detail)
        if kind == Nodetype.BASE:
            name, bound = detail
            if name == "string":
                return t.bounded_str[bound] if bound else str
            if name not in base:
                raise ConfigError(f"{msgtype}: field type {name!r} has no DDS mapping here")
            return base[name]
        (ekind, edetail), n = detail
        inner = element(ekind, edetail)
        if kind == Nodetype.ARRAY:
            return t.array[inner, n]
        return t.sequence[inner, n] if n else t.sequence[inner]

    _, fields = serializer().store.fielddefs[msgtype]
    annotations = {name: element(kind, detail) for name, (kind, detail) in fields}
    pkg, _, name = msgtype.split("/")
    return make_idl_struct(f"{pkg}_{name}", dds_type_name(msgtype), annotations)


@cache
def raw_type(msgtype: str):
    """The transport's own copy of :func:`idl_type` (same DDS type, same discovery information)
    whose decoding hands on the sample's CDR bytes: the project's serializer decodes them, not
    Cyclone's (``idl_type`` itself stays an ordinary Cyclone type for anyone else)."""
    from cyclonedds.idl import make_idl_struct

    plain = idl_type(msgtype)
    pkg, _, name = msgtype.split("/")
    cls = make_idl_struct(f"{pkg}_{name}_raw", dds_type_name(msgtype), dict(plain.__annotations__))
    cls.deserialize = classmethod(lambda _, data, **__: _Raw(bytes(data)))
    return cls


def _qos(qos: Qos):
    from cyclonedds.core import Policy
    from cyclonedds.core import Qos as DdsQos
    from cyclonedds.util import duration

    reliability = (Policy.Reliability.BestEffort if qos.reliability == BEST_EFFORT
                   else Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)))
    durability = Policy.Durability.TransientLocal if qos.durability == TRANSIENT_LOCAL else Policy.Durability.Volatile
    history = Policy.History.KeepAll if qos.history == KEEP_ALL else Policy.History.KeepLast(qos.depth)
    return DdsQos(reliability, durability, history)


class _DdsPublisher(Publisher):
    def __init__(self, writer, data_type, topic: str):
        self.writer, self.data_type, self.topic = writer, data_type, topic

    def matched(self) -> bool:
        return self.writer.get_publication_matched_status().current_count > 0

    def publish(self, cdr: bytes) -> None:
        # a sample of the topic's type that carries the serializer's bytes (its own serialize() is
        # replaced for this instance; Cyclone pads to 4 bytes, as CDR streams already are)
        sample = object.__new__(self.data_type)
        sample.serialize = lambda **_: cdr
        self.writer.write(sample, timestamp=time.time_ns())


class _Raw:
    """A received sample: its CDR bytes (Cyclone sets ``sample_info`` on it)."""

    __slots__ = ("data", "sample_info")

    def __init__(self, data: bytes):
        self.data = data


class DdsTransport(Transport):
    """A Cyclone DDS participant (see the module docstring)."""

    def __init__(self, config: TransportConfig, node: str):
        super().__init__(config, node)
        from cyclonedds.domain import Domain, DomainParticipant

        xml = participant_config(config)
        known = _DOMAINS.get(config.domain_id)
        if known is None:
            _DOMAINS[config.domain_id] = (Domain(config.domain_id, xml), xml)
        elif known[1] != xml:
            raise ConfigError(f"DDS domain {config.domain_id} is already open in this process with other settings")
        self.participant = DomainParticipant(config.domain_id)
        self.topics: dict[str, object] = {}
        self.entities: list = []

    def _topic(self, topic: str, msgtype: str, qos: Qos):
        from cyclonedds.topic import Topic

        name = "rt/" + topic.strip("/")
        if name not in self.topics:
            self.topics[name] = Topic(self.participant, name, raw_type(msgtype), qos=_qos(qos))
        return self.topics[name]

    def publisher(self, topic: str, msgtype: str, qos: Qos = DEFAULT_QOS) -> Publisher:
        from cyclonedds.pub import DataWriter

        writer = DataWriter(self.participant, self._topic(topic, msgtype, qos), qos=_qos(qos))
        self.entities.append(writer)
        return _DdsPublisher(writer, raw_type(msgtype), topic)

    def subscribe(self, topic: str, msgtype: str, callback, qos: Qos = DEFAULT_QOS) -> None:
        from cyclonedds.core import Listener
        from cyclonedds.sub import DataReader

        def on_data_available(reader) -> None:
            now = time.time_ns()
            for sample in reader.take(N=64):
                if isinstance(sample, _Raw):
                    callback(sample.data, Received(int(sample.sample_info.source_timestamp), now))

        reader = DataReader(self.participant, self._topic(topic, msgtype, qos), qos=_qos(qos),
                            listener=Listener(on_data_available=on_data_available))
        self.entities.append(reader)

    def close(self) -> None:
        self.entities.clear()
        self.topics.clear()
        self.participant = None
