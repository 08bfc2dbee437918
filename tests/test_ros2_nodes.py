"""The nodes' pieces that need no middleware (an in-memory transport stands in), and the split run
against the in-process run (``system``: two processes and sockets)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

pytest.importorskip("rosbags")

from quadtrack.errors import ConfigError  # noqa: E402
from quadtrack.experiments.recording.ros_messages import serializer  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402
from quadtrack.ros2.inbox import LinkTimeout  # noqa: E402
from quadtrack.ros2.memory_transport import MemoryTransport  # noqa: E402
from quadtrack.ros2.remote_robot import RemoteRobot  # noqa: E402
from quadtrack.ros2.transport import TransportConfig  # noqa: E402
from quadtrack.state import ImuReading, JointReading  # noqa: E402


class _Desc:
    class arm:  # noqa: N801 - stands for RobotDescription.arm
        dof = 6


def _sensors(bus, t: float, with_image: bool, stamp_t: float | None = None, q_legs: float | None = None):
    ser, stamp = serializer(), t if stamp_t is None else stamp_t
    q = np.arange(12.0) if q_legs is None else np.full(12, q_legs)
    j = JointReading(stamp, q, -np.arange(12.0), np.ones(6), np.zeros(6), 0.0)
    pub = MemoryTransport(bus)
    pub.publisher(T.JOINTS, "").publish(ser.serialize(T.TYPES[T.JOINTS], T.joint_state_msg(
        j, [f"j{i}" for i in range(20)], [0.01, 0.015], np.zeros(20))))
    pub.publisher(T.IMU, "").publish(ser.serialize(T.TYPES[T.IMU], T.imu_msg(
        ImuReading(stamp, np.array([0.1, 0, 0]), np.array([0, 0, 9.8]), np.array([1.0, 0, 0, 0])))))
    if with_image:
        pub.publisher(T.IMAGE, "").publish(ser.serialize(T.TYPES[T.IMAGE], T.image_msg(None, t)))
    pub.publisher(T.CLOCK, "").publish(ser.serialize(T.TYPES[T.CLOCK], T.clock_msg(stamp)))


def test_remote_robot_reads_sends_and_keeps_the_simulators_time():
    bus, ser, sent = {}, serializer(), {}
    for topic in T.COMMAND_TOPICS:
        bus[topic] = [lambda cdr, info, topic=topic: sent.setdefault(topic, []).append(
            ser.deserialize(T.F64, cdr).data.copy())]
    robot = RemoteRobot(MemoryTransport(bus), _Desc, dt=0.001, servo_every=2, timeout_s=0.2)
    _sensors(bus, 0.0, with_image=True)
    robot.start()
    j, imu = robot.read_joints(), robot.read_imu()
    assert np.array_equal(j.q_legs, np.arange(12.0)) and j.gripper_opening == pytest.approx(0.025)
    assert imu.quat is not None and np.array_equal(imu.gyro, [0.1, 0, 0])
    assert robot.read_camera() is None  # a 0 x 0 image: no new frame
    robot.set_leg_torques(np.full(12, 2.0))
    robot.set_gripper(0.03)
    _sensors(bus, 0.001, with_image=False)  # step 1 is no camera tick
    robot.step()
    assert robot.time() == 0.0 + 0.001
    assert np.array_equal(sent[T.LEG_CMD][0], np.full(12, 2.0)) and np.array_equal(sent[T.GRIPPER_CMD][0], [0.03])
    _sensors(bus, 0.001 + 0.001, with_image=True)
    robot.step()  # step 1: held torques are sent again; the gripper's command only on servo ticks
    assert np.array_equal(sent[T.LEG_CMD][1], np.full(12, 2.0)) and len(sent[T.GRIPPER_CMD]) == 1
    _sensors(bus, 0.001 + 0.001 + 0.001, with_image=False)
    robot.step()  # step 2, a servo tick: the gripper's array again, empty (hold) when none is new
    assert len(sent[T.LEG_CMD]) == 3 and len(sent[T.GRIPPER_CMD]) == 2 and sent[T.GRIPPER_CMD][1].size == 0


def test_remote_robot_exchanges_only_on_the_steps_a_loop_is_due():
    # default rates at 1 kHz: step 1 (t = 1 ms) runs no loop (torques at 0, 2 ms; estimator at 0,
    # 2.5 -> 3 ms; servo every 33 steps): no sensors are waited for and no command is sent there
    from quadtrack.sim.loop_clock import step_exchange
    from quadtrack.sim.rates import Rates

    bus, sent = {}, {}
    for topic in T.COMMAND_TOPICS:
        bus[topic] = [lambda cdr, info, topic=topic: sent.setdefault(topic, []).append(cdr)]
    robot = RemoteRobot(MemoryTransport(bus), _Desc, dt=0.001, servo_every=33, timeout_s=0.05,
                        exchange=step_exchange(Rates(), 0.001))
    _sensors(bus, 0.0, with_image=True)
    robot.start()
    robot.step()  # step 0's commands (a servo tick: the gripper's too); step 1 needs no sensors
    assert [len(sent[t]) for t in T.COMMAND_TOPICS] == [1, 1, 1]
    _sensors(bus, 0.001 + 0.001, with_image=False)
    robot.step()  # step 1 sends nothing, then step 2 (a torque tick) reads its sensors
    assert robot.k == 2 and [len(sent[t]) for t in T.COMMAND_TOPICS] == [1, 1, 1]
    with pytest.raises(LinkTimeout, match="/joint_states"):
        robot.step()  # step 2's torques; step 3 (the estimator's) waits for sensors that never come
    assert [len(sent[t]) for t in T.COMMAND_TOPICS] == [2, 2, 1]


@pytest.mark.parametrize("realtime, servo_every, stale_steps", [
    (True, 33, (2, 3, 4, 5, 6)),  # each of them has a later torque tick queued
    (True, 4, (2, 3, 5, 6)),  # step 4, a servo tick, is never dropped: the servo integrates its period
    (False, 33, ()),  # on the simulator's clock every step's sensors are used, in order
])
def test_a_controller_behind_the_wall_clock_takes_the_newest_sensors(realtime, servo_every, stale_steps):
    from quadtrack.ros2.control_node import _TimedRobot
    from quadtrack.sim.loop_clock import StepExchange
    from quadtrack.sim.rates import Rates

    bus, ser, sent = {}, serializer(), []
    bus[T.LEG_CMD] = [lambda cdr, info: sent.append(ser.deserialize(T.F64, cdr).data[0])]
    robot = _TimedRobot(MemoryTransport(bus), _Desc, dt=0.001, servo_every=servo_every, timeout_s=0.2,
                        exchange=StepExchange(Rates.torque_hz, Rates.estimator_hz, servo_every), realtime=realtime,
                        torque_period=0.002)
    times = [0.0]
    for _ in range(8):
        times.append(times[-1] + 0.001)  # the simulator's float times
    _sensors(bus, 0.0, with_image=True, q_legs=0.0)
    robot.start()
    # the controller was busy: the sensors of steps 2 to 8 are all queued (default rates: torque
    # ticks at 2, 4, 6, 8 ms, the estimator at 3, 5, 8 ms; steps 1 and 7 carry none)
    for k in (2, 3, 4, 5, 6, 8):
        _sensors(bus, times[k], with_image=k % servo_every == 0, q_legs=float(k))
    robot.set_leg_torques(np.full(12, 7.0))
    seen = {}
    while robot.k < 8:
        robot.step()
        if robot.now.sensors:
            seen[robot.k] = "dropped" if robot.stale else robot.read_joints().q_legs[0]
    assert seen == {k: "dropped" if k in stale_steps else float(k) for k in (2, 3, 4, 5, 6, 8)}
    assert robot.dropped_steps == len(stale_steps) and robot.inbox.queued(T.CLOCK) == 0
    # the estimator's next update integrates from the last one taken: its stamps are the simulator's
    assert robot.read_imu().t == times[8] and robot.read_joints().t == times[8]
    # a dropped torque tick is a deadline miss, with no compute of its own; the held commands are
    # sent for it, so that the simulator, which takes one command set per command step, stays in step
    dropped_ticks = sum(k in (2, 4, 6) for k in stale_steps)
    assert robot.dropped_torque_ticks == dropped_ticks and robot.misses >= dropped_ticks
    assert robot.torque_ticks == 4 and len(robot.compute_s) == 4 - dropped_ticks
    assert sent == [7.0] * 4  # steps 0, 2, 4, 6 (step 8's are not sent yet)


def test_remote_robot_refuses_another_clock():
    bus = {}
    robot = RemoteRobot(MemoryTransport(bus), _Desc, dt=0.001, servo_every=1, timeout_s=0.2)
    _sensors(bus, 0.0, with_image=True, stamp_t=0.002)
    with pytest.raises(ConfigError, match="physics step"):
        robot.start()


def test_a_missing_simulator_times_out():
    robot = RemoteRobot(MemoryTransport({}), _Desc, dt=0.001, servo_every=1, timeout_s=0.05)
    with pytest.raises(LinkTimeout, match="/joint_states"):
        robot.start(timeout_s=0.05)


def test_what_the_nodes_cannot_run_is_a_config_error():
    from quadtrack.experiments.run.config import resolve
    from quadtrack.ros2.control_node import check_node_config

    base = resolve([{"duration": 1.0}], "line-0.3")
    check_node_config(base)
    for change, field in ((dict(world="kinematic"), "world"), (dict(grasp=True), "grasp")):
        with pytest.raises(ConfigError, match=field):
            check_node_config(dataclasses.replace(base, **change))


def test_zenoh_session_stays_on_loopback_by_default():
    from quadtrack.ros2.zenoh_transport import session_config

    conf = session_config(TransportConfig(kind="zenoh"))
    assert conf["scouting/multicast/enabled"] is False and conf["scouting/gossip/enabled"] is False
    assert all(e.startswith("tcp/127.0.0.1:") for e in conf["listen/endpoints"] + conf["connect/endpoints"])
    router = session_config(TransportConfig(kind="zenoh", zenoh_mode="router", zenoh_connect=()))
    assert router["listen/endpoints"] == ["tcp/127.0.0.1:7447"]


def test_transport_settings_are_checked():
    with pytest.raises(ConfigError, match="127.0.0.1"):
        TransportConfig(kind="zenoh", zenoh_listen=("tcp/0.0.0.0:7447",))
    with pytest.raises(ConfigError, match="transport"):
        TransportConfig(kind="fastdds")
    TransportConfig(kind="zenoh", lan=True, zenoh_listen=("tcp/0.0.0.0:7447",))


@pytest.mark.system
@pytest.mark.closed_loop
@pytest.mark.parametrize("via", ["dds", "zenoh"])
def test_split_run_is_the_in_process_run(tmp_path, via):
    pytest.importorskip("cyclonedds" if via == "dds" else "zenoh")
    from quadtrack.cli.run import CONTROL_NODE
    from quadtrack.experiments.run.config import resolve
    from quadtrack.experiments.run.run_scenario import execute
    from quadtrack.ros2.split_run import simulator_via

    config = resolve([{"duration": 0.5}], "line-0.3")
    inproc = execute(config, tmp_path / "a", plots=False)
    split = execute(config, tmp_path / "b", plots=False, simulator=simulator_via(via, CONTROL_NODE))
    a, b = np.load(tmp_path / "a" / "log.npz"), np.load(tmp_path / "b" / "log.npz")
    assert len(a["t"]) == len(b["t"]) == 15
    for name in a.files:
        if name in b.files:
            assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert split["ee_target_distance_mean_m"] == inproc["ee_target_distance_mean_m"]
    # the sensors of the steps a loop reads them on (of 501: the last one's too)
    from quadtrack.sim.loop_clock import step_exchange

    exchange, t, sensor_steps = step_exchange(config.rates, 0.001), 0.0, 0
    for _ in range(501):
        sensor_steps += exchange.next(t).sensors
        t += 0.001
    assert split["latency_ms"]["/joint_states"]["messages"] == sensor_steps == 355
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["via"] == via


def test_a_driver_on_the_wall_clock_takes_the_newest_command_and_drops_the_late_ones():
    import time

    from quadtrack.ros2.inbox import Inbox

    bus, ser = {}, serializer()
    inbox = Inbox(MemoryTransport(bus), {T.LEG_CMD: T.F64})
    send = MemoryTransport(bus).publisher(T.LEG_CMD, T.F64).publish
    past = time.perf_counter()  # a deadline already passed: nothing is waited for
    assert inbox.take_newest(T.LEG_CMD, 1, past) is None  # the command of step 1 has not come
    for v in (1.0, 2.0):  # step 1's command, late, and step 2's
        send(ser.serialize(T.F64, T.array_msg(np.full(12, v), ("legs", 12))))
    assert np.array_equal(inbox.take_newest(T.LEG_CMD, 2, past).data, np.full(12, 2.0))
    assert inbox.take_newest(T.LEG_CMD, 3, past) is None  # step 1's was dropped, not kept for step 3
    send(ser.serialize(T.F64, T.array_msg(np.full(12, 3.0), ("legs", 12))))
    assert inbox.take(T.LEG_CMD).data[0] == 3.0 and inbox.last_arrival[T.LEG_CMD] >= past


@pytest.mark.system
def test_the_realtime_simulator_keeps_the_wall_clock():
    # both nodes on threads of this process (in-memory transport), on the wall clock: 1 s of
    # simulated time takes about 1 s, and the controller keeps up by dropping stale sensors
    import time

    from quadtrack.experiments.run.config import resolve
    from quadtrack.ros2.split_run import run_on_threads

    config = resolve([{"duration": 1.0, "features": "ground-truth"}], "line-0.3")
    bus: dict = {}
    start = time.perf_counter()
    report, sim = run_on_threads(config, MemoryTransport(bus, "sim"), MemoryTransport(bus, "control"), realtime=True)
    assert sim.steps == report["steps"] == 1000 and report["torque_ticks"] == 500
    # the clock's origin is the first step's commands: the other 999 steps each start at their slot
    # (never ahead of its slots; how far behind depends on the machine's load: 1.0 s quiet, 1.5 s in CI)
    assert 0.999 <= sim.wall_s < 3.0 and time.perf_counter() - start > sim.wall_s
    # whether the controller keeps up depends on the machine (docs/ros2.md: on 2 loaded cores it
    # does not, and the robot can fall): the late steps are counted among the steps that take commands
    # (torque and servo ticks: about 515 a second at the default rates, sim.loop_clock)
    assert 500 <= sim.command_steps <= 530 and 0 <= sim.late_command_steps <= sim.command_steps
    # a controller behind takes the newest sensors (remote_robot): a dropped torque tick is a miss
    # (counted, never hidden), and the controller ends with the simulator instead of working off a
    # queue of stale steps after it (0.01 to 0.15 s after it, measured under load 5 to 8)
    assert report["dropped_torque_ticks"] <= report["deadline_misses"] <= report["torque_ticks"]
    assert report["dropped_sensor_steps"] >= report["dropped_torque_ticks"]
    assert report["wall_s"] < sim.wall_s + 0.5
