"""The two transports on loopback: messages cross, nothing listens off the host, and a third
party subscribing with raw cyclonedds / zenoh calls decodes what the nodes send with rosbags."""

from __future__ import annotations

import os
import random
import time

import pytest

psutil = pytest.importorskip("psutil")
pytest.importorskip("rosbags")

from quadtrack.errors import ConfigError  # noqa: E402
from quadtrack.experiments.recording.ros_messages import serializer  # noqa: E402
from quadtrack.ros2.split_run import free_port  # noqa: E402
from quadtrack.ros2.transport import TransportConfig, open_transport  # noqa: E402

LOOPBACK = {"127.0.0.1", "::1"}
#: Cyclone DDS binds its unicast *receive* sockets to the wildcard address whatever its interface
#: configuration (ddsi_udp.c: RECV_UC binds to any); it advertises, sends and discovers on ``lo``
#: only.  docs/ros2.md says what that leaves open and how to close it (a host firewall rule).
DDS_WILDCARD_UDP = True


def _sockets() -> set:
    return {(c.type, c.laddr, c.raddr) for c in psutil.Process(os.getpid()).net_connections(kind="inet")}


def _sockets_ok(kind: str, before: set) -> list[str]:
    """The sockets opened since ``before`` that another host could reach."""
    bad = []
    for c in psutil.Process(os.getpid()).net_connections(kind="inet"):
        if (c.type, c.laddr, c.raddr) in before:
            continue  # another test's (a DDS domain lives as long as the process)
        ip = c.laddr.ip
        if ip in LOOPBACK:
            continue
        if kind == "dds" and DDS_WILDCARD_UDP and c.type == 2 and ip in ("0.0.0.0", "::") and not c.raddr:
            continue
        bad.append(f"{c.type} {c.status} {c.laddr} {c.raddr}")
    return bad


def _exchange(a, b, n: int = 5) -> list[str]:
    ser, got = serializer(), []
    b.subscribe("/chatter", "std_msgs/msg/String",
                lambda cdr, info: got.append(ser.deserialize("std_msgs/msg/String", cdr).data))
    pub = a.publisher("/chatter", "std_msgs/msg/String")
    deadline = time.monotonic() + 10
    k = 0
    while len(got) < n and time.monotonic() < deadline:  # until discovery has matched them
        pub.publish(ser.serialize("std_msgs/msg/String", {"data": f"m{k}"}))
        k += 1
        time.sleep(0.05)
    return got


@pytest.mark.system
def test_dds_round_trip_on_loopback():
    cfg = TransportConfig(kind="dds", domain_id=random.randint(1, 200))
    before = _sockets()
    with open_transport(cfg, "a") as a, open_transport(cfg, "b") as b:
        got = _exchange(a, b)
        assert len(got) >= 5 and all(m.startswith("m") for m in got)
        assert _sockets_ok("dds", before) == []


@pytest.mark.system
def test_zenoh_round_trip_on_loopback():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = TransportConfig(kind="zenoh", zenoh_mode="router", zenoh_listen=(endpoint,), zenoh_connect=())
    peer = TransportConfig(kind="zenoh", zenoh_mode="peer", zenoh_connect=(endpoint,))
    before = _sockets()
    with open_transport(router, "a") as a, open_transport(peer, "b") as b:
        got = _exchange(a, b)
        assert len(got) >= 5
        assert _sockets_ok("zenoh", before) == []


@pytest.mark.system
def test_raw_zenoh_third_party_decodes_with_rosbags():
    import zenoh
    from rosbags.typesys import Stores, get_typestore

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = TransportConfig(kind="zenoh", zenoh_mode="router", zenoh_listen=(endpoint,), zenoh_connect=())
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    store, got, tokens = get_typestore(Stores.ROS2_JAZZY), [], []
    with open_transport(router, "quadtrack_sim") as node:
        pub = node.publisher("/joint_states", "sensor_msgs/msg/JointState")
        with zenoh.open(conf) as raw:
            raw.declare_subscriber("0/joint_states/**", lambda s: got.append(
                (store.deserialize_cdr(s.payload.to_bytes(), "sensor_msgs/msg/JointState"), s.attachment)))
            raw.liveliness().declare_subscriber("@ros2_lv/**", lambda s: tokens.append(str(s.key_expr)), history=True)
            ser = serializer()
            deadline = time.monotonic() + 10
            while not got and time.monotonic() < deadline:
                pub.publish(ser.serialize("sensor_msgs/msg/JointState", {"name": ["a"], "position": [1.5]}))
                time.sleep(0.05)
    assert got and list(got[0][0].name) == ["a"] and got[0][0].position[0] == 1.5
    assert len(got[0][1].to_bytes()) == 33
    assert any("/MP/%/%/quadtrack_sim/%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_" in t for t in tokens)


