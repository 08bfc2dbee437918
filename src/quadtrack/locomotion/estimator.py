"""Linear Kalman filter for base position and velocity (the MIT Cheetah line; Bloesch et al. 2013
in its linear form), run at 400 Hz.

Attitude ``R_I_B`` and body rate are inputs: the IMU's orientation output and gyro, or, for a 6-axis
IMU, the controller's attitude filter and its bias-corrected rate (``attitude_filter``); the
filter estimates the 18-state ``x = [p (3), v (3), p_f1..p_f4 (12)]`` in the world frame, with the
IMU acceleration as the input of a constant-acceleration model::

    a     = R_I_B a_imu + g,        g = (0, 0, -9.81)      (a_imu: specific force, +9.81 z_B at rest)
    p+    = p + v dt + a dt^2 / 2,  v+ = v + a dt,
    p_f+  = p_f + (w_calf x r e_z + (1 - trust) (v + R_I_B u_i - w_calf x r e_z)) dt,
            u_i = omega_B x p_i^B + J_i qd_i

(a stance foot's centre rolls with its calf, a swinging one moves at its kinematic velocity: the
feet move as the velocity rows below say, so the position rows never pull the base against the
velocity it integrates; feet held still would pull the base back by the rolled distance every stance
and by the swinging foot's lag every touchdown, a position short of the distance walked)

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

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import quat_to_matrix
from quadtrack.locomotion import estimator_kernels as EK

Array = np.ndarray

#: the longest interval one update integrates, in nominal periods (0.1 s at 400 Hz)
MAX_GAP_PERIODS = 40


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

    def kernel_vector(self) -> Array:
        """The noise model in ``estimator_kernels``' layout (9,)."""
        return np.array([self.accel_noise, self.position_process, self.foot_process, self.foot_position_noise,
                         self.foot_velocity_noise, self.foot_height_noise, self.swing_noise, self.ground_height,
                         self.foot_radius])


@dataclass(slots=True)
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
        C = np.zeros((28, self.NX))
        for i in range(4):
            C[3 * i:3 * i + 3, 0:3] = -np.eye(3)
            C[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = np.eye(3)
            C[12 + 3 * i:15 + 3 * i, 3:6] = np.eye(3)
            C[24 + i, 8 + 3 * i] = 1.0
        self._C = C
        self._c_cols, self._c_vals = sparse_rows(C)
        self._params = np.array([leg.params for leg in legs])
        self._noise = self.config.kernel_vector()
        self.model = EK.FilterModel(self._params, self._noise, self._c_cols, self._c_vals)
        self._dt = self.config.dt

    def reset(self, position: Array, velocity: Array, R_I_B: Array, q_legs: Array) -> None:
        """Start from a base position and velocity (world), with the feet where the kinematics put them."""
        self.x = np.zeros(self.NX)  # a new array: earlier estimates keep views of the old one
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
        return EK.leg_measurement(self._params, np.ascontiguousarray(R, dtype=float), np.asarray(gyro, float),
                                  _flat12(q), _flat12(dq),
                                  np.asarray(weight, float), self._noise)

    def update(self, t: float, imu_quat: Array, gyro: Array, accel: Array, q_legs: Array, dq_legs: Array,
               trust: Array) -> BaseEstimate:
        """One filter step with IMU ``(quat (w, x, y, z), gyro (rad/s), specific force (m/s^2))`` in B,
        leg joints (12,) and per-foot contact ``trust`` (4,) in [0, 1]."""
        c = self.config
        gyro = np.asarray(gyro, float)
        if not self._initialised:
            # stand-in start: base over its feet at the kinematic height, at rest
            R = quat_to_matrix(np.asarray(imu_quat, float))
            q = np.asarray(q_legs, float).reshape(4, 3)
            feet_B = np.array([leg.forward(q[i]) for i, leg in enumerate(self.legs)])
            z0 = c.ground_height + c.foot_radius - float(np.mean((R @ feet_B.T)[2]))
            self.reset(np.array([0.0, 0.0, z0]), np.zeros(3), R, q_legs)

        # the measured interval: a 400 Hz clock on a 1 kHz physics step ticks every 2 or 3 ms, and a
        # controller on the wall clock that dropped stale samples (ros2.remote_robot) integrates
        # the whole gap between the stamps; at most MAX_GAP_PERIODS periods (a robot paused longer)
        dt = self._dt
        if self._t_prev is not None and t > self._t_prev:
            dt = min(t - self._t_prev, MAX_GAP_PERIODS * dt)
        self._t_prev = t
        x, self.P, R, extras = EK.filter_step(
            self.model, self.x, self.P, np.asarray(imu_quat, float), np.asarray(accel, float), gyro,
            _flat12(q_legs), _flat12(dq_legs), np.asarray(trust, float), dt)
        self.x = x
        # views of arrays the kernel has just made: self.x is replaced, never written in place
        self.estimate = BaseEstimate(t, x[0:3], x[3:6], R, extras[0:3], gyro.copy(), extras[3:6],
                                     x[6:].reshape(4, 3), extras[6:9])
        return self.estimate


def _flat12(x) -> Array:
    x = np.asarray(x, float)
    return x if x.shape == (12,) else x.reshape(12)


def sparse_rows(C: Array) -> tuple[Array, Array]:
    """The nonzeros of each row of ``C``: columns (rows, w) int64 and values (rows, w), zero-padded
    to the widest row ``w``."""
    nnz = [np.flatnonzero(row) for row in C]
    w = max(len(n) for n in nnz)
    cols, vals = np.zeros((C.shape[0], w), dtype=np.int64), np.zeros((C.shape[0], w))
    for r, n in enumerate(nnz):
        cols[r, :len(n)], vals[r, :len(n)] = n, C[r, n]
    return cols, vals
