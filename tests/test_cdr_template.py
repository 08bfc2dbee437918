"""CDR templates give the serializer's bytes, and read back what the serializer reads."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from quadtrack.experiments.recording.cdr_template import CdrTemplate  # noqa: E402
from quadtrack.experiments.recording.controller_topics import CommandEncoder, command_messages  # noqa: E402
from quadtrack.experiments.recording.ros_messages import serializer, stamp_ns  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402
from quadtrack.ros2.sensor_decoder import SensorDecoder  # noqa: E402
from quadtrack.state import ImuReading, JointReading  # noqa: E402

NAMES = [f"joint_{i}" for i in range(20)]  # 12 legs, a 6-dof arm, 2 fingers


def _joints(rng, t: float, names=NAMES) -> bytes:
    dof = len(names) - 14
    j = JointReading(t, rng.normal(size=12), rng.normal(size=12), rng.normal(size=dof), rng.normal(size=dof), 0.0)
    return serializer().serialize(T.TYPES[T.JOINTS], T.joint_state_msg(j, names, rng.uniform(0, 0.04, 2),
                                                                      rng.normal(size=len(names))))


def test_a_template_writes_the_serializers_bytes():
    ser, rng = serializer(), np.random.default_rng(5)
    msgtype = T.TYPES[T.JOINTS]
    tmpl = CdrTemplate(ser, msgtype, ser.deserialize(msgtype, _joints(rng, 0.0)),
                       ("header.stamp", "position", "velocity", "effort"))
    for t_ns in (0, 1, 999_999_999, 61_000_000_001, 2**31 * 10**9 - 1):
        msg = ser.deserialize(msgtype, _joints(rng, 0.0))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
        values = {"header.stamp": t_ns, "position": msg.position, "velocity": msg.velocity, "effort": msg.effort}
        assert tmpl.encode(values) == ser.serialize(msgtype, msg)
    with pytest.raises(Exception, match="values for a field of 20"):
        tmpl.encode({"position": np.zeros(19)})
    # the command arrays: every layout the torque loop sends, the empty gripper array included
    enc = CommandEncoder(ser)
    for dof in (6, 7):
        legs, arm = rng.normal(size=12), rng.normal(size=dof)
        for gripper in (None, 0.031):
            assert enc.encode(legs, arm, gripper) == {
                topic: ser.serialize(T.F64, m) for topic, m in command_messages(legs, arm, gripper).items()}


def test_a_template_reads_only_messages_of_its_layout():
    ser, rng = serializer(), np.random.default_rng(6)
    msgtype = T.TYPES[T.JOINTS]
    first = _joints(rng, 0.0)
    fields = ("header.stamp", "position", "velocity", "effort")
    tmpl = CdrTemplate(ser, msgtype, ser.deserialize(msgtype, first), fields)
    cdr = _joints(rng, 12.3456789)
    v, msg = tmpl.decode(cdr), ser.deserialize(msgtype, cdr)
    assert v["header.stamp"] == stamp_ns(msg.header.stamp) == 12_345_678_900
    assert np.array_equal(v["position"], msg.position) and np.array_equal(v["velocity"], msg.velocity)
    assert tmpl.decode(_joints(rng, 1.0, [f"joint-{i}" for i in range(20)])) is None  # other names, same sizes
    assert tmpl.decode(_joints(rng, 1.0, NAMES + ["extra"])) is None  # another length
    changed = bytearray(cdr)
    changed[tmpl.constant[1][0] + 5] ^= 1  # a byte of the names
    assert tmpl.decode(bytes(changed)) is None


def test_the_sensor_decoder_reads_what_the_serializer_reads():
    ser, rng = serializer(), np.random.default_rng(7)
    dec = SensorDecoder(ser, dof=6)
    for t in (0.0, 0.001, 0.0025, 7.25):
        cdr = _joints(rng, t)
        reading, t_ns = dec.joints(cdr)
        expected = T.joint_reading(ser.deserialize(T.TYPES[T.JOINTS], cdr), 6)
        assert t_ns == T.ns(t) and reading.t == expected.t
        for a, b in zip(reading, expected, strict=True):
            assert np.array_equal(a, b)
        for quat in (None, rng.normal(size=4)):
            imu_cdr = ser.serialize(T.TYPES[T.IMU], T.imu_msg(ImuReading(t, rng.normal(size=3), rng.normal(size=3),
                                                                          quat)))
            got, expected = dec.imu(imu_cdr)[0], T.imu_reading(ser.deserialize(T.TYPES[T.IMU], imu_cdr))
            assert got.t == expected.t and np.array_equal(got.gyro, expected.gyro)
            assert np.array_equal(got.accel, expected.accel)
            assert (got.quat is None and expected.quat is None) or np.array_equal(got.quat, expected.quat)
        assert dec.clock(ser.serialize(T.TYPES[T.CLOCK], T.clock_msg(t))) == T.ns(t)
    assert dec.by_template == 4 * (1 + 2 + 1) - 3  # all but each topic's first message
    # a sender whose padding bytes are not the serializer's (CDR leaves them unspecified): read by
    # the serializer, every time (a template would refuse each of its messages)
    imu = bytearray(ser.serialize(T.TYPES[T.IMU], T.imu_msg(ImuReading(1.0, np.ones(3), np.ones(3), None))))
    pad = dec.templates[T.IMU].slots["orientation"][0] - 1  # before the 8-aligned orientation
    assert imu[pad] == 0
    imu[pad] = 0xAB
    fresh = SensorDecoder(ser, dof=6)
    for _ in range(2):
        assert np.array_equal(fresh.imu(bytes(imu))[0].gyro, np.ones(3))
    assert fresh.templates[T.IMU] is None and fresh.by_template == 0
    # a sender whose messages differ beyond the template's fields: a few templates, then the serializer
    msgtype = T.TYPES[T.JOINTS]
    for k in range(6):
        msg = ser.deserialize(msgtype, _joints(rng, 0.001 * k))
        msg.header.frame_id = f"frame{k}"  # another frame each time
        assert fresh.joints(ser.serialize(msgtype, msg))[1] == T.ns(0.001 * k)
    assert fresh.built[T.JOINTS] == 3 and fresh.by_template == 0
