"""The arm's part of the robot description: its kinematics (a DH table or a general serial chain),
its mount on the trunk, its masses and its gripper (``robot.description`` holds the rest and
re-exports these names).

Sources of the default values: Kinova Gen2 ``j2n6s300`` (6 DOF, curved wrist), Kinova's published
DH lengths D1=0.2755, D2=0.41, D3=0.2073, D4=D5=0.0741, D6=0.16, e2=0.0098 m, wrist angle
aa=30 deg, with Kinova's classical DH table and joint-angle convention (DH angle = sign * q + offset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.geometry import euler_zyx_to_matrix, rot_x
from quadtrack.robot.quantity_checks import require_nonnegative, require_positive


@dataclass(frozen=True)
class DHLink:
    """One revolute joint in classical Denavit-Hartenberg form.

    The transform from frame ``i-1`` to frame ``i`` is
    ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with ``theta = sign * q + theta_offset``.

    Attributes:
        alpha: link twist (rad).
        a: link length along x_i (m).
        d: link offset along z_{i-1} (m).
        theta_offset: constant added to the DH angle (rad).
        sign: +1 or -1, direction of the joint variable relative to z_{i-1}.
        lower, upper: joint limits in the joint's own convention (rad); ``None`` for continuous joints.
    """

    alpha: float
    a: float
    d: float
    theta_offset: float = 0.0
    sign: float = 1.0
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        require(self.sign in (1.0, -1.0), ModelError, f"DH sign must be +1 or -1, got {self.sign}")
        if self.lower is not None and self.upper is not None:
            require(self.lower < self.upper, ModelError,
                    f"joint limits must satisfy lower < upper, got [{self.lower}, {self.upper}]")

    def fixed_part(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R, p)``: the part ``Tz(d) Tx(a) Rx(alpha)`` of the link after its joint rotation, as a
        rotation ``Rx(alpha)`` (3, 3) and a translation ``(a, 0, d)`` (3,) in m: where frame i sits in
        frame i-1 once ``Rz(theta)`` is applied (the one place this convention is written)."""
        return rot_x(self.alpha), np.array([float(self.a), 0.0, float(self.d)])


def kinova_j2n6s300_links(
    D1: float = 0.2755, D2: float = 0.41, D3: float = 0.2073, D4: float = 0.0741, D5: float = 0.0741,
    D6: float = 0.16, e2: float = 0.0098, wrist_angle: float = math.radians(30.0),
) -> tuple[DHLink, ...]:
    """Kinova's classical DH table of the j2n6s300 from its published lengths (m) and wrist angle (rad)."""
    for name, value in dict(D1=D1, D2=D2, D3=D3, D4=D4, D5=D5, D6=D6).items():
        require(value > 0.0, ModelError, f"arm length {name} must be > 0 m, got {value}")
    require(0.0 < wrist_angle < math.pi / 2, ModelError,
            f"wrist angle must lie in (0, pi/2) rad, got {wrist_angle}")
    sa, s2a = math.sin(wrist_angle), math.sin(2 * wrist_angle)
    d4b = D3 + sa / s2a * D4
    d5b = sa / s2a * D4 + sa / s2a * D5
    d6b = sa / s2a * D5 + D6
    pi = math.pi
    return (
        DHLink(alpha=pi / 2, a=0.0, d=D1, theta_offset=0.0, sign=-1.0),
        DHLink(alpha=pi, a=D2, d=0.0, theta_offset=-pi / 2, lower=math.radians(47), upper=math.radians(313)),
        DHLink(alpha=pi / 2, a=0.0, d=-e2, theta_offset=pi / 2, lower=math.radians(19),
               upper=math.radians(341)),
        DHLink(alpha=2 * wrist_angle, a=0.0, d=-d4b),
        DHLink(alpha=2 * wrist_angle, a=0.0, d=-d5b, theta_offset=-pi),
        DHLink(alpha=pi, a=0.0, d=-d6b, theta_offset=pi / 2),
    )


