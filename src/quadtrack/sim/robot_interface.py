"""The robot as the controller sees it: sensors in, torques out.

The MuJoCo world implements :class:`Robot`; a hardware driver could replace it.  Nothing here
exposes ground truth — that is :class:`quadtrack.sim.mujoco_world.GroundTruth`, for metrics and
explicitly named ablations only.

The readings it delivers are the plain types of :mod:`quadtrack.state` (joint order there).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from quadtrack.state import CameraFrame, ImuReading, JointReading


class Robot(ABC):
    """Sensors and actuators of the quadruped manipulator."""

    @abstractmethod
    def time(self) -> float:
        """Current time (s)."""

    @abstractmethod
    def read_imu(self) -> ImuReading:
        """The latest IMU sample."""

    @abstractmethod
    def read_joints(self) -> JointReading:
        """The latest joint encoder sample."""

    @abstractmethod
    def read_camera(self) -> CameraFrame | None:
        """The newest onboard image that has arrived, or None when none has (latency, drop)."""

    @abstractmethod
    def set_leg_torques(self, tau: np.ndarray) -> None:
        """Command leg joint torques (N m), (12,); clipped to the actuator limits."""

    @abstractmethod
    def set_arm_torques(self, tau: np.ndarray) -> None:
        """Command arm joint torques (N m), (dof,); clipped to the actuator limits."""

    @abstractmethod
    def set_gripper(self, opening: float) -> None:
        """Command the distance between the fingers (m); 0 closes the gripper."""

    @property
    def stale(self) -> bool:
        """Whether this step's readings were dropped for newer ones: a robot on the wall clock whose
        controller is behind (``ros2.remote_robot``); the runner then skips the step's loops and
        the held commands act.  A simulator in process is never behind."""
        return False

    def after_commands(self, fn) -> bool:
        """Whether this robot runs ``fn()`` itself once this step's commands are out (a robot on the
        wall clock, for work that would delay a torque tick's deadline); False: the caller runs it now."""
        return False
