"""The simulator's sensor encoder gives the bytes of the serializer on ``ros2.topics``' messages."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from quadtrack.experiments.recording.ros_messages import serializer  # noqa: E402
from quadtrack.ros2 import topics as T  # noqa: E402
from quadtrack.ros2.sensor_encoder import SensorEncoder  # noqa: E402
from quadtrack.state import ImuReading, JointReading  # noqa: E402


def test_sensor_bytes_equal_the_serializers_of_the_topic_messages():
    ser, rng = serializer(), np.random.default_rng(3)
    names = [f"j{i}" for i in range(21)]  # 12 legs, a 7-dof arm, 2 fingers
    enc = SensorEncoder(ser, names)
    for t in (0.0, 0.001, 1.2345678, 61.000000001):  # each message reuses the last one's template
        j = JointReading(t, rng.normal(size=12), rng.normal(size=12), rng.normal(size=7), rng.normal(size=7), 0.0)
        fingers, efforts = rng.uniform(0, 0.04, 2), rng.normal(size=21)
        assert enc.joint_state(j, fingers, efforts) == ser.serialize(
            T.TYPES[T.JOINTS], T.joint_state_msg(j, names, fingers, efforts))
        for quat in (None, rng.normal(size=4)):
            imu = ImuReading(t, rng.normal(size=3), rng.normal(size=3), quat)
            assert enc.imu(imu) == ser.serialize(T.TYPES[T.IMU], T.imu_msg(imu))
        assert enc.clock(t) == ser.serialize(T.TYPES[T.CLOCK], T.clock_msg(t))
