"""The Cyclone DDS types the DDS transport declares, built from rosbags' definitions: Cyclone's own
XCDR1 coder must write for them exactly the bytes of the project's serializer (so a ROS 2 node on
rmw_cyclonedds, which decodes with the type it expects, reads what the nodes send)."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from quadtrack.experiments.recording.ros_messages import serializer  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402
from quadtrack.ros2.dds import idl_type, participant_config  # noqa: E402
from quadtrack.ros2.transport import TransportConfig  # noqa: E402
from test_ros_messages import filled  # noqa: E402


def instance(msgtype: str, value: dict):
    """A Cyclone instance of the generated type holding ``value`` (nested dicts, lists)."""
    from rosbags.typesys.base import Nodetype

    ser = serializer()
    args = {}
    for name, (kind, detail) in ser.store.fielddefs[msgtype][1]:
        v = value[name]
        if kind == Nodetype.NAME:
            args[name] = instance(detail, v)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
            args[name] = [instance(detail[0][1], x) for x in v]
        else:
            args[name] = v
    return idl_type(msgtype)(**args)


@pytest.mark.parametrize("msgtype", sorted(set(T.TYPES.values()) - {"sensor_msgs/msg/Image"}) +
                         ["std_msgs/msg/String"])
def test_cyclone_xcdr1_equals_the_serializer(msgtype):
    ser = serializer()
    value = filled(ser.store, msgtype)
    ours = ser.serialize(msgtype, value)
    theirs = instance(msgtype, value).serialize(use_version_2=False)
    # Cyclone pads the stream to 4 bytes (and says so in the encapsulation options' low bits)
    assert theirs[4:len(ours)] == ours[4:]
    assert theirs[:2] == ours[:2] == b"\x00\x01"


def test_type_names_follow_ros2():
    assert idl_type("std_msgs/msg/String").__idl_typename__ == "std_msgs::msg::dds_::String_"


def test_loopback_configuration():
    xml = participant_config(TransportConfig())
    assert '<NetworkInterface name="lo"/>' in xml and "<AllowMulticast>false</AllowMulticast>" in xml
    assert '<Peer address="127.0.0.1"/>' in xml
    lan = participant_config(TransportConfig(lan=True, interface="eth0"))
    assert 'name="eth0"' in lan and "<AllowMulticast>true</AllowMulticast>" in lan
