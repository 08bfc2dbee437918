"""The CDR bytes of the simulator's per-step sensors (``/joint_states``, ``/imu``, ``/clock``) from
one ``CdrTemplate`` per topic, built once: only the stamp and the values are written each step.

The simulator node publishes these three up to 700 times a second; serializing a ``JointState``
of 20 joints with ``rosbags`` costs about 50 us (it writes every name each time), writing the
values into the template a few us.  The bytes are those of
``serializer().serialize(type, topics.<topic>_msg(...))`` (``tests/test_ros2_sensor_encoder.py``),
which the golden-byte tests check against an independent serializer.
"""

from __future__ import annotations

import numpy as np

from quadtrack.experiments.recording.cdr_template import CdrTemplate
from quadtrack.ros2 import topics as T
from quadtrack.state import ImuReading, JointReading


class SensorEncoder:
    """Encodes the three per-step sensor messages of one robot.

    Args:
        ser: the serializer (``experiments.recording.ros_messages.Serializer``).
        joint_names: ``/joint_states``' names (legs, arm, fingers), fixed for the run.
    """

    def __init__(self, ser, joint_names: list[str]):
        n = len(joint_names)
        zero = JointReading(0.0, np.zeros(12), np.zeros(12), np.zeros(n - 14), np.zeros(n - 14), 0.0)
        joints = ser.build(T.TYPES[T.JOINTS], T.joint_state_msg(zero, joint_names, np.zeros(2), np.zeros(n)))
        imu = ser.build(T.TYPES[T.IMU], T.imu_msg(ImuReading(0.0, np.zeros(3), np.zeros(3), None)))
        self._joints = CdrTemplate(ser, T.TYPES[T.JOINTS], joints, ("header.stamp", "position", "velocity", "effort"))
        self._imu = CdrTemplate(ser, T.TYPES[T.IMU], imu, ("header.stamp", "orientation", "orientation_covariance",
                                                          "angular_velocity", "linear_acceleration"))
        self._clock = CdrTemplate(ser, T.TYPES[T.CLOCK], ser.build(T.TYPES[T.CLOCK], T.clock_msg(0.0)), ("clock",))

    def joint_state(self, j: JointReading, fingers, efforts) -> bytes:
        """``/joint_states`` of a reading (as ``topics.joint_state_msg``)."""
        position, velocity, effort = T.joint_arrays(j, np.asarray(fingers, float), efforts)
        return self._joints.encode({"header.stamp": T.ns(j.t), "position": position, "velocity": velocity,
                                    "effort": effort})

    def imu(self, imu: ImuReading) -> bytes:
        """``/imu`` of a reading (as ``topics.imu_msg``)."""
        q, covariance = T.imu_orientation(imu)
        return self._imu.encode({"header.stamp": T.ns(imu.t), "orientation": q, "orientation_covariance": covariance,
                                 "angular_velocity": imu.gyro, "linear_acceleration": imu.accel})

    def clock(self, t: float) -> bytes:
        """``/clock`` of simulated time ``t`` (s)."""
        return self._clock.encode({"clock": T.ns(t)})
