"""Per-leg kinematics and fixed-base dynamics: the controller's own leg model.

Each leg is a general three-hinge chain (``robot.leg_chain.LegChain``: joint anchors, axes, foot
sphere and link inertias read from the compiled model, in the body frame B; any offsets, axis
directions and knee direction, each leg its own).  Its formulas are ``robot.leg_chain_kernels``'
(compiled, scalar): the foot position, its Jacobian ``J = dp/dq`` (column ``j``: ``a_j x (p - o_j)``),
``Jdot dq``, and the fixed-base dynamics (the paper's eq:swing_leg_control is written in B and
neglects the base motion)::

    M(q) qdd + n(q, dq) = tau,   M = sum_k m_k Jv_k^T Jv_k + Jw_k^T I_k Jw_k + diag(armature)
    n = C(q, dq) dq + G(q),      G = -sum_k m_k Jv_k^T g_B

with ``Jv_k, Jw_k`` the Jacobians of link ``k``'s CoM and ``g_B`` gravity in B (from the estimated
attitude); ``n`` comes from recursive Newton-Euler with zero joint acceleration.

This model, not a MuJoCo model, is the controller's: it is fed the estimated state only, costs no
simulator handle, and is checked against MuJoCo's own fixed-base dynamics in the tests.
"""

from __future__ import annotations

import numpy as np

from quadtrack.locomotion import leg_kernels as K
from quadtrack.robot.leg_chain import LegChain
from quadtrack.robot.leg_chain_kernels import link_angular_velocity

Array = np.ndarray


class LegModel:
    """Kinematics and dynamics of one leg (a ``LegChain``) in the body frame.

    The formulas are ``leg_chain_kernels``' (compiled); this class holds the leg's parameter row
    ``params`` and wraps the kernels in arrays.
    """

    def __init__(self, chain, index: int) -> None:
        """``chain``: the leg's ``LegChain``, or the builder's ``LegDescription`` (its leg ``index``)."""
        if not isinstance(chain, LegChain):
            chain = LegChain.from_leg_description(chain, index)
        self.chain = chain
        self.index = index
        self.shoulder = chain.shoulder
        self.torque_limits = chain.torque_limits
        self.params = chain.params()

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
        return np.array(link_angular_velocity(self.params, float(q[0]), float(q[1]), float(q[2]), float(dq[0]),
                                              float(dq[1]), float(dq[2])))

    def jacobian_dot_qdot(self, q: Array, dq: Array) -> Array:
        """``Jdot dq`` (3,) (m/s^2): the foot's acceleration in B at zero joint acceleration."""
        return np.array(K.jdot_qdot(self.params, float(q[0]), float(q[1]), float(q[2]),
                                    float(dq[0]), float(dq[1]), float(dq[2])))

    def inverse(self, p: Array, q_guess: Array | None = None) -> Array:
        """Joint angles (3,) placing the foot centre at ``p`` (B, m) by damped Newton steps from
        ``q_guess`` (default: the leg's bent first guess, its own knee direction)."""
        return self.chain.inverse(p, q_guess)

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


def make_leg_models(legs) -> list[LegModel]:
    """The four legs in ``LEG_NAMES`` order, from ``RobotDescription.leg_chains`` (or the builder's
    ``LegDescription``, mirrored)."""
    chains = legs if isinstance(legs, (tuple, list)) else [legs] * 4
    return [LegModel(chain, i) for i, chain in enumerate(chains)]
