"""Typed description of the quadruped manipulator: the one place its parameters are written.

The simulator's model is built from these dataclasses (``robot.mjcf``), and the controller's models
(kinematics, dynamics, camera) from that compiled model read back into them
(``robot.model_reading``: the arm as a :class:`SerialChain`, the masses as a :class:`MassModel`), the
same way as for a user's own MJCF; nothing downstream types a length or a mass again.  Swapping the
arm, its mount or the camera is a change of parameters here.

Sources of the default values:

* Arm: Kinova Gen2 ``j2n6s300`` (6 DOF, curved wrist).  Lengths are Kinova's published DH lengths
  D1=0.2755, D2=0.41, D3=0.2073, D4=D5=0.0741, D6=0.16, e2=0.0098 m, wrist angle aa=30 deg, with
  Kinova's classical DH table and joint-angle convention (DH angle = sign * q + offset).
* Camera: Intel RealSense D435i colour stream as the authors simulated it, 640x480 px,
  fx = fy = 462.14 px (about 69 deg horizontal field of view).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quadtrack.errors import ModelError, require
from quadtrack.robot.arm_description import (  # the arm's part, re-exported: one description
    ArmDescription,
    ArmInertialDescription,
    ChainJoint,
    DHLink,
    GripperDescription,
    SerialChain,
    chain_from_dh,
    kinova_j2n6s300_links,
)
from quadtrack.robot.leg_chain import LegChain
from quadtrack.robot.leg_joints import LEG_NAMES, LEG_SIDES, JointActuation
from quadtrack.robot.quantity_checks import require_inertia, require_nonnegative, require_positive

__all__ = [
    "DHLink",
    "kinova_j2n6s300_links",
    "ChainJoint",
    "SerialChain",
    "chain_from_dh",
    "ArmDescription",
    "GripperDescription",
    "ArmInertialDescription",
    "CameraDescription",
    "LEG_NAMES",
    "LEG_SIDES",
    "BaseDescription",
    "LinkInertial",
    "JointActuation",
    "LegDescription",
    "BodyInertia",
    "MassModel",
    "RobotDescription",
]


@dataclass(frozen=True)
class CameraDescription:
    """Pinhole RGB camera fixed on the base.

    Attributes:
        width, height: image size (px).
        fx, fy: focal lengths (px).  cx, cy: principal point (px).
        mount_position: optical centre in the body frame B (m), (3,) — the paper's ``^B_c t``.
        pitch_down: tilt of the optical axis below body +x (rad).
    """

    width: int = 640
    height: int = 480
    fx: float = 462.14
    fy: float = 462.14
    cx: float = 320.0
    cy: float = 240.0
    mount_position: tuple[float, float, float] = (0.33, 0.0, 0.06)
    pitch_down: float = math.radians(8.0)

    def __post_init__(self) -> None:
        require(0 < self.width <= 8192 and 0 < self.height <= 8192, ModelError,
                f"image size must lie in (0, 8192] px, got {self.width}x{self.height}")
        require(self.fx > 0 and self.fy > 0, ModelError,
                f"focal lengths must be > 0 px, got {self.fx}, {self.fy}")
        require(0 <= self.cx <= self.width and 0 <= self.cy <= self.height, ModelError,
                "principal point must lie inside the image")

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad)."""
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    @property
    def vertical_fov(self) -> float:
        """Vertical field of view (rad)."""
        return 2.0 * math.atan(self.height / (2.0 * self.fy))


# --------------------------------------------------------------------------------------------------
# Physical (inertial, actuation) parameters.  Added for the MuJoCo model and the controller's
# single-rigid-body model; everything above this line is unchanged.
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BaseDescription:
    """The quadruped's trunk (Unitree Aliengo class).

    The published Aliengo trunk inertia lists the moments 0.033, 0.161, 0.175 kg m^2; the trunk is
    longest along body x, so the smallest moment is about x.  Here ``inertia = (Ixx, Iyy, Izz) =
    (0.033, 0.161, 0.175)`` — the physically sensible assignment for a body 0.647 m long, 0.15 m
    wide, 0.112 m tall.

    Attributes:
        mass: trunk mass (kg).
        inertia: principal moments about the trunk CoM in body axes (kg m^2), (3,).
        com: CoM in the body frame (m), (3,).
        size: full extents of the collision/visual box (m), (3,).
    """

    mass: float = 13.04
    inertia: tuple[float, float, float] = (0.033, 0.161, 0.175)
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[float, float, float] = (0.647, 0.15, 0.112)

    def __post_init__(self) -> None:
        require_positive("base mass", self.mass, "kg")
        require_inertia("base inertia", self.inertia)
        for v in self.size:
            require_positive("base size", v, "m")