@dataclass(frozen=True)
class ChainJoint:
    """One hinge of a serial chain, in MJCF's terms (the body that carries the joint).

    The joint's frame sits at ``pos`` with orientation ``quat`` in the frame of the previous joint's
    body after that joint turned (or in the arm base S for the first joint); the hinge turns about
    ``axis`` through ``pivot``, both in the joint's frame.

    Attributes:
        pos: (m), (3,).  quat: unit quaternion (w, x, y, z), (4,).
        axis: hinge direction (unit), (3,).  pivot: a point on the hinge (m), (3,).
        lower, upper: joint limits (rad); ``None`` for a continuous joint.
    """

    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    axis: tuple[float, float, float]
    pivot: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        require(len(self.pos) == 3 and len(self.pivot) == 3 and len(self.axis) == 3 and len(self.quat) == 4,
                ModelError, "a chain joint needs pos (3), quat (4), axis (3) and pivot (3)")
        require(abs(math.hypot(*self.axis) - 1.0) < 1e-9, ModelError,
                f"a chain joint's axis must be a unit vector, got {self.axis}")
        require(abs(math.sqrt(sum(v * v for v in self.quat)) - 1.0) < 1e-9, ModelError,
                f"a chain joint's quat must be a unit quaternion (w, x, y, z), got {self.quat}")
        if self.lower is not None and self.upper is not None:
            require(self.lower < self.upper, ModelError,
                    f"joint limits must satisfy lower < upper, got [{self.lower}, {self.upper}]")


@dataclass(frozen=True)
class SerialChain:
    """An arm as a serial chain of hinges from the arm base S to the end-effector frame E.

    ``T_S_E(q) = F_1 H_1(q_1) F_2 H_2(q_2) ... F_n H_n(q_n) F_E``: ``F_i`` is joint i's fixed placement
    (:class:`ChainJoint` ``pos``/``quat``), ``H_i`` its rotation about its axis through its pivot, and
    ``F_E`` the fixed end-effector placement in the last joint's frame.

    Attributes:
        joints: the hinges in order from S.
        ee_pos: (m), (3,).  ee_quat: (w, x, y, z), (4,).
    """

    joints: tuple[ChainJoint, ...]
    ee_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ee_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        require(len(self.joints) >= 1, ModelError, "an arm chain needs at least one joint")
        require(abs(math.sqrt(sum(v * v for v in self.ee_quat)) - 1.0) < 1e-9, ModelError,
                f"the end effector's quat must be a unit quaternion (w, x, y, z), got {self.ee_quat}")

    @property
    def dof(self) -> int:
        return len(self.joints)


def chain_from_dh(links: tuple[DHLink, ...]) -> SerialChain:
    """The serial chain of a DH table, exactly: joint i's frame is DH frame i-1 turned by
    ``Rz(theta_offset_i)``, its hinge is local z with direction ``sign_i``, and the fixed part
    ``Tz(d) Tx(a) Rx(alpha)`` of link i places joint i+1 (the last one places E)."""
    from quadtrack.geometry import matrix_to_quat, rot_x, rot_z

    def quat(R) -> tuple[float, ...]:
        return tuple(float(v) for v in matrix_to_quat(R))

    joints, pos, R = [], (0.0, 0.0, 0.0), rot_x(0.0)
    for link in links:
        joints.append(ChainJoint(pos=pos, quat=quat(R @ rot_z(link.theta_offset)), axis=(0.0, 0.0, link.sign),
                                 lower=link.lower, upper=link.upper))
        R, p = link.fixed_part()
        pos = (float(p[0]), float(p[1]), float(p[2]))
    return SerialChain(tuple(joints), ee_pos=pos, ee_quat=quat(R))


