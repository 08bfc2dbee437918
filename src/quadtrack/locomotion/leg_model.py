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
simulator handle, and is checked against MuJoCo's own fixed-base dynamics in the tests.  The loop
calls the compiled kernels itself (``leg_kernels.leg_control_law``); :class:`LegModel` holds a leg's
parameter row and what the estimator and the SRB model ask of it (the foot position, the links'
mass moment).  The array front doors of the other kernels (Jacobian, ``M``, ``n``, ``Lambda``, the
swing feed-forward), which only the tests call, are ``tests/oracle_legs.LegDynamics``.
"""

from __future__ import annotations

import numpy as np

from quadtrack.locomotion import leg_kernels as K
from quadtrack.robot.leg_chain import LegChain

Array = np.ndarray


class LegModel:
    """Kinematics and dynamics of one leg (a ``LegChain``) in the body frame.

    The formulas are ``leg_chain_kernels``' (compiled); this class holds the leg's parameter row
    ``params`` and wraps the kernels the loop needs in arrays.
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

    def forward(self, q: Array) -> Array:
        """Foot centre in B (m), (3,) (the estimator's leg kinematics)."""
        p, _ = K.foot_kinematics(self.params, float(q[0]), float(q[1]), float(q[2]))
        return np.array(p)

    def mass_moment(self, q: Array) -> Array:
        """``sum_k m_k c_k`` (3,) (kg m): the first mass moment of the leg's links in B (the SRB model's
        body centre of mass)."""
        return np.array(K.mass_moment(self.params, float(q[0]), float(q[1]), float(q[2])))


def make_leg_models(legs) -> list[LegModel]:
    """The four legs in ``LEG_NAMES`` order, from ``RobotDescription.leg_chains`` (or the builder's
    ``LegDescription``, mirrored)."""
    chains = legs if isinstance(legs, (tuple, list)) else [legs] * 4
    return [LegModel(chain, i) for i, chain in enumerate(chains)]
