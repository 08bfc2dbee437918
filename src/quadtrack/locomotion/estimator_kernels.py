"""Compiled steps of the leg-odometry Kalman filter (``estimator``): attitude from the IMU
quaternion, the leg-kinematics measurement and one predict/update of the 18-state filter.

The filter runs at 400 Hz; in Python its cost was the interpreter's per-operation overhead on
18 x 18 and 28 x 18 matrices, so the whole step is one kernel (``quadtrack.jit``).  The equations
are the module docstring's of ``estimator``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quadtrack.geometry import GRAVITY, matrix_to_euler_zyx, quat_to_matrix
from quadtrack.jit import jit
from quadtrack.locomotion.leg_kernels import foot_kinematics

Array = np.ndarray

#: Layout of the noise vector ``noise`` (``EstimatorConfig.kernel_vector``).
ACCEL, POSITION_PROCESS, FOOT_PROCESS, FOOT_POSITION, FOOT_VELOCITY, FOOT_HEIGHT, SWING, GROUND, RADIUS = range(9)


@jit
def foot_rolling_velocity(R, gyro, q, dq, radius, i):
    """World velocity ``w_calf,i x r e_z`` (x, y components; z is 0) of foot ``i``'s sphere centre
    as it rolls without slipping on flat ground (m/s).

    ``w_calf,i = R (omega_B + w_calf,i^B)`` with the calf rate relative to B
    ``(qd_0, cos q_0 (qd_1 + qd_2), sin q_0 (qd_1 + qd_2))``; ``q``, ``dq``: (12,).
    """
    q0, d0, ws = q[3 * i], dq[3 * i], dq[3 * i + 1] + dq[3 * i + 2]
    wx, wy, wz = gyro[0] + d0, gyro[1] + math.cos(q0) * ws, gyro[2] + math.sin(q0) * ws
    roll_x = (R[1, 0] * wx + R[1, 1] * wy + R[1, 2] * wz) * radius           # (R w)_y r
    roll_y = -(R[0, 0] * wx + R[0, 1] * wy + R[0, 2] * wz) * radius          # -(R w)_x r
    return roll_x, roll_y


@jit
def leg_measurement(params, R, gyro, q, dq, weight, noise):
    """Measurement ``y`` (28,) and noise variances ``r`` (28,) of the four feet.

    Rows: ``R p_i^B`` (12), ``w_calf,i x r e_z - R (omega_B x p_i^B + J_i qd_i)`` (12), foot height (4);
    each foot's variances are scaled by its ``weight`` (``1 + (1 - trust) k``).  ``q``, ``dq``: (12,).
    """
    y, r = np.empty(28), np.empty(28)
    g0, g1, g2 = gyro[0], gyro[1], gyro[2]
    rad = noise[RADIUS]
    sp, sv, sh = noise[FOOT_POSITION] ** 2, noise[FOOT_VELOCITY] ** 2, noise[FOOT_HEIGHT] ** 2
    for i in range(4):
        q0 = q[3 * i]
        d0, d1, d2 = dq[3 * i], dq[3 * i + 1], dq[3 * i + 2]
        p, J = foot_kinematics(params[i], q0, q[3 * i + 1], q[3 * i + 2])
        px, py, pz = p
        for k in range(3):
            y[3 * i + k] = R[k, 0] * px + R[k, 1] * py + R[k, 2] * pz       # R p_i^B
        # the foot sphere rolls on the ground: its centre moves at w_calf x (0, 0, r), not at zero
        roll_x, roll_y = foot_rolling_velocity(R, gyro, q, dq, rad, i)
        # u = omega_B x p_i^B + J_i qd_i, in B
        ux = (g1 * pz - g2 * py) + (J[0] * d0 + J[1] * d1 + J[2] * d2)
        uy = (g2 * px - g0 * pz) + (J[3] * d0 + J[4] * d1 + J[5] * d2)
        uz = (g0 * py - g1 * px) + (J[6] * d0 + J[7] * d1 + J[8] * d2)
        y[12 + 3 * i] = roll_x - (R[0, 0] * ux + R[0, 1] * uy + R[0, 2] * uz)
        y[13 + 3 * i] = roll_y - (R[1, 0] * ux + R[1, 1] * uy + R[1, 2] * uz)
        y[14 + 3 * i] = 0.0 - (R[2, 0] * ux + R[2, 1] * uy + R[2, 2] * uz)
        y[24 + i] = noise[GROUND] + rad
        w = weight[i]
        for k in range(3):
            r[3 * i + k] = w * sp
            r[12 + 3 * i + k] = w * sv
        r[24 + i] = w * sh
    return y, r


class FilterModel(NamedTuple):
    """The filter's constants (built once from the legs and ``EstimatorConfig``).

    Attributes:
        params: (4, N_PARAMS) leg parameter rows (``leg_kernels``).
        noise: the noise model (9,) in this module's layout (``EstimatorConfig.kernel_vector``).
        c_cols, c_vals: the measurement matrix ``C`` (28, 18) as its nonzeros per row: columns
            (28, w) int64 and values (28, w), zero-padded (``estimator.sparse_rows``).
    """

    params: Array
    noise: Array
    c_cols: Array
    c_vals: Array


@jit
def filter_step(model, x, P, quat, accel, gyro, q, dq, trust, dt):
    """One predict/update from the IMU (quaternion ``(w, x, y, z)``, specific force, gyro, in B) and
    the leg joints (12,) with per-foot ``trust`` (4,), over ``dt`` (s); returns the new state (18,),
    covariance (18, 18), ``R_I_B`` (3, 3) and ``(roll, pitch, yaw, omega_world (3), velocity std
    (3))`` (9,).  ``model``: a :class:`FilterModel`.

    Predict with the IMU acceleration ``a = R a_imu + g``: ``p += v dt + a dt^2 / 2``, ``v += a dt``,
    each foot ``p_f += (w_calf x r e_z + (1 - trust) (v + R u_i - w_calf x r e_z)) dt`` (its rolling
    in stance, its kinematic velocity in swing; ``estimator``), ``P = A P A^T + Q dt``; update with
    ``leg_measurement`` through the Kalman gain ``K = P C^T (C P C^T + diag(r))^-1``:
    ``x += K (y - C x)``, ``P = (I - K C) P`` (symmetrised),
    processed one measurement row at a time.

    ``C`` (28, 18) comes as its nonzeros per row (``model.c_cols``, ``model.c_vals``): every row has
    one or two.
    """
    params, noise, c_cols, c_vals = model.params, model.noise, model.c_cols, model.c_vals
    nx, ny, w = x.shape[0], c_cols.shape[0], c_cols.shape[1]
    R = quat_to_matrix(quat)
    a = np.empty(3)
    for k in range(3):
        a[k] = R[k, 0] * accel[0] + R[k, 1] * accel[1] + R[k, 2] * accel[2]
    a[2] -= GRAVITY
    weight = np.empty(4)
    for i in range(4):
        t = min(max(trust[i], 0.0), 1.0)
        weight[i] = 1.0 + (1.0 - t) * noise[SWING]
    y, r = leg_measurement(params, R, gyro, q, dq, weight, noise)
    xn = x.copy()
    for k in range(3):
        xn[k] += x[3 + k] * dt + 0.5 * dt * dt * a[k]
        xn[3 + k] += a[k] * dt
    # The feet move as the measurement model says, so that the position rows agree with the velocity
    # rows: a stance foot's centre rolls with its calf (w_calf x r e_z), a swinging foot moves at its
    # kinematic velocity v + R u (u = omega_B x p_i^B + J_i qd_i = rolling - y_v,i in the rows'
    # terms).  Held still instead, every stance would pull the base back by the rolled distance and
    # every touchdown by the swinging foot's lag.
    for i in range(4):
        t = min(max(trust[i], 0.0), 1.0)
        roll_x, roll_y = foot_rolling_velocity(R, gyro, q, dq, noise[RADIUS], i)
        xn[6 + 3 * i] += (roll_x + (1.0 - t) * (x[3] - y[12 + 3 * i])) * dt
        xn[7 + 3 * i] += (roll_y + (1.0 - t) * (x[4] - y[13 + 3 * i])) * dt
        xn[8 + 3 * i] += (1.0 - t) * (x[5] - y[14 + 3 * i]) * dt
    # A P A^T with A = I + dt (p <- v): rows then columns
    Pn = P.copy()
    for k in range(3):
        for j in range(nx):
            Pn[k, j] += dt * P[3 + k, j]
    T = Pn.copy()
    for k in range(3):
        for i in range(nx):
            Pn[i, k] += dt * T[i, 3 + k]
    qp, qv, qf = dt * noise[POSITION_PROCESS] ** 2, dt * noise[ACCEL] ** 2, dt * noise[FOOT_PROCESS] ** 2
    for k in range(3):
        Pn[k, k] += qp
        Pn[3 + k, 3 + k] += qv
    for i in range(4):
        for k in range(3):
            j = 6 + 3 * i + k
            Pn[j, j] += qf * weight[i]
    # The rows' noises are independent (diagonal R), so the batch update equals 28 scalar updates in
    # sequence (the same posterior, up to rounding) — no 28 x 28 inverse, and each row of C has one
    # or two nonzeros.
    out = Pn
    Pc = np.empty(nx)
    for row in range(ny):
        for j in range(nx):
            v = 0.0
            for e in range(w):
                v += c_vals[row, e] * out[j, c_cols[row, e]]
            Pc[j] = v
        s_row, innovation = r[row], y[row]
        for e in range(w):
            s_row += c_vals[row, e] * Pc[c_cols[row, e]]
            innovation -= c_vals[row, e] * xn[c_cols[row, e]]
        for i in range(nx):
            k = Pc[i] / s_row
            xn[i] += k * innovation
            for j in range(nx):
                out[i, j] -= k * Pc[j]
    for i in range(nx):
        for j in range(i + 1, nx):
            m = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = m
            out[j, i] = m
    extras = np.empty(9)
    ypr = matrix_to_euler_zyx(R)
    extras[0], extras[1], extras[2] = ypr[2], ypr[1], ypr[0]
    for k in range(3):
        extras[3 + k] = R[k, 0] * gyro[0] + R[k, 1] * gyro[1] + R[k, 2] * gyro[2]
        extras[6 + k] = math.sqrt(max(out[3 + k, 3 + k], 0.0))
    return xn, out, R, extras
