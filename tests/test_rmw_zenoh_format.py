"""rmw_zenoh's wire format against its published examples (rmw_zenoh_cpp docs/design.md, the
version with the 33-byte attachment, rmw_zenoh >= 0.6.0) and against zenoh-ext's own serializer
(eclipse-zenoh's ``zenoh.ext.z_serialize``, which rmw_zenoh_cpp's ``zenoh::ext::Serializer``
mirrors)."""

from __future__ import annotations

import struct

import pytest

from quadtrack.errors import ConfigError
from quadtrack.ros2.rmw_zenoh_format import (
    ATTACHMENT_SIZE,
    BEST_EFFORT,
    TRANSIENT_LOCAL,
    Attachment,
    NodeId,
    Qos,
    entity_token,
    mangle,
    node_token,
    topic_key,
)

STRING = "std_msgs::msg::dds_::String_"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_topic_key_is_design_mds_example():
    assert topic_key(0, "/chatter", STRING, STRING_HASH) == f"0/chatter/{STRING}/{STRING_HASH}"
    assert topic_key(0, "/robot1/chatter", STRING, STRING_HASH) == f"0/robot1/chatter/{STRING}/{STRING_HASH}"


def test_node_token_is_design_mds_listener():
    assert node_token(NodeId(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener")) == \
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"


def test_publisher_token_is_design_mds_talker():
    token = entity_token(NodeId(2, "8b20917502ee955ac4476e0266340d5c", 0, "talker"), 10, "MP", "/chatter", STRING,
                         STRING_HASH, Qos(depth=7))
    assert token == ("@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
                     f"{STRING}/{STRING_HASH}/::,7:,:,:,,")


def test_subscription_token_is_design_mds_listener():
    token = entity_token(NodeId(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener"), 10, "MS", "chatter", STRING,
                         STRING_HASH, Qos(depth=10))
    assert token.endswith(f"/MS/%/%/listener/%chatter/{STRING}/{STRING_HASH}/::,10:,:,:,,")


def test_qos_leaves_defaults_empty():
    # rmw_zenoh's defaults: reliable, volatile, keep last 42 -> every field empty
    assert Qos(depth=42).keyexpr() == "::,:,:,:,,"
    # rmw/types.h: best effort = 2, transient local = 1
    assert Qos(reliability=BEST_EFFORT, durability=TRANSIENT_LOCAL, depth=5).keyexpr() == "2:1:,5:,:,:,,"


def test_mangle():
    assert mangle("/robot1/chatter") == "%robot1%chatter"
    assert mangle("") == "%"


def test_attachment_layout_by_hand():
    gid = bytes(range(16))
    data = Attachment(1, 1_700_000_000_123_456_789, gid).encode()
    assert len(data) == ATTACHMENT_SIZE == 33
    assert data[:8] == (1).to_bytes(8, "little")
    assert data[8:16] == struct.pack("<q", 1_700_000_000_123_456_789)
    assert data[16] == 16 and data[17:] == gid
    assert Attachment.decode(data) == Attachment(1, 1_700_000_000_123_456_789, gid)


def test_attachment_equals_zenoh_ext_serialization():
    ext = pytest.importorskip("zenoh.ext")
    gid = bytes(range(100, 116))
    # int64, int64, then the 16-byte array as zenoh-ext writes a sequence (LEB128 length, elements)
    oracle = ext.z_serialize((ext.Int64(42), ext.Int64(-5), gid)).to_bytes()
    assert Attachment(42, -5, gid).encode() == oracle


def test_old_string_keyed_attachment_is_refused():
    old = b"\x0fsequence_number\x011"  # anything that is not the 33-byte layout
    with pytest.raises(ConfigError, match="33 bytes"):
        Attachment.decode(old)
    with pytest.raises(ConfigError, match="16 bytes"):
        Attachment(1, 2, b"short").encode()


def test_bad_names_and_kinds():
    with pytest.raises(ConfigError, match="topic"):
        topic_key(0, "/", STRING, STRING_HASH)
    with pytest.raises(ConfigError, match="entity kind"):
        entity_token(NodeId(0, "z", 0, "n"), 1, "XX", "/t", STRING, STRING_HASH, Qos())
