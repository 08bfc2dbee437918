"""Attitude from a 6-axis IMU: a Mahony complementary filter with gyro-bias estimation, run at the
estimator's rate (Mahony, Hamel, Pflimlin 2008, "Nonlinear complementary filters on the special
orthogonal group", the explicit complementary filter).

The gyro integrates the attitude; the accelerometer's direction, which is gravity's on average,
pulls roll and pitch back; yaw is what the gyro says (no magnetometer: it drifts with the
residual bias).  With ``v = R^T e_z`` the estimated gravity direction in the body and ``a`` the
measured specific force's direction::

    e      = a x v                                   (zero when they agree)
    b+     = b - k_i e dt                            (gyro bias, rad/s)
    omega  = gyro - b + k_p e
    q+     = q ⊗ exp(omega dt / 2),   then normalised

The correction is skipped while ``| |a| - g |`` exceeds ``accel_gate g`` (the body accelerating
hard).  Start-up: the first specific force within that gate sets roll and pitch (gravity's
direction), with the heading defined as 0; the bias starts at 0 (the IMU's turn-on bias is
calibrated before the robot stands up, ``sim.sensor_models``; what remains is estimated here for
roll and pitch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import GRAVITY, euler_zyx_to_quat, gravity_direction, quat_multiply
from quadtrack.jit import jit

Array = np.ndarray


@dataclass(frozen=True)
class AttitudeFilterConfig:
    """Attributes:
        kp: accelerometer correction gain (rad/s): the tilt follows gravity with time constant 1/kp.
        ki: bias estimation gain (rad/s^2).
        accel_gate: the correction pauses while the specific force's magnitude is off g by more than
            this fraction.
    """

    kp: float = 0.5
    ki: float = 0.02
    accel_gate: float = 0.3

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "accel_gate"):
            v = getattr(self, name)
            require(math.isfinite(v) and v >= 0, ConfigError, f"attitude filter {name} must be >= 0, got {v}")


@jit
def mahony_step(q, bias, gyro, accel, dt, kp, ki, gate):
    """One filter step (module docstring); returns the new quaternion ``(w, x, y, z)`` (4,), bias (3,)
    and the bias-corrected body rate ``gyro - b`` (3,) (rad/s)."""
    v = gravity_direction(q)  # R^T e_z
    vx, vy, vz = v[0], v[1], v[2]
    n = math.sqrt(accel[0] ** 2 + accel[1] ** 2 + accel[2] ** 2)
    ex = ey = ez = 0.0
    if n > 0.0 and abs(n - GRAVITY) <= gate * GRAVITY:
        ax, ay, az = accel[0] / n, accel[1] / n, accel[2] / n
        ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
    b = np.empty(3)
    b[0], b[1], b[2] = bias[0] - ki * ex * dt, bias[1] - ki * ey * dt, bias[2] - ki * ez * dt
    rate = np.empty(3)
    for k in range(3):
        rate[k] = gyro[k] - b[k]
    ox, oy, oz = rate[0] + kp * ex, rate[1] + kp * ey, rate[2] + kp * ez
    th = math.sqrt(ox * ox + oy * oy + oz * oz) * dt
    dq = np.empty(4)  # exp(omega dt / 2)
    if th > 0.0:
        s = math.sin(0.5 * th) / (th / dt)
        dq[0], dq[1], dq[2], dq[3] = math.cos(0.5 * th), ox * s, oy * s, oz * s
    else:
        dq[0], dq[1], dq[2], dq[3] = 1.0, 0.0, 0.0, 0.0
    out = quat_multiply(q, dq)
    m = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for k in range(4):
        out[k] /= m
    return out, b, rate


def tilt_quaternion(accel: Array) -> Array:
    """The quaternion ``(w, x, y, z)`` with zero yaw whose gravity direction ``R^T e_z`` is ``accel``'s."""
    a = np.asarray(accel, float)
    roll, pitch = math.atan2(a[1], a[2]), math.atan2(-a[0], math.hypot(a[1], a[2]))
    return euler_zyx_to_quat(0.0, pitch, roll)


class AttitudeFilter:
    """The controller's own attitude from gyro and accelerometer (module docstring).

    ``update(t, gyro, accel)`` returns ``(quat (w, x, y, z) (4,), body rate with the bias removed
    (rad/s) (3,))``.
    """

    def __init__(self, config: AttitudeFilterConfig | None = None) -> None:
        self.config = config or AttitudeFilterConfig()
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.bias = np.zeros(3)
        self._t_prev: float | None = None
        self.initialised = False

    def update(self, t: float, gyro: Array, accel: Array) -> tuple[Array, Array]:
        c = self.config
        gyro, accel = np.asarray(gyro, float), np.asarray(accel, float)
        if not self.initialised:
            # the robot settles on its feet first: the first sample that sees gravity alone sets the tilt
            if abs(float(np.linalg.norm(accel)) - GRAVITY) <= c.accel_gate * GRAVITY:
                self.q = tilt_quaternion(accel)
                self.initialised = True
            self._t_prev = t
            return self.q, gyro - self.bias
        dt = 0.0 if self._t_prev is None else max(t - self._t_prev, 0.0)
        self._t_prev = t
        self.q, self.bias, rate = mahony_step(self.q, self.bias, gyro, accel, dt, c.kp, c.ki, c.accel_gate)
        return self.q, rate
