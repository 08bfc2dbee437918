"""Linear Kalman filter for base position and velocity (the MIT Cheetah line; Bloesch et al. 2013
in its linear form), run at 400 Hz.

Attitude ``R_I_B`` and body rate come straight from the IMU (its orientation output and gyro); the
filter estimates the 18-state ``x = [p (3), v (3), p_f1..p_f4 (12)]`` in the world frame, with the
IMU acceleration as the input of a constant-acceleration model::

    a     = R_I_B a_imu + g,        g = (0, 0, -9.81)      (a_imu: specific force, +9.81 z_B at rest)
    p+    = p + v dt + a dt^2 / 2,  v+ = v + a dt,  p_f+ = p_f

and the leg kinematics of the stance feet as measurements (28 rows); ``dt`` is the measured interval
between updates (nominally ``1 / rate_hz``)::

    p_f,i - p       = R_I_B p_i^B                              (foot relative to the base)
    v               = w_calf x r e_z - R_I_B (omega_B x p_i^B + J_i qd_i)
                                        (a stance foot rolls without slipping; w_calf its world rate)
    p_f,i,z         = ground height + foot radius               (flat ground)

A swinging foot's rows get a large measurement noise and its position a large process noise, so it
neither drives the estimate nor keeps a stale position; ``trust`` in [0, 1] blends between the two
(1 = firm stance).  The base position in the plane is observable only relative to where the feet
were first placed, which is the nature of leg odometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import matrix_to_euler_zyx, quat_to_matrix

Array = np.ndarray


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise model (standard deviations) and rate.

    Attributes:
        rate_hz: update rate (Hz).
        accel_noise: IMU acceleration process noise (m/s^2).
        position_process: base position process noise (m/s^0.5).
        foot_process: stance foot position process noise (m/s^0.5).
        foot_position_noise: leg kinematics position measurement noise (m).
        foot_velocity_noise: leg kinematics velocity measurement noise (m/s).
        foot_height_noise: flat-ground height measurement noise (m).
        swing_noise: variance factor ``k``: an untrusted foot's process noise and measurement rows
            are scaled by ``1 + (1 - trust) k`` (MIT Cheetah's "high suspect number").
        ground_height, foot_radius: contact height of a foot centre (m).
    """

    rate_hz: float = 400.0
    accel_noise: float = 0.5
    position_process: float = 0.02
    foot_process: float = 0.002
    foot_position_noise: float = 0.005
    foot_velocity_noise: float = 0.05
    foot_height_noise: float = 0.005
    swing_noise: float = 1000.0
    ground_height: float = 0.0
    foot_radius: float = 0.0265

    def __post_init__(self) -> None:
        require(10 <= self.rate_hz <= 10000, ConfigError, f"estimator rate must be in [10, 10000] Hz, got "
                                                          f"{self.rate_hz}")
        for name in ("accel_noise", "position_process", "foot_process", "foot_position_noise",
                     "foot_velocity_noise", "foot_height_noise", "swing_noise"):
            require(getattr(self, name) > 0, ConfigError, f"estimator {name} must be > 0")

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


@dataclass
class BaseEstimate:
    """The estimated base state.

    Attributes:
        t: time of the estimate (s).
        position: body frame origin, world (m), (3,).  velocity: its world velocity (m/s), (3,).
        R_I_B: attitude (3, 3).  rpy: roll, pitch, yaw (rad), (3,).
        omega_body: body rate in B (rad/s), (3,).  omega_world: ``R_I_B omega_body`` (rad/s), (3,).
        feet: estimated world foot positions (4, 3) (m).
        velocity_std: 1-sigma of the velocity estimate (m/s), (3,).
    """

    t: float
    position: Array
    velocity: Array
    R_I_B: Array
    rpy: Array
    omega_body: Array
    omega_world: Array
    feet: Array
    velocity_std: Array

    @property
    def velocity_body(self) -> Array:
        return self.R_I_B.T @ self.velocity


