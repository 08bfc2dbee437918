"""The robot as the controller node sees it over ROS 2: the ``Robot`` interface on topics.

``RemoteRobot`` is what ``experiments.run.dynamic_run.build_stack`` wires the controller stack to in
place of the in-process ``MujocoWorld``: readings come from ``/joint_states``, ``/imu`` and
``/camera/image_raw``, torques and the gripper go out as the three command arrays of
``ros2.topics``, and :meth:`step` is the lockstep of ``use_sim_time``: it publishes the commands of
this physics step and waits for the simulator's sensors of the next one (``/clock`` last).

Time: the simulator's clock is MuJoCo's, ``t_{k+1} = t_k + dt`` in float64; this class advances
its own time the same way and checks it against each ``/clock`` stamp (to the ns), so the
controller computes with bit-for-bit the times it would have in process.
"""

from __future__ import annotations

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.ros_messages import serializer, stamp_ns
from quadtrack.ros2 import topics as T
from quadtrack.ros2.inbox import Inbox
from quadtrack.sim.robot_interface import Robot
from quadtrack.state import CameraFrame, ImuReading, JointReading


class RemoteRobot(Robot):
    """Sensors and actuators of a robot (or simulator) node.

    Args:
        transport: the controller node's ``Transport``.
        desc: the robot's description (the controller's own model of it).
        dt: the simulator's physics step (s).  servo_every: physics steps per camera tick.
        timeout_s: how long a step waits for the simulator (s).
    """

    def __init__(self, transport, desc, dt: float, servo_every: int, timeout_s: float = 30.0):
        self.desc, self._dt, self.servo_every = desc, float(dt), int(servo_every)
        self.dof = desc.arm.dof
        self.inbox = Inbox(transport, {t: T.TYPES[t] for t in T.CONTROL_INPUTS}, timeout_s)
        self.publishers = {t: transport.publisher(t, T.TYPES[t]) for t in T.COMMAND_TOPICS}
        self.ser = serializer()
        self.k = 0
        self.t = 0.0
        self.tau_legs, self.tau_arm = np.zeros(12), np.zeros(self.dof)
        self.gripper: float | None = None  # None: no new gripper command
        self.imu: ImuReading | None = None
        self.joints: JointReading | None = None
        self.frame: CameraFrame | None = None
        self.exposures: dict[int, float] = {}  # stamp (ns) -> the simulator's float time of that step

    @property
    def dt(self) -> float:
        return self._dt

    def start(self, timeout_s: float = 900.0) -> None:
        """Wait for the simulator's first sensors (t = 0), up to ``timeout_s`` (a simulator starting
        on a loaded machine builds its world first)."""
        self._receive(timeout_s)

    def _receive(self, first_timeout_s: float | None = None) -> None:
        ib = self.inbox
        joints, imu = ib.take(T.JOINTS, first_timeout_s), ib.take(T.IMU)
        image = ib.take(T.IMAGE) if self.k % self.servo_every == 0 else None
        clock = ib.take(T.CLOCK)
        t_ns = T.ns(self.t)
        self.exposures[t_ns] = self.t
        for topic, stamp in ((T.CLOCK, clock.clock), (T.JOINTS, joints.header.stamp), (T.IMU, imu.header.stamp)):
            if stamp_ns(stamp) != t_ns:
                raise ConfigError(f"{topic} stamped {stamp_ns(stamp)} ns at step {self.k}, expected {t_ns} ns: "
                                  "the simulator's physics step differs from this controller's dt")
        j, i = T.joint_reading(joints, self.dof), T.imu_reading(imu)
        self.joints = j._replace(t=self.t)
        self.imu = i._replace(t=self.t)
        self.frame = None
        if image is not None:
            frame = T.camera_frame(image)
            if frame is not None:
                exposed = stamp_ns(image.header.stamp)
                self.frame = CameraFrame(self.exposures.get(exposed, exposed * 1e-9), frame.image)
        # exposures older than a few seconds are no longer delivered
        if len(self.exposures) > 20000:
            for key in sorted(self.exposures)[:10000]:
                del self.exposures[key]

    # ------------------------------------------------------------------ Robot interface
    def time(self) -> float:
        return self.t

    def read_imu(self) -> ImuReading:
        return self.imu

    def read_joints(self) -> JointReading:
        return self.joints

    def read_camera(self) -> CameraFrame | None:
        return self.frame

    def set_leg_torques(self, tau: np.ndarray) -> None:
        self.tau_legs = np.array(tau, float)

    def set_arm_torques(self, tau: np.ndarray) -> None:
        self.tau_arm = np.array(tau, float)

    def set_gripper(self, opening: float) -> None:
        self.gripper = float(opening)

    def step(self) -> None:
        """Publish this step's commands (held torques are sent again), then wait for the next step's
        sensors."""
        ser, pub = self.ser, self.publishers
        pub[T.LEG_CMD].publish(ser.serialize(T.F64, T.array_msg(self.tau_legs, "legs")))
        pub[T.ARM_CMD].publish(ser.serialize(T.F64, T.array_msg(self.tau_arm, "arm")))
        grip = [] if self.gripper is None else [self.gripper]
        pub[T.GRIPPER_CMD].publish(ser.serialize(T.F64, T.array_msg(grip, "gripper")))
        self.gripper = None
        self.k += 1
        self.t += self._dt  # as MuJoCo advances data.time
        self._receive()
