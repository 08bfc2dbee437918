"""Typed description of the quadruped manipulator: the one place its parameters are written.

The simulator model and the controller's models (kinematics, dynamics, camera) are derived from
these dataclasses; nothing downstream types a length or a mass again.  Swapping the arm, its mount
or the camera is a change of parameters here.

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
        DHLink(alpha=pi / 2, a=0.0, d=-e2, theta_offset=pi / 2, lower=math.radians(19), upper=math.radians(341)),
        DHLink(alpha=2 * wrist_angle, a=0.0, d=-d4b),
        DHLink(alpha=2 * wrist_angle, a=0.0, d=-d5b, theta_offset=-pi),
        DHLink(alpha=pi, a=0.0, d=-d6b, theta_offset=pi / 2),
    )


@dataclass(frozen=True)
class ArmDescription:
    """The manipulator and where it sits on the base.

    Attributes:
        links: DH chain from the arm base frame S to the end-effector frame E.
        mount_position: origin of S in the body frame B (m), (3,).
        mount_rpy: orientation of S in B as roll, pitch, yaw (rad); ``R_B_S = Rz Ry Rx``.
        ready_pose: joint angles (rad) of the pose the arm holds while it is not servoing, (6,).
            The default puts the end effector 0.60 m ahead of S at the height of S, gripper
            pointing forward (found by damped least-squares IK; ``tests/test_arm_kinematics.py``).
    """

    links: tuple[DHLink, ...] = field(default_factory=kinova_j2n6s300_links)
    mount_position: tuple[float, float, float] = (0.10, 0.0, 0.09)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ready_pose: tuple[float, ...] = (-0.1793, 1.6191, 4.9664, -2.5381, -2.2160, 2.3200)

    def __post_init__(self) -> None:
        require(len(self.links) >= 1, ModelError, "the arm needs at least one DH link")
        require(len(self.ready_pose) == len(self.links), ModelError,
                f"ready_pose has {len(self.ready_pose)} angles; the arm has {len(self.links)} joints")

    @property
    def dof(self) -> int:
        return len(self.links)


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
    pitch_down: float = math.radians(18.0)

    def __post_init__(self) -> None:
        require(self.width > 0 and self.height > 0, ModelError,
                f"image size must be positive, got {self.width}x{self.height}")
        require(self.fx > 0 and self.fy > 0, ModelError, f"focal lengths must be > 0 px, got {self.fx}, {self.fy}")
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


@dataclass(frozen=True)
class RobotDescription:
    """The whole quadruped manipulator.

    Attributes:
        arm: the manipulator and its mount.
        camera: the onboard RGB camera.
        nominal_height: standing height of the body frame origin above the ground (m).
    """

    arm: ArmDescription = field(default_factory=ArmDescription)
    camera: CameraDescription = field(default_factory=CameraDescription)
    nominal_height: float = 0.40

    def __post_init__(self) -> None:
        require(self.nominal_height > 0, ModelError, f"nominal_height must be > 0 m, got {self.nominal_height}")
