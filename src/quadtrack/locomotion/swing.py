"""Swing-foot trajectory: quintic (minimum-jerk) blend in the plane, a quintic rise and fall in height.

With swing progress ``s = t / T`` in [0, 1] and the quintic ``b(s) = 10 s^3 - 15 s^4 + 6 s^5``
(``b(0) = 0``, ``b(1) = 1``, zero first and second derivatives at both ends)::

    p_xy(s) = p0_xy + (pf_xy - p0_xy) b(s)
    z(s)    = z0 + (z_apex - z0) b(2 s)            for s < 1/2
            = z_apex + (zf - z_apex) b(2 s - 1)     for s >= 1/2,     z_apex = max(z0, zf) + h

Velocity and acceleration are analytic: ``dp/dt = p'(s) / T``, ``d2p/dt2 = p''(s) / T^2``.  The foot
leaves and lands with zero velocity and acceleration, so the touchdown is soft and the PD and the
feed-forward of eq:swing_leg_control see a continuous reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require

Array = np.ndarray


def quintic(s: float) -> tuple[float, float, float]:
    """``(b, b', b'')`` of the minimum-jerk blend at ``s`` (clipped to [0, 1])."""
    s = min(max(s, 0.0), 1.0)
    b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    db = 30.0 * s * s * (1.0 - s) ** 2
    ddb = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return b, db, ddb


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
        p0, pf, T = np.asarray(self.p0, float), np.asarray(self.pf, float), self.duration
        s = min(max(s, 0.0), 1.0)
        b, db, ddb = quintic(s)
        p = np.empty(3)
        v = np.empty(3)
        a = np.empty(3)
        p[:2] = p0[:2] + (pf[:2] - p0[:2]) * b
        v[:2] = (pf[:2] - p0[:2]) * db / T
        a[:2] = (pf[:2] - p0[:2]) * ddb / (T * T)
        apex = max(p0[2], pf[2]) + self.height
        if s < 0.5:
            lo, hi, u = p0[2], apex, 2.0 * s
        else:
            lo, hi, u = apex, pf[2], 2.0 * s - 1.0
        bz, dbz, ddbz = quintic(u)
        p[2] = lo + (hi - lo) * bz
        v[2] = (hi - lo) * dbz * 2.0 / T
        a[2] = (hi - lo) * ddbz * 4.0 / (T * T)
        return p, v, a
