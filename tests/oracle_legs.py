"""Test front doors of the leg kernels: one leg's kinematics and fixed-base dynamics, the four legs'
control law and one swing, as arrays (the loop calls the compiled kernels
``leg_kernels.leg_control_law`` / ``swing.swing_point`` itself)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.locomotion import leg_kernels as K
from quadtrack.locomotion.leg_control import LegControlConfig
from quadtrack.locomotion.leg_model import LegModel
from quadtrack.locomotion.swing import swing_point
from quadtrack.robot.leg_chain_kernels import link_angular_velocity

Array = np.ndarray


class LegDynamics(LegModel):
    """A leg's kinematics and fixed-base dynamics (``locomotion.leg_model``'s docstring) as arrays:
    the kernels the control law compiles together, one at a time, for finite-difference and MuJoCo
    checks."""

    # ---------------------------------------------------------------- kinematics
    def _foot(self, q: Array) -> tuple[Array, Array]:
        p, J = K.foot_kinematics(self.params, float(q[0]), float(q[1]), float(q[2]))
        return np.array(p), np.array(J).reshape(3, 3)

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


def make_leg_dynamics(legs) -> list[LegDynamics]:
    """The four legs as :class:`LegDynamics` (``leg_model.make_leg_models``' arguments)."""
    chains = legs if isinstance(legs, (tuple, list)) else [legs] * 4
    return [LegDynamics(chain, i) for i, chain in enumerate(chains)]


@dataclass
class LegReference:
    """References of the four feet in B: position (m), velocity (m/s), acceleration (m/s^2), each (4, 3)."""

    p: Array
    v: Array
    a: Array


def leg_torques(
    models: list[LegModel],
    q: Array,
    dq: Array,
    stance: Array,
    ref: LegReference,
    grf_world: Array,
    R_I_B: Array,
    config: LegControlConfig,
) -> Array:
    """Joint torques (12,) (N m) in ``LEG_NAMES`` order.

    Args:
        models: the four leg models.  q, dq: leg joints (12,) (rad, rad/s).
        stance: (4,) bool, which legs apply the MPC force.
        ref: foot references in B.  grf_world: MPC ground reaction forces (4, 3), world (N).
        R_I_B: estimated base attitude (3, 3).
    """
    params = config.leg_params([m.params for m in models])
    return K.leg_control_law(params, np.asarray(q, float).reshape(12), np.asarray(dq, float).reshape(12),
                             np.asarray(stance, dtype=np.bool_), _f64(ref.p), _f64(ref.v), _f64(ref.a),
                             _f64(grf_world), _f64(R_I_B), config.gain_rows(), bool(config.swing_feedforward),
                             float(config.torque_scale))


def _f64(x) -> Array:
    # one memory layout for the compiled kernel (one specialisation, no copies when already right)
    return np.ascontiguousarray(x, dtype=float)


@dataclass(frozen=True)
class SwingTrajectory:
    """One swing from ``p0`` to ``pf`` (world, m, (3,)) lasting ``duration`` (s) with apex ``height`` (m)."""

    p0: Array
    pf: Array
    duration: float
    height: float = 0.08

    def __post_init__(self) -> None:
        require(self.duration > 0, ConfigError, f"swing duration must be > 0 s, got {self.duration}")
        require(self.height >= 0, ConfigError, f"swing height must be >= 0 m, got {self.height}")

    def evaluate(self, s: float) -> tuple[Array, Array, Array]:
        """Position (m), velocity (m/s), acceleration (m/s^2), each (3,), at progress ``s`` in [0, 1]."""
        p0, pf = tuple(np.asarray(self.p0, float).tolist()), tuple(np.asarray(self.pf, float).tolist())
        out = swing_point(p0, pf, float(self.duration), float(self.height), float(s))
        return np.array(out[0:3]), np.array(out[3:6]), np.array(out[6:9])
