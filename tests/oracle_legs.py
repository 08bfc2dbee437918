"""Test front doors of the leg kernels: the four legs' control law and one swing, as arrays (the
loop calls the compiled kernels ``leg_kernels.leg_control_law`` / ``swing.swing_point`` itself)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.locomotion import leg_kernels as K
from quadtrack.locomotion.leg_control import LegControlConfig
from quadtrack.locomotion.leg_model import LegModel
from quadtrack.locomotion.swing import swing_point

Array = np.ndarray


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
