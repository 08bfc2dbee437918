"""Per-leg kinematics and fixed-base dynamics: the controller's own leg model.

Geometry (``robot.description.LegDescription``; body frame B, leg ``i`` with side signs
``(s_x, s_y) = LEG_SIDES[i]``)::

    o_0 = (s_x hip_x, s_y hip_y, 0)                      hip abduction joint, axis x_B
    o_1 = o_0 + Rx(q_0) (0, s_y d, 0)                     thigh joint, axis Rx(q_0) y
    o_2 = o_1 + Rx(q_0) Ry(q_1) (0, 0, -l_1)              knee, same axis
    p   = o_2 + Rx(q_0) Ry(q_1 + q_2) (0, 0, -l_2)        foot (sphere) centre

Foot Jacobian ``J = dp/dq`` (3, 3) is analytic: column ``j`` is ``a_j x (p - o_j)``.

Dynamics: each leg is treated as a fixed-base 3-link chain on the body (the paper's
eq:swing_leg_control is written in B and neglects the base motion), so

    M(q) qdd + n(q, qd) = tau,   M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
    n = C(q, qd) qd + G(q),      G = -sum_k m_k Jv_k^T g_B

with ``Jv_k, Jw_k`` the Jacobians of link ``k``'s CoM and ``g_B`` gravity in B (from the estimated
attitude).  ``n`` comes from recursive Newton-Euler with zero joint acceleration.  Both are
evaluated in plain floats in the abduction frame ``A = Rx(q_0)^T B`` (every link rotation there is a
``Ry``), which the torque loop needs at 500 Hz; the tests check them against the generic screw form
and MuJoCo.  Mass properties
are the description's (front-right values; the other legs mirror y, and the rear hips mirror x —
the same rule as ``robot.mjcf``).

This model, not a MuJoCo model, is the controller's: it is fed the estimated state only, costs no
simulator handle, and is checked against MuJoCo's own fixed-base dynamics in the tests.
"""

from __future__ import annotations

import numpy as np

from quadtrack.locomotion import leg_kernels as K
from quadtrack.robot.description import LEG_SIDES, LegDescription

Array = np.ndarray


