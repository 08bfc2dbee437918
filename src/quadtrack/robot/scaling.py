"""Scale to the robot: the factors of dynamic similarity between a robot and the reference robot.

The controller's gains, limits and task geometry were tuned on the reference robot, the built-in
``aliengo-kinova`` (Aliengo-class legs of ``L_0 = 0.5`` m, 29 kg with its arm).  Two legged robots
move alike when their Froude number ``Fr = v^2 / (g L)`` is the same (Alexander and Jayes 1983), ``L``
the leg length (thigh plus calf, m) and ``g`` the same gravity.  With the length ratio
``lam = L / L_0`` and the mass ratio ``mu = m / m_0`` (total masses), similarity asks:

=================  ================  ======================================================
quantity           factor            examples
=================  ================  ======================================================
length             ``lam``           swing height, foothold offset, standing height
time               ``lam^(1/2)``     gait period, MPC step
speed              ``lam^(1/2)``     body speed caps
angular rate       ``lam^(-1/2)``    yaw-rate caps
acceleration       1                 ``max_accel``
force              ``mu``            MPC force bounds
=================  ================  ======================================================

The MPC's weights keep its cost the same in dimensionless errors: position ``lam^-2``, velocity
``lam^-1``, angular velocity ``lam``, attitude 1, force ``mu^-2``.  The arm is not a leg: the
visual servo's distances (approach and track ranges, arm reach, engage distance, reach shift) scale
with the ratio ``rho`` of the arm's working distances (its ready end effector from its base,
:func:`working_distance`; 0.61 m for the reference), the gripper's opening command with its travel
ratio ``gamma``.

:class:`Similarity` holds the ratios of a robot's description; ``experiments.controller_scaling``
turns them into the run's configuration (each tuned value times its factor) — for the reference
robot every factor is exactly 1, so its values are today's.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from quadtrack.robot.description import RobotDescription
from quadtrack.robot.standing_height import derived_standing_height, leg_extension  # noqa: F401 (re-exported)

#: The robot the controller was tuned on (``robot.catalog``).
REFERENCE_ROBOT = "aliengo-kinova"


def leg_length(desc: RobotDescription) -> float:
    """Thigh plus calf length (m): the leg length ``L`` of the Froude number — the mean over the legs
    of ``|knee - thigh joint| + |foot - knee|`` when the description has legs read from a model
    (``legs``), else the builder's ``thigh_length + calf_length``."""
    chains = getattr(desc, "legs", None)
    if not chains:
        return float(desc.leg.thigh_length + desc.leg.calf_length)
    total = 0.0
    for leg in chains:
        thigh, knee = (np.asarray(a, float) for a in leg.anchors[1:])
        total += float(np.linalg.norm(knee - thigh) + np.linalg.norm(np.asarray(leg.foot, float) - knee))
    return total / len(chains)


def working_distance(desc: RobotDescription) -> float:
    """The arm's working distance (m): its ready pose's end effector from the arm base."""
    from quadtrack.robot.arm_kinematics import ArmKinematics

    p_S, _ = ArmKinematics(desc.arm).forward(np.array(desc.arm.ready_pose))
    return float(np.linalg.norm(p_S))


@functools.cache
def reference_description() -> RobotDescription:
    """The reference robot's description, read from its compiled model."""
    from quadtrack.robot.catalog import builtin_robot
    from quadtrack.robot.model_reading import controller_description

    return controller_description(builtin_robot(REFERENCE_ROBOT))


@dataclass(frozen=True)
class Similarity:
    """Ratios of a robot to the reference robot (-): ``length`` ``lam``, ``mass`` ``mu``, ``reach``
    ``rho`` (the arm's working distance), ``gripper`` ``gamma`` (opening travel)."""

    length: float = 1.0
    mass: float = 1.0
    reach: float = 1.0
    gripper: float = 1.0

    @classmethod
    def of(cls, desc: RobotDescription) -> Similarity:
        """The ratios of ``desc`` (read from its compiled model) to the reference robot's."""
        ref = reference_description()
        return cls(length=leg_length(desc) / leg_length(ref),
                   mass=desc.mass_model.total_mass / ref.mass_model.total_mass,
                   reach=working_distance(desc) / working_distance(ref),
                   gripper=desc.gripper.max_opening / ref.gripper.max_opening)

    def factor(self, kind: str) -> float:
        """The factor of a quantity of ``kind`` (one of :data:`KINDS`)."""
        lam, mu = self.length, self.mass
        factors = {"length": lam, "time": math.sqrt(lam), "speed": math.sqrt(lam), "rate": 1.0 / math.sqrt(lam),
                   "force": mu,
                   "w_position": lam ** -2, "w_velocity": 1.0 / lam, "w_omega": lam, "w_force": mu ** -2,
                   "reach": self.reach, "gripper": self.gripper}
        return factors[kind]


#: The kinds of quantity :meth:`Similarity.factor` knows.
KINDS = ("length", "time", "speed", "rate", "force", "w_position", "w_velocity", "w_omega", "w_force", "reach",
         "gripper")


def standing_height(desc: RobotDescription) -> float:
    """:func:`derived_standing_height` of ``desc``'s legs (m)."""
    return derived_standing_height(desc.leg_chains)
