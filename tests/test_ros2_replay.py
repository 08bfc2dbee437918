"""A node's bag (``--bag``) and its replay into the controller (``quadtrack node control --from``):
both nodes in one process on the in-memory transport (no socket), the simulator's traffic tapped
into a bag; the replayed controller's commands equal the recorded ones; a bag that is not one
exits 2 with one line."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

from quadtrack.cli import main  # noqa: E402
from quadtrack.experiments.recording.ros_messages import serializer  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402


def _split_run(config, path):
    """The simulator node (its traffic tapped into the bag ``path``) and the controller node of
    ``config``, on two threads of this process over the in-memory transport; (controller report,
    simulator outcome)."""
    import json

    from quadtrack.experiments.run.config import to_dict
    from quadtrack.ros2.bag import BagTransport
    from quadtrack.ros2.memory_transport import MemoryTransport
    from quadtrack.ros2.split_run import run_on_threads

    bus: dict = {}
    sim_transport = BagTransport(MemoryTransport(bus, "sim"), path, json.dumps(to_dict(config)))
    try:
        return run_on_threads(config, sim_transport, MemoryTransport(bus, "control"))
    finally:
        sim_transport.close()


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """0.2 s of line-0.3, the simulator node's traffic in ``bag.mcap``."""
    from quadtrack.experiments.run.config import resolve

    path = tmp_path_factory.mktemp("bag") / "bag.mcap"
    report, sim = _split_run(resolve([{"duration": 0.2}], "line-0.3"), path)
    assert report["steps"] == 200 and sim.steps == 200
    return path


def test_features_on_their_topic_drive_the_controller_as_the_true_points_do_in_process(tmp_path):
    # features = ground-truth over ROS 2: the simulator publishes the true points on /camera/features
    # (float32 pixels) and renders nothing; the run is the in-process ablation's up to that rounding
    from quadtrack.experiments.run.config import resolve
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    config = resolve([{"duration": 0.5, "features": "ground-truth"}], "line-0.3")
    _, sim = _split_run(config, tmp_path / "features.mcap")
    log, _, _ = run_dynamic(config)
    split = sim.log.data
    assert len(split["t"]) == len(log.data["t"]) == 15
    np.testing.assert_array_equal(split["t"], log.data["t"])
    np.testing.assert_allclose(split["e"], log.data["e"], atol=1e-7)  # measured 1.5e-8
    np.testing.assert_allclose(split["v_B_cmd"], log.data["v_B_cmd"], atol=1e-5)  # 2.7e-6 of 1 m/s
    assert np.abs(split["e"]).max() > 1e-2  # a servo that moves
    messages = _messages(tmp_path / "features.mcap")
    assert T.IMAGE not in messages and len(messages[T.FEATURES]) == 16
    points = serializer().deserialize(T.TYPES[T.FEATURES], messages[T.FEATURES][3]).polygon.points
    assert len(points) == 4 and all(0 < p.x < 640 and 0 < p.y < 480 for p in points)