@dataclass(frozen=True)
class ArmDescription:
    """The manipulator and where it sits on the base.

    Attributes:
        links: DH chain from the arm base frame S to the end-effector frame E (what the model builder
            writes; may be empty when ``chain`` is given).
        mount_position: origin of S in the body frame B (m), (3,).
        mount_rpy: orientation of S in B as roll, pitch, yaw (rad); ``R_B_S = Rz Ry Rx``.
        ready_pose: joint angles (rad) of the pose the arm holds while it is not servoing, (6,).
            The default puts the end effector 0.60 m ahead of S and 0.08 m above it, gripper
            pointing forward (found by damped least-squares IK; ``tests/test_arm_kinematics.py``).
            The height keeps the hand above the onboard camera's view of the target's upper
            markers while the target is far (at the height of S the wrist hid them).
        folded_pose: joint angles (rad) of the transport pose the walk holds (``quadtrack walk``):
            upper arm back along the trunk, forearm folded forward over it, end effector 0.15 m
            ahead of and 0.2 m above the body origin (all links above the trunk, no point more than
            0.31 m from the mount), (6,).
        chain: the arm's kinematics as a general serial chain (an arm read from an MJCF model);
            ``None``: the DH table's (:func:`chain_from_dh`).
    """

    links: tuple[DHLink, ...] = field(default_factory=kinova_j2n6s300_links)
    mount_position: tuple[float, float, float] = (0.10, 0.0, 0.09)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ready_pose: tuple[float, ...] = (-0.1845, 1.8168, 5.1147, -2.5892, -2.1381, 2.2810)
    folded_pose: tuple[float, ...] = (0.0, 4.817, 0.45, 1.571, 0.0, 0.0)
    chain: SerialChain | None = None

    def __post_init__(self) -> None:
        require(len(self.links) >= 1 or self.chain is not None, ModelError,
                "the arm needs at least one DH link or a serial chain")
        if self.chain is not None and self.links:
            require(len(self.links) == self.chain.dof, ModelError,
                    f"the arm's DH table has {len(self.links)} links; its chain has {self.chain.dof} joints")
        for name in ("ready_pose", "folded_pose"):
            pose = getattr(self, name)
            require(len(pose) == self.dof, ModelError,
                    f"{name} has {len(pose)} angles; the arm has {self.dof} joints")

    @property
    def dof(self) -> int:
        return self.chain.dof if self.chain is not None else len(self.links)

    def mount_rotation(self) -> np.ndarray:
        """``R_B_S`` (3, 3): the arm base's orientation in the body, ``Rz(yaw) Ry(pitch) Rx(roll)``
        of ``mount_rpy`` (the project's ZYX convention, ``geometry.euler_zyx_to_matrix``)."""
        roll, pitch, yaw = self.mount_rpy
        return euler_zyx_to_matrix(yaw, pitch, roll)

    @property
    def serial_chain(self) -> SerialChain:
        """The kinematic chain: ``chain`` when given (an arm read from a model), else the DH table's."""
        return self.chain if self.chain is not None else chain_from_dh(self.links)


def _kinova_link_masses() -> tuple[float, ...]:
    # Kinova j2n6s300 published link masses (shoulder 0.7477, arm 0.99, forearm 0.6763 kg) with
    # the two small wrist links and the hand reduced so the arm with the 2-finger gripper is 4.4 kg.
    # In Kinova's DH chain the forearm's length lies in link 4's offset d4 (link 3 spans only the
    # 0.0098 m elbow offset), so the forearm mass goes to link 4 and a wrist-sized mass to link 3.
    return (0.748, 0.990, 0.426, 0.676, 0.426, 0.100)


@dataclass(frozen=True)
class GripperDescription:
    """A simple parallel 2-finger gripper at the end of the arm.

    The palm sits on the last link with its face ``palm_depth`` behind the end-effector point E (DH
    frame 6) along the approach axis z_E; two fingers slide symmetrically along y_E and close on E.

    Attributes:
        palm_mass: (kg).  finger_mass: each finger (kg).
        palm_size: full extents of the palm box along x_E, y_E, z_E (m), (3,).
        palm_depth: distance from the palm face to E along z_E (m).
        finger_length: along z_E (m).  finger_width: along x_E (m).  finger_thickness: along y_E (m).
        max_opening: largest gap between the fingers (m); for a user's gripper the travel of the
            end-effector point between closed and open (``robot.gripper``).
        force_limit: grip force limit of the position servo (N, or N m on a hinge).
        kp: position gain of the finger servo (N/m, or N m/rad on a hinge).
        closed, open: the finger joints' values (m or rad) of the closed and the open gripper, one per
            joint (``robot.gripper.GripperLaw``); empty: the built-in two slides, ``(0, 0)`` and
            ``(max_opening / 2, max_opening / 2)``.
        start: the finger joints' values at time 0 (a keyframe's, ``gripper.keyframe`` of a mapping
            file); empty: the model's reference values, moved into the joints' ranges.
    """

    palm_mass: float = 0.466
    finger_mass: float = 0.05
    palm_depth: float = 0.045
    palm_size: tuple[float, float, float] = (0.04, 0.07, 0.05)
    finger_length: float = 0.065
    finger_width: float = 0.025
    finger_thickness: float = 0.01
    max_opening: float = 0.09
    force_limit: float = 20.0
    kp: float = 400.0
    closed: tuple[float, ...] = ()
    open: tuple[float, ...] = ()
    start: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.closed and not self.open:  # the built-in two slides
            object.__setattr__(self, "closed", (0.0, 0.0))
            object.__setattr__(self, "open", (0.5 * self.max_opening, 0.5 * self.max_opening))
        object.__setattr__(self, "closed", tuple(float(v) for v in self.closed))
        object.__setattr__(self, "open", tuple(float(v) for v in self.open))
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        require_positive("gripper palm mass", self.palm_mass, "kg")
        require_positive("gripper finger mass", self.finger_mass, "kg")
        for v in self.palm_size:
            require_positive("gripper palm size", v, "m")
        for name in ("palm_depth", "finger_length", "finger_width", "finger_thickness", "max_opening",
                     "force_limit", "kp"):
            require_positive(f"gripper {name}", getattr(self, name), "")

    @property
    def mass(self) -> float:
        """Palm and both fingers (kg)."""
        return self.palm_mass + 2 * self.finger_mass

    @property
    def law(self):
        """Joint targets and opening (``robot.gripper.GripperLaw``)."""
        from quadtrack.robot.gripper import GripperLaw

        return GripperLaw(self.closed, self.open, self.max_opening)


