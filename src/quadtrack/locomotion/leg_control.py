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
The arithmetic is ``leg_kernels.leg_control_law`` (compiled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.robot.leg_chain_kernels import ANCHOR, DAMPING, FOOT

Array = np.ndarray


@dataclass(frozen=True)
class LegControlConfig:
    """Cartesian gains in the body frame.

    Attributes:
        kp_swing, kd_swing: swing PD gains (N/m, N s/m), (3,).
        kp_stance, kd_stance: stance PD gains (N/m, N s/m), (3,).
        swing_feedforward: include ``J^T Lambda (a_ref - Jdot qd) + n`` (eq:swing_leg_control).
        damping_compensation: add the model's joint viscous damping times the joint velocity,
            ``b dq`` (``leg_kernels.leg_control_law``), on the joints where it matters (below).
        damping_compensation_min: a joint's damping ``b_j`` is compensated where it is at least this
            fraction of the damping the swing law itself puts on the joint, ``min(kd_swing) l_j^2``
            (``l_j`` the joint's distance to the foot, m).  Menagerie's Unitree legs (2 N m s/rad,
            about 3x the law's on the knee) need it; the built-in legs' 0.1 N m s/rad (a tenth of
            the law's) do not, and compensating them raised the reference robot's line-0.3
            velocity error from 0.012 to 0.021 m/s.
        torque_scale: fraction of the actuator limit allowed at the output, in (0, 1].
    """

    kp_swing: tuple[float, float, float] = (600.0, 600.0, 600.0)
    kd_swing: tuple[float, float, float] = (15.0, 15.0, 15.0)
    kp_stance: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kd_stance: tuple[float, float, float] = (3.0, 3.0, 3.0)
    swing_feedforward: bool = True
    damping_compensation: bool = True
    damping_compensation_min: float = 0.25
    torque_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kp_swing", "kd_swing", "kp_stance", "kd_stance"):
            v = getattr(self, name)
            require(len(v) == 3 and all(g >= 0 for g in v), ConfigError,
                    f"leg gain {name} must be three values >= 0, got {v}")
        require(math.isfinite(self.damping_compensation_min) and self.damping_compensation_min >= 0, ConfigError,
                f"damping_compensation_min must be >= 0, got {self.damping_compensation_min}")
        require(0 < self.torque_scale <= 1, ConfigError,
                f"torque_scale must be in (0, 1], got {self.torque_scale}")

    def leg_params(self, rows) -> Array:
        """The leg parameter rows (4, N_PARAMS) the law uses: ``rows``, with the joints' damping kept
        only where it is compensated (:attr:`damping_compensation`, :attr:`damping_compensation_min`)."""
        params = np.array(rows, dtype=float)
        anchors = params[:, ANCHOR:ANCHOR + 9].reshape(4, 3, 3)
        lever = np.linalg.norm(params[:, None, FOOT:FOOT + 3] - anchors, axis=2)  # (4, 3) m
        b = params[:, DAMPING:DAMPING + 3]
        keep = self.damping_compensation & (b >= self.damping_compensation_min * min(self.kd_swing) * lever**2)
        params[:, DAMPING:DAMPING + 3] = np.where(keep, b, 0.0)
        return params

    def gain_rows(self) -> Array:
        """(4, 3) rows ``kp_stance, kd_stance, kp_swing, kd_swing`` for ``leg_kernels``."""
        return np.array([self.kp_stance, self.kd_stance, self.kp_swing, self.kd_swing], dtype=float)
