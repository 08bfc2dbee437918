"""The legs' order and sides, and a leg joint's actuation: what a leg description and a leg chain
(``robot.description``, ``robot.leg_chain``) both build on."""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ModelError, require
from quadtrack.robot.quantity_checks import require_nonnegative, require_positive

#: Leg order used everywhere (joint vectors, foot arrays, contact flags): front-right, front-left,
#: rear-right, rear-left.  Each leg has the joints (hip abduction, thigh, calf), so a 12-vector of
#: leg joints is ``[FR_hip, FR_thigh, FR_calf, FL_hip, ..., RL_calf]``.
LEG_NAMES: tuple[str, str, str, str] = ("FR", "FL", "RR", "RL")

#: Signs (x, y) of each leg's hip position in the body frame, in :data:`LEG_NAMES` order.
LEG_SIDES: tuple[tuple[float, float], ...] = ((1.0, -1.0), (1.0, 1.0), (-1.0, -1.0), (-1.0, 1.0))


@dataclass(frozen=True)
class JointActuation:
    """Actuator and passive joint parameters of one joint type.

    Attributes:
        lower, upper: position limits (rad).
        torque_limit: peak torque (N m).
        damping: viscous damping (N m s/rad).
        frictionloss: dry friction (N m).
        armature: reflected rotor inertia (kg m^2).
    """

    lower: float
    upper: float
    torque_limit: float
    damping: float = 0.1
    frictionloss: float = 0.2
    armature: float = 0.01

    def __post_init__(self) -> None:
        require(self.lower < self.upper, ModelError,
                f"joint limits must satisfy lower < upper, got [{self.lower}, {self.upper}]")
        require_positive("torque limit", self.torque_limit, "N m")
        require_nonnegative("joint damping", self.damping, "N m s/rad")
        require_nonnegative("joint frictionloss", self.frictionloss, "N m")
        require_nonnegative("joint armature", self.armature, "kg m^2")
