"""Single-rigid-body (SRB) model of the quadruped manipulator for the convex MPC (Di Carlo et al. 2018).

State (13,), as in Di Carlo 2018 (note: the Euler angles are stored roll, pitch, yaw)::

    x = [Theta (roll, pitch, yaw), p (3), omega (3, world), v (3, world), g]

with ``g = 9.81`` m/s^2 carried as a constant state so the dynamics are linear, not affine.
Input (12,): the ground reaction forces ``f_i`` (world frame, N) of the four feet, stacked.

Continuous dynamics, linearised about zero roll and pitch (Di Carlo 2018, eq. 16; the one
implementation is ``mpc_kernels``' zero-order hold of them)::

    Theta_dot = Rz(yaw)^T omega
    p_dot     = v
    omega_dot = I_w^{-1} sum_i [r_i]x f_i,      I_w = Rz(yaw) I_B Rz(yaw)^T
    v_dot     = sum_i f_i / m - g e_z

``r_i`` (m) is the foot position relative to the centre of mass, in world axes.  The paper
(sec:mpc) lumps the arm into this body: ``m`` is the quadruped plus the arm, ``I_B`` the base
inertia plus the arm's nominal inertia (``SrbParams``).

The continuous ``A`` is nilpotent (``A^3 = 0``: g -> v -> p, omega -> Theta), so the zero-order-hold
discretisation ``A_d = I + A dt + A^2 dt^2 / 2``, ``B_d = (I dt + A dt^2 / 2 + A^2 dt^3 / 6) B`` is
exact with three Taylor terms; no matrix exponential is needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.geometry import GRAVITY
from quadtrack.jit import jit

Array = np.ndarray

NX = 13  #: state dimension
NU = 12  #: input dimension (4 feet x 3 force components)
N_LEGS = 4

# Slices into the state vector, so no code downstream types an index.
THETA = slice(0, 3)
POS = slice(3, 6)
OMEGA = slice(6, 9)
VEL = slice(9, 12)
GRAV = 12


@dataclass(frozen=True)
class SrbParams:
    """Lumped rigid body of base + legs + arm.

    Attributes:
        mass: total mass (kg).
        inertia: body-frame inertia about the centre of mass (3, 3) (kg m^2), symmetric positive definite.
        gravity: magnitude of gravity (m/s^2).

    The defaults are an Aliengo (about 20.4 kg incl. legs; trunk inertia from Unitree's URDF) plus a
    Kinova Gen2 arm (about 4.4 kg) folded on the back; ``from_description`` replaces them once the
    robot description carries inertials.
    """

    mass: float = 24.8
    inertia: tuple[tuple[float, float, float], ...] = field(
        default=((0.10, 0.0, 0.0), (0.0, 0.40, 0.0), (0.0, 0.0, 0.42))
    )
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        require(self.mass > 0, ModelError, f"SRB mass must be > 0 kg, got {self.mass}")
        inertia = np.asarray(self.inertia, dtype=float)
        require(inertia.shape == (3, 3), ModelError, f"SRB inertia must be (3, 3), got {inertia.shape}")
        require(np.allclose(inertia, inertia.T), ModelError, "SRB inertia must be symmetric")
        require(bool(np.all(np.linalg.eigvalsh(inertia) > 0)), ModelError,
                "SRB inertia must be positive definite")
        require(self.gravity > 0, ModelError, f"gravity must be > 0 m/s^2, got {self.gravity}")

    @property
    def inertia_matrix(self) -> Array:
        return np.asarray(self.inertia, dtype=float)

    @classmethod
    def from_description(cls, desc=None, q_arm: Array | None = None) -> tuple[SrbParams, Array]:
        """The lumped body of a ``RobotDescription`` and its CoM in the body frame (m), (3,).

        Mass: trunk + legs + arm + gripper; inertia: trunk + arm at ``q_arm`` (default: the ready
        pose) about the combined CoM (``robot.mass_properties.composite_inertia``, sec:mpc).  The
        CoM includes the legs at the standing pose: ``composite_inertia`` places it at the trunk +
        arm CoM, which with an extended arm is some 4 cm ahead of the whole robot's and makes the
        MPC load the front legs too much (a steady nose-up pitch).
        """
        from quadtrack.locomotion.leg_model import make_leg_models
        from quadtrack.robot.description import RobotDescription
        from quadtrack.robot.mass_properties import composite_inertia

        desc = desc or RobotDescription()
        body = composite_inertia(desc, q_arm)
        upper_mass = body.mass - desc.legs_mass
        q_stand = np.asarray(desc.standing_leg_pose).reshape(4, 3)
        moment = upper_mass * np.asarray(body.com, float)
        for leg, q in zip(make_leg_models(desc.leg_chains), q_stand, strict=True):
            moment = moment + leg.mass_moment(q)
        com = moment / body.mass
        inertia = 0.5 * (body.inertia + body.inertia.T)
        rows = tuple(tuple(float(v) for v in row) for row in inertia)
        return cls(mass=float(body.mass), inertia=rows), com


@jit
def com_state(rpy, position, velocity, R, omega_world, com_body, gravity):
    """The SRB state ``x`` (13,) at the robot's CoM from the base frame's estimate:
    ``c = p + R c_B``, ``c_dot = v + omega x (R c_B)``.

    Args:
        rpy: roll, pitch, yaw (rad), (3,).  position, velocity: base frame origin and its velocity,
            world (m, m/s), (3,).  R: ``R_I_B`` (3, 3).  omega_world: angular velocity, world (rad/s),
            (3,).  com_body: the CoM in B (m), (3,).  gravity: (m/s^2).
    """
    x0 = np.empty(NX)
    rc = np.empty(3)
    for i in range(3):
        rc[i] = R[i, 0] * com_body[0] + R[i, 1] * com_body[1] + R[i, 2] * com_body[2]
    w = omega_world
    x0[0:3] = rpy
    for i in range(3):
        x0[3 + i] = position[i] + rc[i]
        x0[6 + i] = w[i]
    x0[9] = velocity[0] + (w[1] * rc[2] - w[2] * rc[1])
    x0[10] = velocity[1] + (w[2] * rc[0] - w[0] * rc[2])
    x0[11] = velocity[2] + (w[0] * rc[1] - w[1] * rc[0])
    x0[12] = gravity
    return x0