def _messages(path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        out: dict[str, list] = {}
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(message.data)
    return out


def test_the_bag_has_every_step_and_decodes_in_rosbags(bag):
    from rosbags.typesys import Stores, get_typestore

    from quadtrack.sim.loop_clock import step_exchange
    from quadtrack.sim.rates import Rates

    messages = _messages(bag)
    # the sensors of the steps a loop reads them on, of 201 steps (the last one's too: the
    # controller's last step waits for it), the commands of the torque and servo ticks of 200, the
    # gripper's and an image each camera tick (33 steps)
    exchange, t, ticks = step_exchange(Rates(), 0.001), 0.0, []
    for _ in range(201):
        ticks.append((t, exchange.next(t)))
        t += 0.001
    sensor_times = [t for t, x in ticks if x.sensors]
    assert len(sensor_times) == 142 and sum(x.commands for _, x in ticks[:200]) == 103
    assert {t: len(messages[t]) for t in (T.CLOCK, T.JOINTS, T.IMU)} == dict.fromkeys((T.CLOCK, T.JOINTS, T.IMU), 142)
    assert len(messages[T.IMAGE]) == len(messages[T.GRIPPER_CMD]) == 7
    assert len(messages[T.LEG_CMD]) == len(messages[T.ARM_CMD]) == 103
    store = get_typestore(Stores.ROS2_JAZZY)
    for topic, items in messages.items():
        for data in items:
            store.deserialize_cdr(data, T.TYPES[topic])
    clock = [store.deserialize_cdr(d, T.TYPES[T.CLOCK]).clock for d in messages[T.CLOCK]]
    assert [c.sec * 10**9 + c.nanosec for c in clock] == [T.ns(t) for t in sensor_times]


def test_replay_gives_the_recorded_commands(bag, capsys):
    import json

    assert main(["node", "control", "--from", str(bag)]) == 0
    report = json.loads(capsys.readouterr().out)["replay"]
    assert report["match"] and report["max_abs_diff"] == 0.0  # bit for bit on the machine that recorded
    counts = {topic: (v["compared"], v["recorded"]) for topic, v in report["topics"].items()}
    assert counts == {T.LEG_CMD: (103, 103), T.ARM_CMD: (103, 103), T.GRIPPER_CMD: (7, 7)}  # torque, servo ticks


def test_replay_finds_a_changed_command(bag, tmp_path, capsys):
    import json

    from mcap.reader import make_reader
    from mcap.writer import Writer

    # the bag with one leg torque of step 100 raised by 1e-3 N m
    ser, out = serializer(), tmp_path / "changed.mcap"
    with open(bag, "rb") as f, open(out, "wb") as g:
        reader, writer = make_reader(f), Writer(g)
        writer.start(profile="ros2", library="test")
        for m in reader.iter_metadata():
            writer.add_metadata(m.name, dict(m.metadata))
        schemas, channels, k = {}, {}, 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, "cdr", schemas[schema.id])
            data = message.data
            if channel.topic == T.LEG_CMD:
                if k == 100:
                    msg = ser.deserialize(T.F64, data)
                    data = ser.serialize(T.F64, T.array_msg(msg.data + np.eye(12)[3] * 1e-3, ("legs", 12)))
                k += 1
            writer.add_message(channels[channel.id], log_time=message.log_time, data=data,
                               publish_time=message.publish_time)
        writer.finish()
    assert main(["node", "control", "--from", str(out)]) == 1
    report = json.loads(capsys.readouterr().out)["replay"]
    assert not report["match"] and report["max_abs_diff"] == pytest.approx(1e-3, rel=1e-6)


def _bag_with(path, topics, config: bool):
    from mcap.writer import Writer

    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        if config:
            writer.add_metadata("config", {"config_json": '{"scenario": "line-0.3"}'})
        ser = serializer()
        for topic in topics:
            schema = writer.register_schema(T.TYPES[topic], "ros2msg", ser.msgdef(T.TYPES[topic]).encode())
            channel = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channel, log_time=0, data=ser.serialize(T.TYPES[topic], {}), publish_time=0)
        writer.finish()
    return path


@pytest.mark.parametrize("make, match", [
    (lambda p: _bag_with(p, (T.JOINTS, T.IMU), True), "no /clock, /camera/image_raw, /leg_effort_controller"),
    (lambda p: _bag_with(p, (*T.CONTROL_INPUTS, *T.COMMAND_TOPICS), False), "no config metadata"),
    (lambda p: p.write_bytes(b"not an mcap") and p, "not a readable MCAP file"),
    (lambda p: p, "no such file"),
])
def test_a_bag_without_what_a_replay_needs_exits_2_with_one_line(make, match, tmp_path, capsys):
    path = make(tmp_path / "x.mcap")
    assert main(["node", "control", "--from", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1, err


def test_a_runs_recording_is_not_a_bag(tmp_path, capsys):
    # recording.mcap has the controller's topics at 30 Hz but no /clock, no raw images
    from quadtrack.experiments.recording.mcap_writer import TOPICS

    topics = [t for t in TOPICS if t in T.TYPES]
    _bag_with(tmp_path / "recording.mcap", topics, True)
    assert main(["node", "control", "--from", str(tmp_path / "recording.mcap")]) == 2
    assert "no /clock, /camera/image_raw" in capsys.readouterr().err