@dataclass(frozen=True)
class ArmInertialDescription:
    """Mass and actuation of the arm (Kinova Gen2 j2n6s300 class, 4.4 kg with its gripper).

    Each moving link i (1..6) is modelled as a uniform solid cylinder of radius ``link_radii[i-1]``
    spanning the segment from DH frame i-1 to DH frame i; its CoM and inertia are derived from the
    DH chain by :mod:`quadtrack.robot.mass_properties`, so nothing is typed twice.

    Attributes:
        base_mass: the fixed arm base ring on the trunk (kg).
        base_radius, base_height: its cylinder (m).
        link_masses: links 1..6 (kg), (dof,).
        link_radii: equivalent cylinder radii (m), (dof,).
        torque_limits: peak joint torques (N m), (dof,): KA-75+ (30.5 N m) for joints 1-3,
            KA-58 (6.8 N m) for joints 4-6.
        nominal_torques: continuous torques (N m), (dof,): 12 N m and 3.6 N m.
        damping, frictionloss, armature: per joint (N m s/rad, N m, kg m^2), (dof,).
    """

    base_mass: float = 0.468
    base_radius: float = 0.045
    base_height: float = 0.06
    link_masses: tuple[float, ...] = field(default_factory=_kinova_link_masses)
    # The last link is slim so that, at the ready pose, the wrist stays above the camera's line of
    # sight to the target's upper markers.
    link_radii: tuple[float, ...] = (0.045, 0.04, 0.035, 0.035, 0.03, 0.022)
    torque_limits: tuple[float, ...] = (30.5, 30.5, 30.5, 6.8, 6.8, 6.8)
    nominal_torques: tuple[float, ...] = (12.0, 12.0, 12.0, 3.6, 3.6, 3.6)
    damping: tuple[float, ...] = (0.5, 0.5, 0.5, 0.2, 0.2, 0.2)
    frictionloss: tuple[float, ...] = (0.1, 0.1, 0.1, 0.05, 0.05, 0.05)
    armature: tuple[float, ...] = (0.05, 0.05, 0.05, 0.02, 0.02, 0.02)

    def __post_init__(self) -> None:
        require_positive("arm base mass", self.base_mass, "kg")
        require_positive("arm base radius", self.base_radius, "m")
        require_positive("arm base height", self.base_height, "m")
        n = len(self.link_masses)
        for name in ("link_radii", "torque_limits", "nominal_torques", "damping", "frictionloss", "armature"):
            require(len(getattr(self, name)) == n, ModelError,
                    f"arm {name} needs one value per link ({n}), got {len(getattr(self, name))}")
        for m in self.link_masses:
            require_positive("arm link mass", m, "kg")
        for r in self.link_radii:
            require_positive("arm link radius", r, "m")
        for t, tn in zip(self.torque_limits, self.nominal_torques, strict=True):
            require_positive("arm torque limit", t, "N m")
            require(0 < tn <= t, ModelError, f"arm nominal torque must lie in (0, peak={t}] N m, got {tn}")
        for name in ("damping", "frictionloss", "armature"):
            for v in getattr(self, name):
                require_nonnegative(f"arm {name}", v, "")

    @property
    def mass(self) -> float:
        """Arm base and links, without the gripper (kg)."""
        return self.base_mass + sum(self.link_masses)
