"""The one ROS 2 message serializer of the project: CDR bytes from ``rosbags``' type store.

Both the recordings (``recording.mcap``) and the ROS 2 nodes (``quadtrack.ros2``) encode and decode
their messages here, so a message on the wire and the same message in a recording are the same
bytes.  Only message types that ``rosbags`` ships are used (no ROS install, no custom messages).

Why ``rosbags`` and not ``mcap-ros2-support``'s dynamic serializer: ``rosbags`` also computes the
RIHS01 type hashes rmw_zenoh puts in its key expressions, writes the message definitions ROS 2
itself writes as MCAP schemas, and is the faster of the two (docs/ros2.md has the measurement:
about 3x on ``sensor_msgs/JointState``, zero-copy deserialization of an image's pixels).
``mcap-ros2-support`` stays the independent oracle of the golden-byte tests.

A message is built from a plain ``dict`` (field name -> value, nested messages as dicts, arrays as
lists or NumPy arrays) by :meth:`Serializer.build`; CDR is little-endian with the 4-byte
encapsulation header ``00 01 00 00`` (XCDR1 plain CDR, what ROS 2 and Cyclone DDS's ``rt/`` topics
carry).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from quadtrack.errors import ConfigError

#: ROS 2 distributions whose definitions a store can carry; Jazzy computes RIHS01 hashes, Humble not
DISTROS = ("ROS2_HUMBLE", "ROS2_JAZZY")
#: the nodes' distribution (rmw_zenoh keys need RIHS01 hashes, which Humble does not define)
NODE_DISTRO = "ROS2_JAZZY"

_NUMPY_BASE = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int8": np.int8,
               "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32, "int32": np.int32,
               "uint64": np.uint64, "int64": np.int64}


def dds_type_name(msgtype: str) -> str:
    """``pkg/msg/Type`` -> ``pkg::msg::dds_::Type_``, the DDS type name of a ROS 2 message."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def time_msg(t_ns: int) -> dict:
    """``builtin_interfaces/Time`` of an integer time in ns (non-negative)."""
    t_ns = int(t_ns)
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def header(t_ns: int, frame: str) -> dict:
    """``std_msgs/Header``: stamp (ns) and frame."""
    return {"stamp": time_msg(t_ns), "frame_id": frame}


def stamp_ns(stamp) -> int:
    """A decoded ``builtin_interfaces/Time`` as ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Serializer:
    """CDR encode/decode, message definitions and type hashes of one ROS 2 distribution.

    Args:
        distro: one of ``DISTROS``.
    """

    def __init__(self, distro: str = NODE_DISTRO):
        from rosbags.typesys import Stores, get_typestore

        if distro not in DISTROS:
            raise ConfigError(f"distro {distro!r}: allowed {', '.join(DISTROS)}")
        self.distro = distro
        self.store = get_typestore(getattr(Stores, distro))

    def _check(self, msgtype: str) -> None:
        if msgtype not in self.store.fielddefs:
            raise ConfigError(f"message type {msgtype!r} is not in rosbags' {self.distro} store")

    def build(self, msgtype: str, value: dict):
        """The typed message ``msgtype`` of a dict (missing fields: zero, empty); raises ``ConfigError``
        on a field the type does not have."""
        self._check(msgtype)
        return self._build(msgtype, value)

    def _build(self, msgtype: str, value: dict):
        from rosbags.typesys.base import Nodetype

        _, fields = self.store.fielddefs[msgtype]
        unknown = set(value) - {name for name, _ in fields}
        if unknown:
            raise ConfigError(f"{msgtype} has no field {sorted(unknown)[0]!r}")
        args = {}
        for name, (kind, detail) in fields:
            v = value.get(name)
            if kind == Nodetype.NAME:
                args[name] = self._build(detail, v if v is not None else {})
            elif kind == Nodetype.BASE:
                args[name] = _base(detail[0], v)
            else:
                (ekind, edetail), length = detail
                args[name] = self._sequence(ekind, edetail, v, length if kind == Nodetype.ARRAY else None)
        return self.store.types[msgtype](**args)

    def _sequence(self, ekind, edetail, v, length: int | None):
        from rosbags.typesys.base import Nodetype

        if ekind == Nodetype.BASE and edetail[0] in _NUMPY_BASE:
            arr = np.zeros(length or 0, _NUMPY_BASE[edetail[0]]) if v is None else \
                np.ascontiguousarray(np.frombuffer(v, np.uint8) if isinstance(v, bytes | bytearray)
                                     else v, dtype=_NUMPY_BASE[edetail[0]]).reshape(-1)
            if length is not None and arr.size != length:
                raise ConfigError(f"a fixed array of {length} {edetail[0]} got {arr.size} values")
            return arr
        items = list(v or [])
        if ekind == Nodetype.NAME:
            return [self._build(edetail, x) for x in items]
        return [_base(edetail[0], x) for x in items]

    def serialize(self, msgtype: str, message) -> bytes:
        """CDR bytes (with the encapsulation header) of ``message`` (typed, or a dict)."""
        if isinstance(message, dict):
            message = self.build(msgtype, message)
        return bytes(self.store.serialize_cdr(message, msgtype))

    def deserialize(self, msgtype: str, data: bytes | memoryview):
        """The typed message of CDR bytes."""
        self._check(msgtype)
        return self.store.deserialize_cdr(bytes(data) if isinstance(data, memoryview) else data, msgtype)

    def warm_up(self, msgtypes) -> None:
        """Encode and decode an empty message of each type once: rosbags generates a type's coder
        at its first use (milliseconds each), which a loop on the wall clock must not wait for."""
        for msgtype in set(msgtypes):
            self.deserialize(msgtype, self.serialize(msgtype, {}))

    def msgdef(self, msgtype: str) -> str:
        """The ``ros2msg`` definition text (with its dependencies) ROS 2 writes as an MCAP schema."""
        self._check(msgtype)
        return self.store.generate_msgdef(msgtype, ros_version=2)[0]

    def type_hash(self, msgtype: str) -> str:
        """REP-2016 type hash ``RIHS01_<64 hex>`` (a ``ConfigError`` for a distro without hashes)."""
        self._check(msgtype)
        if self.distro == "ROS2_HUMBLE":
            raise ConfigError("ROS 2 Humble has no type hashes (TypeHashNotSupported): use ROS2_JAZZY")
        return self.store.hash_rihs01(msgtype)


def _base(kind: str, v):
    if kind == "string":
        return "" if v is None else str(v)
    if kind == "bool":
        return bool(v) if v is not None else False
    if kind in ("float32", "float64"):
        return 0.0 if v is None else float(v)
    return 0 if v is None else int(v)


@lru_cache(maxsize=4)
def serializer(distro: str = NODE_DISTRO) -> Serializer:
    """The process's serializer of ``distro`` (a type store is built once)."""
    return Serializer(distro)
