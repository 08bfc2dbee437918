"""The project's one ROS 2 serializer (rosbags) against independent sources: the CDR bytes that
mcap-ros2-support's own serializer writes for every message type the nodes and recordings use,
and bytes computed by hand from the CDR rules (little-endian, encapsulation 00 01 00 00, each
primitive aligned to its size from the end of the encapsulation header)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

pytest.importorskip("rosbags")
mcap_dynamic = pytest.importorskip("mcap_ros2._dynamic")

from quadtrack.errors import ConfigError  # noqa: E402
from quadtrack.experiments.recording.mcap_writer import TOPICS as RECORDING_TOPICS  # noqa: E402
from quadtrack.experiments.recording.ros_messages import Serializer, dds_type_name, serializer  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402

USED = sorted(set(T.TYPES.values()) | set(RECORDING_TOPICS.values()))
NUMERIC = {"float64", "float32", "uint8", "int8", "uint16", "int16", "uint32", "int32", "uint64", "int64", "octet",
           "byte", "char"}


def filled(store, msgtype: str, seed: int = 1) -> dict:
    """Every field of ``msgtype`` with a non-default value (sequences of two), as a plain dict."""
    from rosbags.typesys.base import Nodetype

    out = {}
    for i, (name, (kind, detail)) in enumerate(store.fielddefs[msgtype][1]):
        v = seed + i
        if kind == Nodetype.NAME:
            out[name] = filled(store, detail, v)
        elif kind == Nodetype.BASE:
            out[name] = _value(detail[0], v)
        else:
            (ekind, edetail), n = detail
            count = n if kind == Nodetype.ARRAY else 2
            if ekind == Nodetype.NAME:
                out[name] = [filled(store, edetail, v + j) for j in range(count)]
            else:
                out[name] = [_value(edetail[0], v + j) for j in range(count)]
    return out


def _value(kind: str, v: int):
    if kind == "string":
        return f"s{v}"
    if kind == "bool":
        return v % 2 == 1
    if kind in ("float64", "float32"):
        return v + 0.25
    return v % 100


def _for_mcap(value):
    """The dict as mcap-ros2-support takes it (uint8 arrays as bytes)."""
    if isinstance(value, dict):
        return {k: _for_mcap(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_for_mcap(v) for v in value]
    return value


def mcap_bytes(ser: Serializer, msgtype: str, value: dict) -> bytes:
    encoders = mcap_dynamic.serialize_dynamic(msgtype, ser.msgdef(msgtype))
    return bytes(encoders[msgtype](_for_mcap(value)))


@pytest.mark.parametrize("msgtype", USED)
def test_every_used_type_matches_mcap_ros2_byte_for_byte(msgtype):
    ser = serializer()
    value = filled(ser.store, msgtype)
    ours = ser.serialize(msgtype, value)
    assert ours == mcap_bytes(ser, msgtype, value)
    assert ours[:4] == b"\x00\x01\x00\x00"  # little-endian plain CDR (XCDR1)


@pytest.mark.parametrize("distro", ["ROS2_HUMBLE", "ROS2_JAZZY"])
def test_the_nodes_messages_match_mcap_ros2(distro):
    # the messages as the nodes build them (NumPy arrays, an empty image, a diagnostic)
    from quadtrack.state import ImuReading, JointReading

    ser = Serializer(distro)
    j = JointReading(0.002, np.linspace(-1, 1, 12), np.linspace(2, 3, 12), np.arange(6) * 0.1, np.ones(6), 0.04)
    messages = [
        (T.JOINTS, T.joint_state_msg(j, [f"j{i}" for i in range(20)], [0.02, 0.02], np.arange(20.0))),
        (T.IMU, T.imu_msg(ImuReading(0.5, np.array([0.1, 0.2, 0.3]), np.array([0, 0, 9.81]), None))),
        (T.IMAGE, T.image_msg(None, 1.0)),
        (T.CAMERA_INFO, T.camera_info_msg(1.0, np.array([[462.1, 0, 320], [0, 462.1, 240], [0, 0, 1]]), 640, 480)),
        (T.LEG_CMD, T.array_msg(np.linspace(-30, 30, 12), ("legs", 12))),
        (T.BEHAVIOUR, T.diagnostic_msg(0.1, "behaviour", "tracking", {"e": np.array([0.1, -0.2, 1 / 3]), "lost": 0})),
        (T.CLOCK, T.clock_msg(12.345)),
        (T.FEATURES, T.features_msg(0.033, np.array([[320.25, 240.5], [1.0, 479.75]]))),
        (T.FEATURES, T.features_msg(0.066, None)),
        (T.MPC_TIME, {"data": 0.53}),
        (T.CONTACT_FORCES, T.array_msg(np.arange(12.0), ("feet", 4), ("xyz", 3))),
        (T.BODY_COMMAND, T.twist_msg(0.1, "world", [0.3, 0, 0], [0, 0, 0.2])),
    ]
    for topic, message in messages:
        msgtype = T.TYPES[topic]
        typed = ser.build(msgtype, message)
        plain = _as_dict(typed)
        assert ser.serialize(msgtype, typed) == mcap_bytes(ser, msgtype, plain), topic


def _as_dict(msg):
    if hasattr(msg, "__dataclass_fields__"):
        return {k: _as_dict(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(msg, np.ndarray):
        return bytes(msg) if msg.dtype == np.uint8 else msg.tolist()
    if isinstance(msg, list):
        return [_as_dict(m) for m in msg]
    return msg


def test_hand_computed_string():
    # header, uint32 length 3 (with the terminating NUL), "hi\0"
    assert serializer().serialize("std_msgs/msg/String", {"data": "hi"}) == bytes.fromhex("00010000 03000000 686900")


def test_hand_computed_clock():
    # builtin_interfaces/Time: int32 sec, uint32 nanosec
    data = serializer().serialize("rosgraph_msgs/msg/Clock", T.clock_msg(12.000000345))
    assert data == b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 345)


def test_hand_computed_float64_multi_array():
    # layout: empty dim sequence (uint32 0), data_offset (uint32 0); data: length 2 (uint32),
    # 4 bytes of padding (offset 12 -> 16, float64 aligns to 8), then the two doubles
    data = serializer().serialize("std_msgs/msg/Float64MultiArray", {"data": [1.0, -2.5]})
    assert data == bytes.fromhex("00010000 00000000 00000000 02000000 00000000") + struct.pack("<dd", 1.0, -2.5)


def test_hand_computed_vector3_stamped_alignment():
    # header: stamp (8), frame_id "ab" (4 + 3 = 7, offset 15), 1 byte of padding to 16, then 3 doubles
    data = serializer().serialize("geometry_msgs/msg/Vector3Stamped",
                                  {"header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "ab"},
                                   "vector": {"x": 1.0, "y": 2.0, "z": 3.0}})
    expect = b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 3) + b"ab\x00" + b"\x00" + struct.pack("<3d", 1, 2, 3)
    assert data == expect


def test_round_trip_is_exact_for_floats():
    ser = serializer()
    x = np.array([np.pi, -1e-300, 1 / 3, np.nextafter(1.0, 2.0)])
    msg = ser.deserialize(T.F64, ser.serialize(T.F64, T.array_msg(x, ("x", x.size))))
    assert np.array_equal(msg.data, x)


def test_type_hash_of_string_is_rmw_zenohs_published_one():
    # rmw_zenoh docs/design.md, key expression example of the chatter topic
    assert serializer().type_hash("std_msgs/msg/String") == \
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_humble_has_no_type_hash():
    with pytest.raises(ConfigError, match="Humble"):
        Serializer("ROS2_HUMBLE").type_hash("std_msgs/msg/String")


def test_dds_type_names():
    assert dds_type_name("std_msgs/msg/String") == "std_msgs::msg::dds_::String_"
    assert dds_type_name("sensor_msgs/msg/JointState") == "sensor_msgs::msg::dds_::JointState_"


def test_unknown_type_and_field_are_config_errors():
    ser = serializer()
    with pytest.raises(ConfigError, match="not in rosbags"):
        ser.serialize("my_msgs/msg/Custom", {})
    with pytest.raises(ConfigError, match="no field 'dat'"):
        ser.serialize("std_msgs/msg/String", {"dat": "x"})
    with pytest.raises(ConfigError, match="fixed array of 9"):
        ser.serialize("sensor_msgs/msg/Imu", {"orientation_covariance": [0.0] * 8})


def test_feature_points_cross_as_float32_pixels():
    ser = serializer()
    pixels = np.array([[320.123456789, 240.987654321], [639.999, 0.001]])
    msg = ser.deserialize(T.TYPES[T.FEATURES], ser.serialize(T.TYPES[T.FEATURES], T.features_msg(1.5, pixels)))
    frame = T.feature_frame(msg)
    assert frame.t == 1.5 and msg.header.frame_id == "camera_optical"
    np.testing.assert_allclose(frame.pixels, pixels, atol=6.2e-5)  # float32: 2^-14 px below 1024 px
    empty = ser.deserialize(T.TYPES[T.FEATURES], ser.serialize(T.TYPES[T.FEATURES], T.features_msg(1.5, None)))
    assert T.feature_frame(empty).pixels is None


def test_hand_computed_contact_forces_layout():
    # (offsets after the encapsulation header) layout.dim: 2 (uint32); "feet": length 5 with the NUL
    # (4..13), 3 bytes of padding, size 4, stride 12 (16..24); "xyz": length 4 (24..32), size 3,
    # stride 3 (..40); data_offset 0; data: length 12 (44..48), the doubles from 48 (aligned: no padding)
    data = serializer().serialize(T.F64, T.array_msg(np.arange(12.0), ("feet", 4), ("xyz", 3)))
    expect = (b"\x00\x01\x00\x00" + struct.pack("<I", 2) + struct.pack("<I", 5) + b"feet\x00" + b"\x00" * 3
              + struct.pack("<II", 4, 12) + struct.pack("<I", 4) + b"xyz\x00" + struct.pack("<II", 3, 3)
              + struct.pack("<I", 0) + struct.pack("<I", 12) + struct.pack("<12d", *range(12)))
    assert data == expect


@pytest.mark.parametrize("gripper", [None, 0.042])
def test_command_encoder_gives_the_bytes_of_the_command_messages(gripper):
    # the per-step fast path (layouts built once) against the dicts through the generic builder
    # and against mcap-ros2-support
    from quadtrack.experiments.recording.controller_topics import CommandEncoder, command_messages

    ser = serializer()
    legs, arm = np.linspace(-33.5, 33.5, 12), np.array([1e-300, -2.0, np.pi, 0.0, 5.5, -1 / 3])
    fast = CommandEncoder(ser).encode(legs, arm, gripper)
    for topic, message in command_messages(legs, arm, gripper).items():
        assert fast[topic] == ser.serialize(T.F64, message), topic
        assert fast[topic] == mcap_bytes(ser, T.F64, _as_dict(ser.build(T.F64, message))), topic
    assert ser.deserialize(T.F64, fast[T.GRIPPER_CMD]).data.tolist() == ([] if gripper is None else [gripper])


def test_warm_up_builds_the_coder_of_every_node_type_and_refuses_an_unknown_one():
    ser = serializer()
    ser.warm_up(T.TYPES.values())  # every topic's type encodes and decodes an empty message
    with pytest.raises(ConfigError, match="not in rosbags"):
        ser.warm_up(["no_msgs/msg/Nothing"])
