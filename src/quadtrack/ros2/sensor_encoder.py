"""The CDR bytes of the simulator's per-step sensors (``/joint_states``, ``/imu``, ``/clock``) with
the serializer's typed messages built once and only their values renewed each step.

Building a message from the dict of ``ros2.topics`` (``Serializer.build``) costs about as much as
encoding it; the simulator node publishes these three up to 700 times a second, so each is built
once from ``topics``' own builders and then only its stamp and arrays change.  The bytes are those
of ``serializer().serialize(type, topics.<topic>_msg(...))`` (``tests/test_ros2_sensor_encoder.py``),
which the golden-byte tests check against an independent serializer.
"""

from __future__ import annotations

import numpy as np

from quadtrack.ros2 import topics as T
from quadtrack.state import ImuReading, JointReading


def _set_stamp(stamp, t: float) -> None:
    t_ns = T.ns(t)
    stamp.sec, stamp.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000


class SensorEncoder:
    """Encodes the three per-step sensor messages of one robot.

    Args:
        ser: the serializer (``experiments.recording.ros_messages.Serializer``).
        joint_names: ``/joint_states``' names (legs, arm, fingers), fixed for the run.
    """

    def __init__(self, ser, joint_names: list[str]):
        self.ser = ser
        n = len(joint_names)
        zero = JointReading(0.0, np.zeros(12), np.zeros(12), np.zeros(n - 14), np.zeros(n - 14), 0.0)
        self._joints = ser.build(T.TYPES[T.JOINTS], T.joint_state_msg(zero, joint_names, np.zeros(2), np.zeros(n)))
        self._imu = ser.build(T.TYPES[T.IMU], T.imu_msg(ImuReading(0.0, np.zeros(3), np.zeros(3), None)))
        self._clock = ser.build(T.TYPES[T.CLOCK], T.clock_msg(0.0))

    def _encode(self, topic: str, message) -> bytes:
        return bytes(self.ser.store.serialize_cdr(message, T.TYPES[topic]))

    def joint_state(self, j: JointReading, fingers, efforts) -> bytes:
        """``/joint_states`` of a reading (as ``topics.joint_state_msg``)."""
        m = self._joints
        _set_stamp(m.header.stamp, j.t)
        m.position, m.velocity, m.effort = T.joint_arrays(j, np.asarray(fingers, float), efforts)
        return self._encode(T.JOINTS, m)

    def imu(self, imu: ImuReading) -> bytes:
        """``/imu`` of a reading (as ``topics.imu_msg``)."""
        m = self._imu
        _set_stamp(m.header.stamp, imu.t)
        q, covariance = T.imu_orientation(imu)
        o, g, a = m.orientation, m.angular_velocity, m.linear_acceleration
        o.x, o.y, o.z, o.w = (float(v) for v in q)
        m.orientation_covariance = np.asarray(covariance, float)
        g.x, g.y, g.z = (float(v) for v in imu.gyro)
        a.x, a.y, a.z = (float(v) for v in imu.accel)
        return self._encode(T.IMU, m)

    def clock(self, t: float) -> bytes:
        """``/clock`` of simulated time ``t`` (s)."""
        _set_stamp(self._clock.clock, t)
        return self._encode(T.CLOCK, self._clock)
