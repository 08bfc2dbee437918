"""The names of a robot's elements in its MuJoCo model (``robot.model``'s module docstring lists
what each must name); the world looks every element up through them, never by a fixed string."""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ModelError, require
from quadtrack.robot.description import LEG_NAMES

#: The leg joints of one leg, in order.
LEG_JOINTS: tuple[str, str, str] = ("hip", "thigh", "calf")


@dataclass(frozen=True)
class RobotNames:
    """The names of the robot's elements in its MuJoCo model (see the module docstring).

    The defaults are those of the built-in robots (``robot.mjcf``) with a 6-joint arm.
    """

    base_body: str = "base"
    imu_site: str = "imu"
    gyro_sensor: str = "imu_gyro"
    accelerometer_sensor: str = "imu_acc"
    orientation_sensor: str = "imu_quat"
    onboard_camera: str = "onboard"
    third_person_camera: str = "third_person"
    leg_joints: tuple[str, ...] = tuple(f"{leg}_{j}_joint" for leg in LEG_NAMES for j in LEG_JOINTS)
    leg_motors: tuple[str, ...] = tuple(f"{leg}_{j}_motor" for leg in LEG_NAMES for j in LEG_JOINTS)
    foot_geoms: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEG_NAMES)
    arm_base_body: str = "arm_base"
    arm_joints: tuple[str, ...] = tuple(f"arm_joint{i + 1}" for i in range(6))
    arm_motors: tuple[str, ...] = tuple(f"arm_joint{i + 1}_motor" for i in range(6))
    end_effector_site: str = "end_effector"
    gripper_joints: tuple[str, ...] = ("gripper_left", "gripper_right")
    gripper_servos: tuple[str, ...] = ("gripper_left_servo", "gripper_right_servo")
    position_sensors: tuple[str, ...] = ()
    velocity_sensors: tuple[str, ...] = ()
    arm_geom_group: int = 2

    def __post_init__(self) -> None:
        joints = self.joints
        # the built-in convention for the joint sensors: the joint's name with _pos / _vel
        if not self.position_sensors:
            object.__setattr__(self, "position_sensors", tuple(f"{j}_pos" for j in joints))
        if not self.velocity_sensors:
            object.__setattr__(self, "velocity_sensors", tuple(f"{j}_vel" for j in joints))
        for name, n in (("leg_joints", 12), ("leg_motors", 12), ("foot_geoms", 4)):
            require(len(getattr(self, name)) == n, ModelError,
                    f"robot names: {name} needs {n} names, got {len(getattr(self, name))}")
        require(1 <= len(self.gripper_joints) <= 2, ModelError,
                f"robot names: gripper_joints needs 1 or 2 names, got {len(self.gripper_joints)}")
        require(len(self.gripper_servos) == len(self.gripper_joints), ModelError,
                f"robot names: gripper_servos needs one servo per gripper joint ({len(self.gripper_joints)}), "
                f"got {len(self.gripper_servos)}")
        require(len(self.arm_motors) == len(self.arm_joints), ModelError,
                f"robot names: arm_motors needs one motor per arm joint ({len(self.arm_joints)}), "
                f"got {len(self.arm_motors)}")
        for name in ("position_sensors", "velocity_sensors"):
            require(len(getattr(self, name)) == len(joints), ModelError,
                    f"robot names: {name} needs one sensor per leg, arm and gripper joint ({len(joints)}), "
                    f"got {len(getattr(self, name))}")
        require(0 <= self.arm_geom_group <= 5, ModelError,
                f"robot names: arm_geom_group must lie in [0, 5] (MuJoCo's visual groups), got {self.arm_geom_group}")

    @property
    def joints(self) -> tuple[str, ...]:
        """Leg, arm and gripper joints, in the order of the joint sensors."""
        return (*self.leg_joints, *self.arm_joints, *self.gripper_joints)

    @classmethod
    def builtin(cls, arm_dof: int = 6) -> RobotNames:
        """The names the built-in robots use, for an arm of ``arm_dof`` joints."""
        return cls(arm_joints=tuple(f"arm_joint{i + 1}" for i in range(arm_dof)),
                   arm_motors=tuple(f"arm_joint{i + 1}_motor" for i in range(arm_dof)))