class LinearKalmanEstimator:
    """Leg-odometry Kalman filter.

    Args:
        legs: the four ``leg_model.LegModel``.
        config: noise and rate.
    """

    NX = 18

    def __init__(self, legs, config: EstimatorConfig | None = None) -> None:
        self.legs = legs
        self.config = config or EstimatorConfig()
        self.x = np.zeros(self.NX)
        self.P = np.eye(self.NX)
        self._initialised = False
        self._t_prev: float | None = None
        self.estimate: BaseEstimate | None = None
        c = self.config
        dt = c.dt
        self._A = np.eye(self.NX)
        self._A[0:3, 3:6] = dt * np.eye(3)
        self._B = np.zeros((self.NX, 3))
        self._B[0:3] = 0.5 * dt * dt * np.eye(3)
        self._B[3:6] = dt * np.eye(3)
        C = np.zeros((28, self.NX))
        for i in range(4):
            C[3 * i:3 * i + 3, 0:3] = -np.eye(3)
            C[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = np.eye(3)
            C[12 + 3 * i:15 + 3 * i, 3:6] = np.eye(3)
            C[24 + i, 8 + 3 * i] = 1.0
        self._C = C
        # flat indices of the dt-dependent diagonals of A (p <- v) and B (p, v <- a)
        i3 = np.arange(3)
        self._A_dt = i3 * self.NX + i3 + 3
        self._B_h2 = i3 * 3 + i3
        self._B_dt = (i3 + 3) * 3 + i3
        self._eye = np.eye(self.NX)

    def reset(self, position: Array, velocity: Array, R_I_B: Array, q_legs: Array) -> None:
        """Start from a base position and velocity (world), with the feet where the kinematics put them."""
        self.x[:] = 0.0
        self.x[0:3] = position
        self.x[3:6] = velocity
        q = np.asarray(q_legs, float).reshape(4, 3)
        for i, leg in enumerate(self.legs):
            self.x[6 + 3 * i:9 + 3 * i] = np.asarray(position) + R_I_B @ leg.forward(q[i])
        self.P = np.diag([1e-4] * 3 + [1e-2] * 3 + [1e-3] * 12)
        self._initialised = True
        self._t_prev = None

    def measurement(self, R: Array, gyro: Array, q: Array, dq: Array, weight: Array) -> tuple[Array, Array]:
        """Leg-kinematics measurement ``y`` (28,) and its noise variances ``r`` (28,).

        Rows: ``R p_i^B`` (12), ``w_calf,i x r e_z - R (omega_B x p_i^B + J_i qd_i)`` (12), foot height (4);
        ``weight`` (4,) scales each foot's variances (``1 + (1 - trust) k``).  ``q``, ``dq``: (4, 3).
        """
        c = self.config
        # Plain floats, foot by foot: at this size each numpy call (about 1-3 us) costs more than the
        # arithmetic it does, and the filter runs at 400 Hz.
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R, float).tolist()
        g0, g1, g2 = (float(v) for v in gyro)
        rad = c.foot_radius
        y = [0.0] * 28
        for i, (leg, qi, dqi) in enumerate(zip(self.legs, np.asarray(q, float).tolist(),
                                                np.asarray(dq, float).tolist(), strict=True)):
            (px, py, pz), J = leg.foot_terms(qi)
            d0, d1, d2 = dqi
            y[3 * i] = r00 * px + r01 * py + r02 * pz                 # R p_i^B
            y[3 * i + 1] = r10 * px + r11 * py + r12 * pz
            y[3 * i + 2] = r20 * px + r21 * py + r22 * pz
            # the foot sphere rolls on the ground: its centre moves at w_calf x (0, 0, r), not at zero.
            # calf rate relative to B: (qd_0, cos q_0 (qd_1 + qd_2), sin q_0 (qd_1 + qd_2))
            ws = d1 + d2
            wx, wy, wz = g0 + d0, g1 + math.cos(qi[0]) * ws, g2 + math.sin(qi[0]) * ws
            roll_x = (r10 * wx + r11 * wy + r12 * wz) * rad           # (R w)_y r
            roll_y = -(r00 * wx + r01 * wy + r02 * wz) * rad          # -(R w)_x r
            # u = omega_B x p_i^B + J_i qd_i, in B
            ux = (g1 * pz - g2 * py) + (J[0] * d0 + J[1] * d1 + J[2] * d2)
            uy = (g2 * px - g0 * pz) + (J[3] * d0 + J[4] * d1 + J[5] * d2)
            uz = (g0 * py - g1 * px) + (J[6] * d0 + J[7] * d1 + J[8] * d2)
            y[12 + 3 * i] = roll_x - (r00 * ux + r01 * uy + r02 * uz)
            y[13 + 3 * i] = roll_y - (r10 * ux + r11 * uy + r12 * uz)
            y[14 + 3 * i] = 0.0 - (r20 * ux + r21 * uy + r22 * uz)
            y[24 + i] = c.ground_height + rad
        y = np.array(y)
        weight = np.asarray(weight, float).tolist()
        sp, sv, sh = c.foot_position_noise ** 2, c.foot_velocity_noise ** 2, c.foot_height_noise ** 2
        r = [w * sp for w in weight for _ in range(3)] + [w * sv for w in weight for _ in range(3)] \
            + [w * sh for w in weight]
        r = np.array(r)
        return y, r

    def update(self, t: float, imu_quat: Array, gyro: Array, accel: Array, q_legs: Array, dq_legs: Array,
               trust: Array) -> BaseEstimate:
        """One filter step with IMU ``(quat (w, x, y, z), gyro (rad/s), specific force (m/s^2))`` in B,
        leg joints (12,) and per-foot contact ``trust`` (4,) in [0, 1]."""
        c = self.config
        R = quat_to_matrix(imu_quat)
        gyro = np.asarray(gyro, float)
        q = np.asarray(q_legs, float).reshape(4, 3)
        dq = np.asarray(dq_legs, float).reshape(4, 3)
        trust = np.minimum(np.maximum(np.asarray(trust, float), 0.0), 1.0)  # clip to [0, 1]
        if not self._initialised:
            # stand-in start: base over its feet at the kinematic height, at rest
            feet_B = np.array([leg.forward(q[i]) for i, leg in enumerate(self.legs)])
            z0 = c.ground_height + c.foot_radius - float(np.mean((R @ feet_B.T)[2]))
            self.reset(np.array([0.0, 0.0, z0]), np.zeros(3), R, q_legs)

        # the measured interval: a 400 Hz clock on a 1 kHz physics step ticks every 2 or 3 ms
        dt = c.dt
        if self._t_prev is not None and 0.0 < t - self._t_prev < 5.0 * c.dt:
            dt = t - self._t_prev
        self._t_prev = t
        # only the diagonals of the dt blocks change (no eye(3) temporaries)
        self._A.flat[self._A_dt] = dt
        self._B.flat[self._B_h2] = 0.5 * dt * dt
        self._B.flat[self._B_dt] = dt
        a_world = R @ np.asarray(accel, float)
        a_world[2] -= 9.81
        self.x = self._A @ self.x + self._B @ a_world
        # an untrusted (swinging) foot is free to move wherever the kinematics will put it
        weight = [1.0 + (1.0 - w) * c.swing_noise for w in trust.tolist()]   # (4,)
        qp, qv = dt * c.position_process ** 2, dt * c.accel_noise ** 2
        qf = dt * c.foot_process ** 2
        Q = [qp, qp, qp, qv, qv, qv]
        for w in weight:
            Q += [qf * w] * 3
        self.P = self._A @ self.P @ self._A.T
        self.P.flat[::self.NX + 1] += Q                                 # + diag(Q)

        y, r = self.measurement(R, gyro, q, dq, weight)
        C = self._C
        CP = C @ self.P
        S = CP @ C.T
        S.flat[::29] += r                                               # + diag(r)
        K = _spd_solve(S, CP).T
        self.x = self.x + K @ (y - C @ self.x)
        self.P = (self._eye - K @ C) @ self.P
        self.P = 0.5 * (self.P + self.P.T)

        self.estimate = BaseEstimate(
            t=t, position=self.x[0:3].copy(), velocity=self.x[3:6].copy(), R_I_B=R,
            rpy=matrix_to_euler_zyx(R)[::-1].copy(), omega_body=gyro.copy(), omega_world=R @ gyro,
            feet=self.x[6:].reshape(4, 3).copy(), velocity_std=np.sqrt(np.diag(self.P)[3:6]),
        )
        return self.estimate


def _spd_solve(S: Array, B: Array) -> Array:
    """``S^-1 B`` for a symmetric positive definite ``S`` (the innovation covariance ``C P C^T + R``)
    by LAPACK's Cholesky solve, which at 28 x 28 costs about half of ``np.linalg.solve``'s LU with
    its checks; falls back to the LU solve should ``S`` not be numerically positive definite."""
    _, x, info = _dposv(S, B, lower=1)
    return x if info == 0 else np.linalg.solve(S, B)
