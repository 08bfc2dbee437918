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
    # Plain floats per leg: at 3x3 size numpy's per-call overhead dominates (500 Hz loop).
    q = np.asarray(q, float).reshape(4, 3).tolist()
    dq = np.asarray(dq, float).reshape(4, 3).tolist()
    R = np.asarray(R_I_B, float)
    Rl = R.tolist()
    # R_I_B^T (0, 0, -9.81): gravity in B
    gravity_body = (-9.81 * Rl[2][0], -9.81 * Rl[2][1], -9.81 * Rl[2][2])
    # R_I_B^T (-f_i) for all feet at once: (4, 3)
    f_body = (np.asarray(grf_world, float) @ -R).tolist()
    ref_p, ref_v, ref_a = (np.asarray(x, float).tolist() for x in (ref.p, ref.v, ref.a))
    kp_st, kd_st, kp_sw, kd_sw = config.kp_stance, config.kd_stance, config.kp_swing, config.kd_swing
    scale = config.torque_scale
    tau = [0.0] * 12
    for i, model in enumerate(models):
        qi, dqi = q[i], dq[i]
        p, J = model.foot_terms(qi)
        d0, d1, d2 = dqi
        v = (J[0] * d0 + J[1] * d1 + J[2] * d2, J[3] * d0 + J[4] * d1 + J[5] * d2,
             J[6] * d0 + J[7] * d1 + J[8] * d2)
        if stance[i]:
            kp, kd = kp_st, kd_st
            ff = f_body[i]
            # J^T f_B
            ff = (J[0] * ff[0] + J[3] * ff[1] + J[6] * ff[2], J[1] * ff[0] + J[4] * ff[1] + J[7] * ff[2],
                  J[2] * ff[0] + J[5] * ff[1] + J[8] * ff[2])
        else:
            kp, kd = kp_sw, kd_sw
            ff = (model.swing_feedforward(qi, dqi, ref_a[i], gravity_body) if config.swing_feedforward
                  else (0.0, 0.0, 0.0))
        rp, rv = ref_p[i], ref_v[i]
        e0 = kp[0] * (rp[0] - p[0]) + kd[0] * (rv[0] - v[0])
        e1 = kp[1] * (rp[1] - p[1]) + kd[1] * (rv[1] - v[1])
        e2 = kp[2] * (rp[2] - p[2]) + kd[2] * (rv[2] - v[2])
        t0 = J[0] * e0 + J[3] * e1 + J[6] * e2 + ff[0]
        t1 = J[1] * e0 + J[4] * e1 + J[7] * e2 + ff[1]
        t2 = J[2] * e0 + J[5] * e1 + J[8] * e2 + ff[2]
        # clip to the actuator limits (as np.clip: min(max(x, -l), l))
        l0, l1, l2 = (scale * v for v in model.torque_limits_t)
        tau[3 * i] = min(max(t0, -l0), l0)
        tau[3 * i + 1] = min(max(t1, -l1), l1)
        tau[3 * i + 2] = min(max(t2, -l2), l2)
    return np.array(tau)
