"""Leg joint torques: eq:leg_control with the stance (eq:stance_leg_control) and swing
(eq:swing_leg_control) feed-forward terms.

For leg ``i`` with foot Jacobian ``J_i`` (body frame, ``leg_model``)::

    tau_i = J_i^T [K_p (p_ref - p) + K_d (v_ref - v)] + tau_ff          (eq:leg_control)
    stance:  tau_ff = J_i^T R_I_B^T (-f_i)                                (eq:stance_leg_control)
    swing:   tau_ff = J_i^T Lambda_i (a_ref - Jdot_i qd_i) + n_i          (eq:swing_leg_control)

``p, v`` are the foot position and velocity relative to the body, in B (``J qd``); ``f_i`` is the MPC's
ground reaction force on foot ``i`` in world axes, so the leg pushes on the ground with ``-f_i`` (the
paper writes ``f_i`` for the force the leg applies).  Stance and swing legs have separate gains
(the stance PD only damps the foot against its reference).  The output is clipped to the actuator
torque limits of the description — the last line of defence, after the MPC's force bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.locomotion.leg_model import LegModel

Array = np.ndarray


@dataclass(frozen=True)
class LegControlConfig:
    """Cartesian gains in the body frame.

    Attributes:
        kp_swing, kd_swing: swing PD gains (N/m, N s/m), (3,).
        kp_stance, kd_stance: stance PD gains (N/m, N s/m), (3,).
        swing_feedforward: include ``J^T Lambda (a_ref - Jdot qd) + n`` (eq:swing_leg_control).
        torque_scale: fraction of the actuator limit allowed at the output, in (0, 1].
    """

    kp_swing: tuple[float, float, float] = (600.0, 600.0, 600.0)
    kd_swing: tuple[float, float, float] = (15.0, 15.0, 15.0)
    kp_stance: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kd_stance: tuple[float, float, float] = (3.0, 3.0, 3.0)
    swing_feedforward: bool = True
    torque_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kp_swing", "kd_swing", "kp_stance", "kd_stance"):
            v = getattr(self, name)
            require(len(v) == 3 and all(g >= 0 for g in v), ConfigError,
                    f"leg gain {name} must be three values >= 0, got {v}")
        require(0 < self.torque_scale <= 1, ConfigError,
                f"torque_scale must be in (0, 1], got {self.torque_scale}")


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
    q = np.asarray(q, float).reshape(4, 3)
    dq = np.asarray(dq, float).reshape(4, 3)
    gravity_body = R_I_B.T @ np.array([0.0, 0.0, -9.81])
    tau = np.zeros((4, 3))
    for i, model in enumerate(models):
        J = model.jacobian(q[i])
        p = model.forward(q[i])
        v = J @ dq[i]
        if stance[i]:
            kp, kd = np.asarray(config.kp_stance), np.asarray(config.kd_stance)
            ff = J.T @ (R_I_B.T @ -np.asarray(grf_world[i], float))
        else:
            kp, kd = np.asarray(config.kp_swing), np.asarray(config.kd_swing)
            ff = np.zeros(3)
            if config.swing_feedforward:
                Lam = model.operational_inertia(q[i])
                ff = J.T @ Lam @ (ref.a[i] - model.jacobian_dot_qdot(q[i], dq[i])) + model.nonlinear(
                    q[i], dq[i], gravity_body)
        tau[i] = J.T @ (kp * (ref.p[i] - p) + kd * (ref.v[i] - v)) + ff
        limit = config.torque_scale * model.torque_limits
        tau[i] = np.clip(tau[i], -limit, limit)
    return tau.reshape(-1)
