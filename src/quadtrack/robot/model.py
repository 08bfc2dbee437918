"""A robot the simulator can run: its description, the names in its MuJoCo model, its MjSpec.

:class:`RobotModel` is what selecting a robot (``--robot NAME`` or ``--robot FILE.yaml``) gives.
The world (``sim.mujoco_world``) looks up every body, joint, site, camera, actuator and sensor of
the robot through :class:`RobotNames` (``robot.robot_names``), never by a fixed string, and the controller's models come
from :attr:`RobotModel.description` alone.

What a record must provide (a built-in robot in ``robot.catalog``, or a user's MJCF and its mapping
file, ``robot.mapping.load_robot_file``):

* ``description``: a :class:`~quadtrack.robot.description.RobotDescription` that the controller's
  models are built from (leg lengths, masses and inertias, the arm's DH chain with its ready and
  folded poses, camera intrinsics and mount, nominal height, torque limits).  For a user's MJCF it
  must describe that file's robot (the controller never reads the simulator's model).
* ``build_spec(description)``: a fresh ``mujoco.MjSpec`` of the robot alone (no ground, light or
  target), with ``compiler.angle = radian``, whose root body is the floating base with a free joint
  as its first joint, and which contains every name in ``names``:

  - ``base_body`` (the free body; the body frame B), ``imu_site`` on it with the sensors
    ``gyro_sensor`` (gyro), ``accelerometer_sensor`` (accelerometer) and ``orientation_sensor``
    (framequat of the IMU site); cameras ``onboard_camera`` (the camera of ``description.camera``,
    fixed on the base) and ``third_person_camera`` (for videos; any pose);
  - ``leg_joints``: 12 hinges in the order FR, FL, RR, RL x (hip abduction, thigh, calf), with the
    signs and zeros of :class:`~quadtrack.robot.description.LegDescription`; ``leg_motors``: one
    torque motor (N m, gear 1, ctrlrange the torque limit) per leg joint, same order;
    ``foot_geoms``: the 4 foot spheres (FR, FL, RR, RL), the only leg geoms meant to touch the ground;
  - ``arm_base_body`` (frame S of the DH chain), ``arm_joints`` (dof hinges whose angle is the DH
    joint variable q), ``arm_motors`` (torque motors, same order), ``end_effector_site`` (DH frame E);
  - ``gripper_joints`` (one or two finger joints, hinge or slide; the built-in's: left, right finger
    slides, m, 0 = closed; ``robot.gripper``) and ``gripper_servos`` (a position actuator on each);
  - ``position_sensors`` / ``velocity_sensors``: jointpos / jointvel sensors of the leg, arm and
    gripper joints, in that order (12 + dof + gripper joints each);
  - geoms of the arm and gripper in visual group ``arm_geom_group`` (so the onboard view can be
    rendered without them, an ablation).

  :func:`quadtrack.robot.mjcf.add_actuators_and_sensors` adds the motors, servos and sensors to a
  spec that has the bodies, joints and sites, so a user's MJCF needs only its kinematic tree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from quadtrack.errors import ModelError, require
from quadtrack.geometry import GRAVITY
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.robot_names import LEG_JOINTS, RobotNames

__all__ = ["LEG_JOINTS", "RobotModel", "RobotNames"]

def _builtin_spec(desc: RobotDescription):
    from quadtrack.robot.mjcf import robot_spec

    return robot_spec(desc)


@dataclass(frozen=True)
class RobotModel:
    """One robot the simulator can run.

    Attributes:
        name: what ``--robot`` takes (a catalog name, or the mapping file's path).
        summary: one line for ``quadtrack robots`` (quadruped, arm).
        description: the typed description the controller's models (and, for a built-in robot,
            the MJCF) come from.
        names: the names of the robot's elements in its MuJoCo model.
        build_spec: ``description -> mujoco.MjSpec`` of the robot alone (a fresh spec each call).
        sources: where the parameters come from (for the docs and ``quadtrack robots``).
        controller: the robot's own controller values (a mapping file's ``controller:`` block: run
            configuration sections), over the derived ones (``experiments.controller_scaling``).
    """

    name: str
    summary: str
    description: RobotDescription = field(default_factory=RobotDescription)
    names: RobotNames = field(default_factory=RobotNames)
    build_spec: Callable[[RobotDescription], object] = _builtin_spec
    sources: str = ""
    controller: dict = field(default_factory=dict, hash=False, compare=False)

    def __post_init__(self) -> None:
        require(len(self.names.arm_joints) == self.description.arm.dof, ModelError,
                f"robot {self.name}: names.arm_joints has {len(self.names.arm_joints)} joints; the description's "
                f"arm has {self.description.arm.dof}")
        require(self.description.name == self.name, ModelError,
                f"robot {self.name}: its description says it is {self.description.name!r}")

    def spec(self, description: RobotDescription | None = None):
        """A fresh ``mujoco.MjSpec`` of the robot alone, from ``description`` (default its own), with
        the controller's gravity ``(0, 0, -GRAVITY)`` (a user's MJCF may say otherwise: the world and
        the controller's models both take this one)."""
        spec = self.build_spec(self.description if description is None else description)
        spec.option.gravity = (0.0, 0.0, -GRAVITY)
        return spec