@pytest.mark.system
def test_raw_cyclonedds_third_party_decodes_with_rosbags():
    from cyclonedds.core import Listener
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from rosbags.typesys import Stores, get_typestore

    from quadtrack.ros2.dds import idl_type

    cfg = TransportConfig(kind="dds", domain_id=random.randint(1, 200))
    store, got = get_typestore(Stores.ROS2_JAZZY), []
    with open_transport(cfg, "quadtrack_sim") as node:
        pub = node.publisher("/imu", "sensor_msgs/msg/Imu")
        # the third party: its own participant in the same domain, Cyclone's own decoding of the type
        # a ROS 2 node would declare, then rosbags on the re-encoded bytes
        participant = DomainParticipant(cfg.domain_id)
        imu_type = idl_type("sensor_msgs/msg/Imu")
        reader = DataReader(participant, Topic(participant, "rt/imu", imu_type),
                            listener=Listener(on_data_available=lambda r: got.extend(r.take(N=8))))
        ser = serializer()
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            pub.publish(ser.serialize("sensor_msgs/msg/Imu", {"angular_velocity": {"x": 0.25}}))
            time.sleep(0.05)
        del reader
    assert got and got[0].angular_velocity.x == 0.25  # Cyclone's own decoding
    msg = store.deserialize_cdr(got[0].serialize(use_version_2=False), "sensor_msgs/msg/Imu")
    assert msg.angular_velocity.x == 0.25


def test_a_lan_endpoint_needs_the_lan_option():
    """Default tier: the configuration alone, no socket opened."""
    with pytest.raises(ConfigError, match="127.0.0.1"):
        TransportConfig(kind="zenoh", zenoh_listen=("tcp/0.0.0.0:7447",))
    TransportConfig(kind="zenoh", lan=True, zenoh_listen=("tcp/0.0.0.0:7447",))


@pytest.mark.system
def test_a_raw_zenoh_third_party_decodes_every_message_of_a_split_run_and_no_socket_is_off_host():
    # both nodes of a 0.1 s run (features on /camera/features, the controller's topics), the
    # simulator the router; a raw zenoh client subscribed to everything decodes each message with
    # rosbags by the type named in its key
    from collections import Counter

    import zenoh
    from rosbags.typesys import Stores, get_typestore

    from quadtrack.experiments.run.config import resolve
    from quadtrack.ros2 import topics as T
    from quadtrack.ros2.split_run import run_on_threads

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = TransportConfig(kind="zenoh", zenoh_mode="router", zenoh_listen=(endpoint,), zenoh_connect=())
    peer = TransportConfig(kind="zenoh", zenoh_mode="peer", zenoh_connect=(endpoint,))
    config = resolve([{"duration": 0.1, "features": "ground-truth"}], "line-0.3")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")  # the third party's own sockets too
    store, got = get_typestore(Stores.ROS2_JAZZY), []
    before = _sockets()
    with open_transport(router, "quadtrack_sim") as sim_t, open_transport(peer, "quadtrack_control") as ctl_t:
        with zenoh.open(conf) as raw:
            raw.declare_subscriber("0/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
            _, sim = run_on_threads(config, sim_t, ctl_t)
            time.sleep(0.3)
            bad = _sockets_ok("zenoh", before)
    assert bad == []
    counts = Counter()
    for key, payload in got:
        dds_type = key.split("/")[-2]  # <domain>/<topic>/<pkg>::msg::dds_::<T>_/<hash>
        pkg, _, _, name = dds_type.split("::")
        topic = "/" + "/".join(key.split("/")[1:-2])
        assert T.TYPES[topic] == f"{pkg}/msg/{name[:-1]}", key
        store.deserialize_cdr(payload, T.TYPES[topic])
        counts[topic] += 1
    # the messages of the steps a loop is due on (sim.loop_clock): 100 steps and the last sensors
    from quadtrack.sim.loop_clock import step_exchange

    exchange, t, due = step_exchange(config.rates, 0.001), 0.0, Counter()
    for k in range(101):
        now = exchange.next(t)
        due["sensors"] += now.sensors
        due["commands"] += now.commands and k < 100
        due["camera"] += now.camera and k < 100
        t += 0.001
    assert counts[T.JOINTS] == counts[T.CLOCK] == due["sensors"] == 72 and counts[T.FEATURES] == 4
    assert counts[T.LEG_CMD] == counts[T.ARM_CMD] == due["commands"] and counts[T.GRIPPER_CMD] == due["camera"]
    ticks = int(sim.controller["servo_ticks"])
    assert ticks == 3 and all(counts[t] == ticks for t in T.INTERNAL_TOPICS)
    assert counts[T.LOOP] == 1 and T.IMAGE not in counts