class LegModel:
    """Kinematics and dynamics of leg ``index`` (``LEG_NAMES`` order) in the body frame.

    The formulas are ``leg_kernels``' (scalar, in the abduction frame ``A = Rx(q_0)^T B``, compiled);
    this class builds the leg's parameter row ``params`` once and wraps the kernels in arrays.
    """

    def __init__(self, leg: LegDescription, index: int) -> None:
        self.leg = leg
        self.index = index
        sx, sy = LEG_SIDES[index]
        self.sx, self.sy = sx, sy
        self.hip = np.array([sx * leg.hip_x, sy * leg.hip_y, 0.0])
        self.shoulder = self.hip + np.array([0.0, sy * leg.thigh_offset, 0.0])
        self.torque_limits = np.array([leg.hip_joint.torque_limit, leg.thigh_joint.torque_limit,
                                       leg.calf_joint.torque_limit])
        self.params = leg_params(leg, index)

    # ---------------------------------------------------------------- kinematics
    def _foot(self, q: Array) -> tuple[Array, Array]:
        p, J = K.foot_kinematics(self.params, float(q[0]), float(q[1]), float(q[2]))
        return np.array(p), np.array(J).reshape(3, 3)

    def forward(self, q: Array) -> Array:
        """Foot centre in B (m), (3,)."""
        return self._foot(q)[0]

    def jacobian(self, q: Array) -> Array:
        """Foot Jacobian ``dp/dq`` in B (3, 3) (m/rad); column ``j`` equals ``a_j x (p - o_j)``."""
        return self._foot(q)[1]

    def foot_velocity(self, q: Array, dq: Array) -> Array:
        """Foot velocity relative to the body, in B (m/s), (3,): ``J dq``."""
        return self.jacobian(q) @ np.asarray(dq, float)

    def calf_angular_velocity(self, q: Array, dq: Array) -> Array:
        """Angular velocity of the calf (and foot sphere) relative to the body, in B (rad/s), (3,)."""
        # axes: x_B for the abduction, Rx(q0) y_B = (0, cos q0, sin q0) for thigh and knee
        w = float(dq[1] + dq[2])
        return np.array([float(dq[0]), np.cos(q[0]) * w, np.sin(q[0]) * w])

    def jacobian_dot_qdot(self, q: Array, dq: Array, eps: float = 1e-6) -> Array:
        """``Jdot dq`` (3,) (m/s^2): the derivative of ``J`` along ``dq``, by central differences."""
        return np.array(K.jdot_qdot(self.params, float(q[0]), float(q[1]), float(q[2]),
                                    float(dq[0]), float(dq[1]), float(dq[2]), float(eps)))

    def inverse(self, p: Array, q_guess: Array | None = None, iterations: int = 50) -> Array:
        """Joint angles (3,) placing the foot centre at ``p`` (B, m) by damped Newton steps (knee back)."""
        p = np.asarray(p, float)
        q = np.array([0.0, 0.8, -1.6]) if q_guess is None else np.array(q_guess, float)
        for _ in range(iterations):
            e = p - self.forward(q)
            if np.linalg.norm(e) < 1e-10:
                break
            J = self.jacobian(q)
            q = q + np.linalg.solve(J.T @ J + 1e-6 * np.eye(3), J.T @ e)
        return q

    # ---------------------------------------------------------------- dynamics
    def mass_moment(self, q: Array) -> Array:
        """``sum_k m_k c_k`` (3,) (kg m): the first mass moment of the leg's links in B."""
        return np.array(K.mass_moment(self.params, float(q[0]), float(q[1]), float(q[2])))

    def mass_matrix(self, q: Array) -> Array:
        """Joint-space inertia ``M(q)`` (3, 3) (kg m^2), armature included::

            M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
        """
        return np.array(K.mass_matrix(self.params, float(q[1]), float(q[2]))).reshape(3, 3)

    def gravity_torque(self, q: Array, gravity_body: Array) -> Array:
        """``G(q)`` (3,) (N m) for gravity ``gravity_body`` (m/s^2) in B (e.g. ``R_I_B^T (0, 0, -9.81)``)."""
        return self.nonlinear(q, np.zeros(3), gravity_body)

    def coriolis(self, q: Array, dq: Array) -> Array:
        """``C(q, dq) dq`` (3,) (N m): velocity-product torques (RNEA without gravity)."""
        return self.nonlinear(q, dq, np.zeros(3))

    def nonlinear(self, q: Array, dq: Array, gravity_body: Array) -> Array:
        """``n = C dq + G`` (3,) (N m) of eq:swing_leg_control, by recursive Newton-Euler with zero
        joint acceleration."""
        g, dq = np.asarray(gravity_body, float), np.asarray(dq, float)
        return np.array(K.nonlinear_torques(self.params, float(q[0]), float(q[1]), float(q[2]), float(dq[0]),
                                            float(dq[1]), float(dq[2]), float(g[0]), float(g[1]), float(g[2])))

    def operational_inertia(self, q: Array, damping: float = 1e-6) -> Array:
        """``Lambda = (J M^-1 J^T)^-1`` (3, 3) (kg), regularised near singular (straight-leg) poses."""
        q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
        _, J = K.foot_kinematics(self.params, q0, q1, q2)
        return K.operational_inertia(J, K.mass_matrix(self.params, q1, q2), float(damping))

    def swing_feedforward(self, q, dq, a_ref, gravity_body, damping: float = 1e-6):
        """``J^T Lambda (a_ref - Jdot dq) + n`` (3-tuple, N m) of eq:swing_leg_control, all in scalars.

        Args:
            q, dq: joint angles (rad) and rates (rad/s), three floats each.
            a_ref: reference foot acceleration in B (m/s^2), three floats.
            gravity_body: gravity in B (m/s^2), three floats.
        """
        return K.swing_feedforward(self.params, float(q[0]), float(q[1]), float(q[2]), float(dq[0]), float(dq[1]),
                                   float(dq[2]), float(a_ref[0]), float(a_ref[1]), float(a_ref[2]),
                                   float(gravity_body[0]), float(gravity_body[1]), float(gravity_body[2]),
                                   float(damping))


def leg_params(leg: LegDescription, index: int) -> Array:
    """Leg ``index``'s parameter row for ``leg_kernels`` (layout ``leg_kernels.N_PARAMS``): the
    description's front-right values, mirrored in y for the left legs and in x for the rear hips."""
    sx, sy = LEG_SIDES[index]
    prm = np.zeros(K.N_PARAMS)
    prm[K.HIP:K.HIP + 3] = (sx * leg.hip_x, sy * leg.hip_y, 0.0)
    prm[K.D_Y] = sy * leg.thigh_offset
    prm[K.L1], prm[K.L2] = leg.thigh_length, leg.calf_length
    for k, (link, flip_x) in enumerate(((leg.hip, True), (leg.thigh, False), (leg.calf, False))):
        cx, cy, cz = link.com
        prm[K.MASS + k] = link.mass
        prm[K.COM + 3 * k:K.COM + 3 * k + 3] = (sx * cx if flip_x else cx, -sy * cy, cz)
        prm[K.INERTIA + 3 * k:K.INERTIA + 3 * k + 3] = link.inertia
    prm[K.ARMATURE:K.ARMATURE + 3] = (leg.hip_joint.armature, leg.thigh_joint.armature, leg.calf_joint.armature)
    prm[K.LIMITS:K.LIMITS + 3] = (leg.hip_joint.torque_limit, leg.thigh_joint.torque_limit,
                                  leg.calf_joint.torque_limit)
    return prm


def make_leg_models(leg: LegDescription) -> list[LegModel]:
    """The four legs in ``LEG_NAMES`` order."""
    return [LegModel(leg, i) for i in range(4)]
