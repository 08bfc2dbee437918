"""The CDR bytes of a message whose layout stays fixed, with only some numeric fields renewed.

A node publishes the same message hundreds of times a second with the same strings and array
lengths (``/joint_states``' joint names, a command array's layout); only the stamp and some float64
values change.  ``rosbags`` walks every field on each call (about 50 us for a ``JointState`` of 20
joints), so a ``CdrTemplate`` serializes one message with the project's serializer
(``ros_messages``) and, for each field that changes, finds once where its bytes lie: the message
is serialized twice more with that field filled with two different byte patterns, and the bytes
that differ are the field's.  Encoding is then the template with those byte ranges written;
decoding reads them, after checking that every other byte equals the template's (a message of
another layout, say other joint names, is not decoded: ``decode`` returns None and the caller
uses the serializer).  The serializer stays the one implementation of CDR: the template only
copies its bytes, and ``tests/test_cdr_template.py`` checks both directions against it.

Fields are dotted attribute paths of the typed message (``header.stamp``, ``position``,
``angular_velocity``) of three kinds: a ``builtin_interfaces/Time`` (value: int ns), a float64
array of fixed length n (value: (n,) array), or a message of float64 fields only, such as
``geometry_msgs/Vector3`` (value: its fields in declaration order, (m,)).
"""

from __future__ import annotations

import copy
import struct
from collections.abc import Sequence

import numpy as np

from quadtrack.errors import ConfigError

_TIME = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_NS = 1_000_000_000


def _get(message, path: str):
    for name in path.split("."):
        message = getattr(message, name)
    return message


def _set(message, path: str, value) -> None:
    *parents, name = path.split(".")
    for p in parents:
        message = getattr(message, p)
    setattr(message, name, value)


def _slot_kind(value) -> tuple[str, int]:
    """(kind, number of 8-byte values) of a field's present value."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return "array", value.size
    if hasattr(value, "sec") and hasattr(value, "nanosec"):
        return "time", 1
    names = _float_names(value)
    if names and all(isinstance(getattr(value, n), float) for n in names):
        return "floats", len(names)
    raise ConfigError(f"a CDR template field must be a Time, a float64 array or float64 fields, got {type(value)}")


def _float_names(value) -> list[str]:
    """The message fields of a typed message (rosbags' dataclass fields, not its ``__msgtype__``)."""
    return [n for n in getattr(value, "__dataclass_fields__", {}) if not n.startswith("__")]


def _pattern(value, kind: str, n: int, byte: int):
    """``value`` (a copy) with every byte of the field set to ``byte``."""
    if kind == "array":
        return np.frombuffer(bytes([byte]) * (8 * n), np.float64).copy()
    out = copy.copy(value)
    if kind == "time":
        word = int.from_bytes(bytes([byte]) * 4, "little")
        out.sec, out.nanosec = word, word
        return out
    for name, x in zip(_float_names(out), np.frombuffer(bytes([byte]) * (8 * n), np.float64), strict=True):
        setattr(out, name, float(x))
    return out


class CdrTemplate:
    """A message's CDR bytes with the byte ranges of ``fields`` located (module docstring).

    Args:
        ser: the serializer (``ros_messages.Serializer``).  msgtype: ``pkg/msg/Type``.
        message: the typed message (``ser.build``, or a decoded one) whose layout is kept.
        fields: the dotted paths of the fields that change.
    """

    def __init__(self, ser, msgtype: str, message, fields: Sequence[str]):
        self.msgtype = msgtype
        self.template = ser.serialize(msgtype, message)
        self.slots: dict[str, tuple[int, int, str, int]] = {}  # path -> (start, stop, kind, n)
        for path in fields:
            kind, n = _slot_kind(_get(message, path))
            a, b = (self._variant(ser, message, path, _pattern(_get(message, path), kind, n, byte))
                    for byte in (0x11, 0x22))
            diff = np.flatnonzero(np.frombuffer(a, np.uint8) != np.frombuffer(b, np.uint8))
            if len(a) != len(self.template) or diff.size != 8 * n or (diff.size and diff[-1] - diff[0] + 1 != 8 * n):
                raise ConfigError(f"{msgtype}.{path}: its bytes are not one fixed range of {8 * n}")
            start = int(diff[0]) if diff.size else 0
            self.slots[path] = (start, start + 8 * n, kind, n)
        ranges = sorted((s, e) for s, e, _, _ in self.slots.values())
        edges = [0, *[x for r in ranges for x in r], len(self.template)]
        #: the byte ranges no field writes: a message decodes by the template only where they are equal
        self.constant = [(s, e) for s, e in zip(edges[::2], edges[1::2], strict=True) if e > s]

    def _variant(self, ser, message, path: str, value) -> bytes:
        m = copy.deepcopy(message)
        _set(m, path, value)
        return ser.serialize(self.msgtype, m)

    def encode(self, values: dict) -> bytes:
        """The CDR bytes with each field of ``values`` (path -> value, see the module docstring)
        written; the fields not given keep the template's values."""
        buf = bytearray(self.template)
        for path, v in values.items():
            start, stop, kind, n = self.slots[path]
            if kind == "time":
                t_ns = int(v)
                _TIME.pack_into(buf, start, t_ns // _NS, t_ns % _NS)
            else:
                arr = np.asarray(v, dtype="<f8").reshape(-1)
                if arr.size != n:
                    raise ConfigError(f"{self.msgtype}.{path}: {arr.size} values for a field of {n}")
                buf[start:stop] = arr.tobytes()
        return bytes(buf)

    def decode(self, cdr: bytes) -> dict | None:
        """Path -> value of every field (Time: int ns; else float64 arrays, copies), or None when
        ``cdr`` is not of the template's layout (then decode it with the serializer)."""
        t = self.template
        if len(cdr) != len(t):
            return None
        view, tv = memoryview(cdr), memoryview(t)
        for s, e in self.constant:
            if view[s:e] != tv[s:e]:
                return None
        out = {}
        for path, (start, _, kind, n) in self.slots.items():
            if kind == "time":
                sec, nanosec = _TIME.unpack_from(cdr, start)
                out[path] = sec * _NS + nanosec
            else:
                out[path] = np.frombuffer(cdr, "<f8", n, start).astype(np.float64)
        return out