@dataclass(frozen=True)
class LinkInertial:
    """Mass properties of one rigid link in its own body frame.

    Attributes:
        mass: (kg).
        com: centre of mass in the link frame (m), (3,).
        inertia: principal moments about the CoM in the link axes (kg m^2), (3,).
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]

    def __post_init__(self) -> None:
        require_positive("link mass", self.mass, "kg")
        require_inertia("link inertia", self.inertia)


@dataclass(frozen=True)
class LegDescription:
    """One Aliengo-class leg; the four legs are mirror images (see :data:`LEG_SIDES`).

    Kinematics (body frame, for the front-right leg; other legs flip the x/y signs):
    hip abduction joint at ``(hip_x, -hip_y, 0)`` about body x; thigh joint ``thigh_offset`` further
    out along y, about y; knee (calf joint) ``thigh_length`` below the thigh joint along the thigh,
    about y; foot centre ``calf_length`` below the knee along the calf.  Positive thigh angle swings
    the knee backwards; the calf angle is negative (knee bent backwards).

    Mass properties are those of the published Aliengo model (hip/thigh/calf 1.993/0.639/0.267 kg);
    CoMs are given for the right-side leg in each link's frame (the left side mirrors y).

    Attributes:
        hip_x, hip_y: hip joint position magnitudes in the body frame (m).
        thigh_offset: lateral distance from hip joint to thigh joint (m).
        thigh_length, calf_length: (m).
        foot_radius: contact sphere radius (m).
        hip, thigh, calf: link mass properties.
        hip_joint, thigh_joint, calf_joint: actuation of the three joints.
        foot_friction: sliding friction coefficient of the foot; the simulated world's ground
            friction (``WorldConfig.ground_friction``) takes precedence in contacts with the ground.
    """

    hip_x: float = 0.2399
    hip_y: float = 0.051
    thigh_offset: float = 0.083
    thigh_length: float = 0.25
    calf_length: float = 0.25
    foot_radius: float = 0.0265
    hip: LinkInertial = LinkInertial(1.993, (-0.022191, 0.015144, -0.000015),
                                     (0.002903894, 0.004907517, 0.005586944))
    thigh: LinkInertial = LinkInertial(0.639, (-0.005607, -0.003877, -0.048199),
                                       (0.005666803, 0.005847229, 0.000369811))
    calf: LinkInertial = LinkInertial(0.267, (0.002781, 0.000063, -0.142518),
                                      (0.006341369, 0.006355157, 0.000039188))
    hip_joint: JointActuation = JointActuation(-1.22, 1.22, 35.278, damping=0.1, frictionloss=0.2,
                                               armature=0.0079)
    thigh_joint: JointActuation = JointActuation(-0.524, 3.927, 35.278, damping=0.1, frictionloss=0.2,
                                                 armature=0.0079)
    calf_joint: JointActuation = JointActuation(-2.775, -0.646, 44.4, damping=0.1, frictionloss=0.2,
                                                armature=0.0179)
    foot_friction: float = 0.8

    def __post_init__(self) -> None:
        for name in ("hip_x", "hip_y", "thigh_length", "calf_length", "foot_radius"):
            require_positive(f"leg {name} (a zero-length link is not allowed)", getattr(self, name), "m")
        require_nonnegative("leg thigh_offset", self.thigh_offset, "m")
        require_positive("foot friction", self.foot_friction, "")

    @property
    def mass(self) -> float:
        """Mass of one leg (kg)."""
        return self.hip.mass + self.thigh.mass + self.calf.mass

    def hip_position(self, leg: int) -> tuple[float, float, float]:
        """Hip abduction joint of leg ``leg`` (index into :data:`LEG_NAMES`) in the body frame (m)."""
        sx, sy = LEG_SIDES[leg]
        return (sx * self.hip_x, sy * self.hip_y, 0.0)

    def standing_pose(self, height: float) -> tuple[float, float, float]:
        """Joint angles (hip, thigh, calf) (rad) that put the foot right below the thigh joint with the
        body frame origin ``height`` m above flat ground (foot sphere touching it).

        Raises ModelError when the leg cannot reach that height.
        """
        reach = height - self.foot_radius
        L1, L2 = self.thigh_length, self.calf_length
        require(abs(L1 - L2) < reach < L1 + L2, ModelError,
                f"standing height {height} m is out of the leg's reach: the foot centre must lie between "
                f"{abs(L1 - L2):.3f} and {L1 + L2:.3f} m below the hip")
        # Law of cosines on the thigh-calf triangle with the foot straight below the thigh joint.
        knee = math.acos((L1**2 + L2**2 - reach**2) / (2 * L1 * L2))
        calf = -(math.pi - knee)
        thigh = math.acos((L1**2 + reach**2 - L2**2) / (2 * L1 * reach))
        return (0.0, thigh, calf)


@dataclass(frozen=True)
class BodyInertia:
    """Mass properties of a rigid group of bodies in some frame F (one of :class:`MassModel`'s).

    Attributes:
        mass: (kg).  com: centre of mass in F (m), (3,).
        inertia: about the CoM in F axes, ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` (kg m^2), (6,).
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        require_nonnegative("body mass", self.mass, "kg")
        require(len(self.com) == 3 and len(self.inertia) == 6, ModelError,
                "a body inertia needs com (3) and inertia (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) (6)")


@dataclass(frozen=True)
class MassModel:
    """The robot's mass as read from its compiled model, for the single-rigid-body model.

    Attributes:
        trunk: every body rigidly fixed to the base (trunk, arm mount, camera), in the body frame B.
        arm_links: per arm joint, the bodies that joint moves rigidly (fingers at their reference
            position included), each in its joint's frame after the joint's motion (the MJCF body
            frame), (dof,).
        total_mass: the whole robot, legs included (kg).
    """

    trunk: BodyInertia
    arm_links: tuple[BodyInertia, ...]
    total_mass: float

    def __post_init__(self) -> None:
        require_positive("total mass", self.total_mass, "kg")


#: The robot every run uses unless told otherwise (the paper's class of robot), and the robot the
#: default :class:`RobotDescription` describes.
DEFAULT_ROBOT = "aliengo-kinova"


@dataclass(frozen=True)
class RobotDescription:
    """The whole quadruped manipulator.

    Attributes:
        name: which robot this describes: what ``--robot`` takes for it (a built-in robot's name,
            ``quadtrack robots``, or its mapping file's path).  A run's ``robot`` refines the robot
            its ``robot_model`` names (other masses, limits, heights) and keeps that name, which is
            how a description of another robot is told apart and refused (``RunConfig``).
        arm: the manipulator and its mount.
        camera: the onboard RGB camera.
        nominal_height: standing height of the body frame origin above the ground (m).
        base: the trunk's mass properties and size.
        leg: the builder's leg (the built-in robots' four legs are its mirror images; order
            :data:`LEG_NAMES`).
        arm_inertial: the arm's masses, torque limits and joint parameters.
        gripper: the 2-finger gripper on the arm.
        mass_model: the mass properties read from a compiled model (``robot.model_reading``); when
            given, the single-rigid-body model and :attr:`total_mass` come from it, not from
            ``base``, ``arm_inertial`` and ``gripper`` (which then only build a model).
        legs: the four legs read from a compiled model (``robot.leg_chain.LegChain``, any
            three-hinge geometry, each leg its own); when given, every controller leg model and the
            standing pose come from them, not from ``leg``.
    """

    name: str = DEFAULT_ROBOT
    arm: ArmDescription = field(default_factory=ArmDescription)
    camera: CameraDescription = field(default_factory=CameraDescription)
    nominal_height: float = 0.40
    base: BaseDescription = field(default_factory=BaseDescription)
    leg: LegDescription = field(default_factory=LegDescription)
    arm_inertial: ArmInertialDescription = field(default_factory=ArmInertialDescription)
    gripper: GripperDescription = field(default_factory=GripperDescription)
    mass_model: MassModel | None = None
    legs: tuple[LegChain, LegChain, LegChain, LegChain] | None = None

    def __post_init__(self) -> None:
        require(self.nominal_height > 0, ModelError,
                f"nominal_height must be > 0 m, got {self.nominal_height}")
        require(len(self.arm_inertial.link_masses) == self.arm.dof, ModelError,
                f"arm_inertial describes {len(self.arm_inertial.link_masses)} links; the DH chain has "
                f"{self.arm.dof}")
        if self.mass_model is not None:
            require(len(self.mass_model.arm_links) == self.arm.dof, ModelError,
                    f"mass_model has {len(self.mass_model.arm_links)} arm links; the arm has {self.arm.dof} joints")
        for i, link in enumerate(self.arm.links):
            # a = d = 0 is a wrist whose next axis crosses this one (its mass a ball at the crossing);
            # without a twist as well, the two joints would be one axis
            require(math.hypot(link.a, link.d) > 1e-6 or abs(math.sin(link.alpha)) > 1e-6, ModelError,
                    f"arm link {i + 1} has zero length (a = d = 0) and no twist (alpha = 0 or pi): joints "
                    f"{i + 1} and {i + 2} would share one axis; give |a| or |d| > 0 m, or a twist")
        if self.legs is not None:
            require(len(self.legs) == 4, ModelError, f"legs: {len(self.legs)} leg chains; 4 are needed")
        self.standing_leg_pose  # noqa: B018 (raises if the legs cannot reach the nominal height)

    @property
    def leg_chains(self) -> tuple[LegChain, ...]:
        """The four legs as general chains (``robot.leg_chain.LegChain``, :data:`LEG_NAMES` order):
        ``legs`` when the description was read from a model, else the builder's ``leg`` mirrored."""
        if self.legs is not None:
            return self.legs
        return tuple(LegChain.from_leg_description(self.leg, k) for k in range(4))

    @property
    def total_mass(self) -> float:
        """Trunk, four legs, arm and gripper (kg)."""
        if self.mass_model is not None:
            return self.mass_model.total_mass
        return self.base.mass + self.legs_mass + self.arm_inertial.mass + self.gripper.mass

    @property
    def legs_mass(self) -> float:
        """The four legs' mass (kg)."""
        return float(sum(chain.mass for chain in self.leg_chains))

    @property
    def standing_leg_pose(self) -> tuple[float, ...]:
        """Leg joint angles (rad), (12,) in :data:`LEG_NAMES` order, of the nominal standing pose
        (body frame origin at ``nominal_height``, feet below the thigh joints:
        ``LegChain.standing_pose``)."""
        return tuple(v for chain in self.leg_chains for v in chain.standing_pose(self.nominal_height))


