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

import numpy as np

from quadtrack.jit import jit

Array = np.ndarray


@jit
def quintic(s: float) -> tuple[float, float, float]:
    """``(b, b', b'')`` of the minimum-jerk blend at ``s`` (clipped to [0, 1])."""
    s = min(max(s, 0.0), 1.0)
    b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    db = 30.0 * s * s * (1.0 - s) ** 2
    ddb = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return b, db, ddb


@jit
def swing_point(p0, pf, duration: float, height: float, s: float) -> tuple[float, ...]:
    """One swing from ``p0`` to ``pf`` lasting ``duration`` (s) with apex ``height`` (m) above the
    higher end, at progress ``s`` in [0, 1]: position, velocity, acceleration as nine floats ``(p, v, a)``, for the
    torque loop (``p0``, ``pf``: three floats each as tuples, world (m); compiled, ``leg_kernels``
    calls it)."""
    T = duration
    s = min(max(s, 0.0), 1.0)
    b, db, ddb = quintic(s)
    dx, dy = pf[0] - p0[0], pf[1] - p0[1]
    apex = max(p0[2], pf[2]) + height
    if s < 0.5:
        lo, hi, u = p0[2], apex, 2.0 * s
    else:
        lo, hi, u = apex, pf[2], 2.0 * s - 1.0
    bz, dbz, ddbz = quintic(u)
    dz = hi - lo
    return (p0[0] + dx * b, p0[1] + dy * b, lo + dz * bz,
            dx * db / T, dy * db / T, dz * dbz * 2.0 / T,
            dx * ddb / (T * T), dy * ddb / (T * T), dz * ddbz * 4.0 / (T * T))
