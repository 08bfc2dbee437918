"""Compiled leg kernels: kinematics, fixed-base dynamics and the whole torque tick of eq:leg_control.

These are the formulas of ``leg_model`` (geometry, Jacobian, ``M``, RNEA ``n``) and ``leg_control``
(eq:leg_control, eq:stance_leg_control, eq:swing_leg_control) as free functions over floats and one
parameter row per leg (``PARAMS`` layout below), so that ``quadtrack.jit`` can compile them: the
torque loop runs at 500 Hz and its cost in Python was the interpreter, not the arithmetic.
``LegModel`` calls the same kernels, so the tests of ``leg_model`` (finite differences, MuJoCo's
fixed-base dynamics, the screw form) check them.

Everything is evaluated in the abduction frame ``A = Rx(q_0)^T B`` (origin at the hip joint):
there the thigh and calf turn about ``y_A``, every link rotation is ``Ry(.)``, and the joint axes are
``a_0 = x_A, a_1 = a_2 = y_A``.  Joint-space quantities (``M``, ``n``, ``tau``) are frame invariant.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quadtrack.geometry import GRAVITY, inv3
from quadtrack.jit import jit, record
from quadtrack.locomotion.swing import swing_point

Array = np.ndarray

#: Parameter row of one leg (float64): hip position in B (3), thigh offset ``s_y d`` (1), thigh and
#: calf lengths (2), link masses (3), link CoMs in their joint frames (3 x 3, already mirrored for
#: the leg's side), principal inertias (3 x 3), joint armatures (3), torque limits (3).
HIP, D_Y, L1, L2, MASS, COM, INERTIA, ARMATURE, LIMITS = 0, 3, 4, 5, 6, 9, 18, 27, 30
N_PARAMS = 33


@jit
def foot_kinematics(prm, q0, q1, q2):
    """Foot centre ``p`` (3-tuple, B, m) and Jacobian ``J = dp/dq`` (row-major 9-tuple, m/rad).

    In the abduction frame the foot is ``(x, y0, z0) = (-l1 s1 - l2 s12, s_y d, -l1 c1 - l2 c12)``,
    then rotated by ``Rx(q0)`` and moved to the hip.
    """
    l1, l2 = prm[L1], prm[L2]
    c0, s0 = math.cos(q0), math.sin(q0)
    c1, s1 = math.cos(q1), math.sin(q1)
    c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
    x = -l1 * s1 - l2 * s12
    y0 = prm[D_Y]
    z0 = -l1 * c1 - l2 * c12
    p = (prm[HIP] + x, prm[HIP + 1] + (c0 * y0 - s0 * z0), prm[HIP + 2] + (s0 * y0 + c0 * z0))
    J = (0.0, z0, -l2 * c12,
         -s0 * y0 - c0 * z0, s0 * x, -s0 * l2 * s12,
         c0 * y0 - s0 * z0, -c0 * x, c0 * l2 * s12)
    return p, J


@jit
def jdot_qdot(prm, q0, q1, q2, d0, d1, d2, eps):
    """``Jdot dq`` (3-tuple, m/s^2) by central differences of the closed-form ``J`` along ``dq``
    (step ``eps`` rad along the unit direction)."""
    n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if n < 1e-12:
        return 0.0, 0.0, 0.0
    h = eps / n
    _, Jp = foot_kinematics(prm, q0 + h * d0, q1 + h * d1, q2 + h * d2)
    _, Jm = foot_kinematics(prm, q0 - h * d0, q1 - h * d1, q2 - h * d2)
    k = 1.0 / (2.0 * h)
    r0 = ((Jp[0] - Jm[0]) * d0 + (Jp[1] - Jm[1]) * d1 + (Jp[2] - Jm[2]) * d2) * k
    r1 = ((Jp[3] - Jm[3]) * d0 + (Jp[4] - Jm[4]) * d1 + (Jp[5] - Jm[5]) * d2) * k
    r2 = ((Jp[6] - Jm[6]) * d0 + (Jp[7] - Jm[7]) * d1 + (Jp[8] - Jm[8]) * d2) * k
    return r0, r1, r2


@jit
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@jit
def _ry_inertia(c, s, ix, iy, iz, vx, vy, vz):
    """``Ry diag(I) Ry^T v`` (3-tuple) for the rotation ``Ry`` of cosine ``c`` and sine ``s``."""
    ux, uz = c * vx - s * vz, s * vx + c * vz
    ux, uy, uz = ix * ux, iy * vy, iz * uz
    return c * ux + s * uz, uy, -s * ux + c * uz


@jit
def _inertia_moment(c, s, ix, iy, iz, wx, wy, wz, dwz):
    """``I_A dw + w x (I_A w)`` (3-tuple) for ``I_A = Ry diag(I) Ry^T`` and ``dw = (0, 0, dwz)``."""
    a0, a1, a2 = _ry_inertia(c, s, ix, iy, iz, 0.0, 0.0, dwz)
    b0, b1, b2 = _ry_inertia(c, s, ix, iy, iz, wx, wy, wz)
    t0, t1, t2 = _cross(wx, wy, wz, b0, b1, b2)
    return a0 + t0, a1 + t1, a2 + t2


@jit
def _link_geometry(prm, q1, q2):
    """Link CoMs of thigh and calf relative to their joint origins in A (``r1 = Ry(q1) com1``,
    ``r2 = Ry(q1 + q2) com2``), the knee origin relative to the thigh joint (``Ry(q1) (0, 0, -l1)``,
    its x and z) and the cosines and sines of ``q1`` and ``q1 + q2``."""
    k1x, k1y, k1z = prm[COM + 3], prm[COM + 4], prm[COM + 5]
    k2x, k2y, k2z = prm[COM + 6], prm[COM + 7], prm[COM + 8]
    l1 = prm[L1]
    c1, s1 = math.cos(q1), math.sin(q1)
    c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
    r1 = (c1 * k1x + s1 * k1z, k1y, -s1 * k1x + c1 * k1z)
    r2 = (c12 * k2x + s12 * k2z, k2y, -s12 * k2x + c12 * k2z)
    return r1, r2, -l1 * s1, -l1 * c1, c1, s1, c12, s12


@jit
def mass_moment(prm, q0, q1, q2):
    """First mass moment ``sum_k m_k c_k`` (3-tuple, kg m) of the leg's three links in B, with the
    link CoMs ``c_k`` of ``_link_geometry`` (abduction link: its CoM in A; thigh: ``o_1 + r_1``;
    calf: ``o_2 + r_2``) rotated by ``Rx(q_0)`` and moved to the hip."""
    m0, m1, m2 = prm[MASS], prm[MASS + 1], prm[MASS + 2]
    y0 = prm[D_Y]
    (r1x, r1y, r1z), (r2x, r2y, r2z), ex_, ez_, _, _, _, _ = _link_geometry(prm, q1, q2)
    ax = m0 * prm[COM] + m1 * r1x + m2 * (ex_ + r2x)
    ay = m0 * prm[COM + 1] + m1 * (y0 + r1y) + m2 * (y0 + r2y)
    az = m0 * prm[COM + 2] + m1 * r1z + m2 * (ez_ + r2z)
    c0, s0 = math.cos(q0), math.sin(q0)
    m = m0 + m1 + m2
    return (m * prm[HIP] + ax, m * prm[HIP + 1] + (c0 * ay - s0 * az), m * prm[HIP + 2] + (s0 * ay + c0 * az))


@jit
def mass_matrix(prm, q1, q2):
    """Joint-space inertia ``M(q)`` (row-major 9-tuple, kg m^2), armature included (independent of
    the abduction angle ``q0``)::

        M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
    """
    m0, m1, m2 = prm[MASS], prm[MASS + 1], prm[MASS + 2]
    c0y, c0z = prm[COM + 1], prm[COM + 2]
    I0x = prm[INERTIA]
    I1x, I1y, I1z = prm[INERTIA + 3], prm[INERTIA + 4], prm[INERTIA + 5]
    I2x, I2y, I2z = prm[INERTIA + 6], prm[INERTIA + 7], prm[INERTIA + 8]
    y0 = prm[D_Y]
    (r1x, r1y, r1z), (r2x, r2y, r2z), ex_, ez_, c1, s1, c12, s12 = _link_geometry(prm, q1, q2)
    # CoMs relative to the hip (o_0 = 0 in A); o_1 = (0, y0, 0), o_2 = o_1 + (ex_, 0, ez_)
    c1y, c1z = y0 + r1y, r1z
    c2x, c2y, c2z = ex_ + r2x, y0 + r2y, ez_ + r2z
    # linear-velocity Jacobian columns: x_A x c = (0, -c_z, c_y),  y_A x r = (r_z, 0, -r_x);
    # rotational part a_i^T R_k I_k R_k^T a_j with R_k = Ry(.): x^T I x = c^2 Ix + s^2 Iz, y^T I y = Iy
    M00 = (prm[ARMATURE] + m0 * (c0z * c0z + c0y * c0y) + I0x
           + m1 * (c1z * c1z + c1y * c1y) + c1 * c1 * I1x + s1 * s1 * I1z
           + m2 * (c2z * c2z + c2y * c2y) + c12 * c12 * I2x + s12 * s12 * I2z)
    M01 = -(m1 * (c1y * r1x) + m2 * (c2y * c2x))
    M02 = -(m2 * (c2y * r2x))
    M11 = prm[ARMATURE + 1] + m1 * (r1z * r1z + r1x * r1x) + I1y + m2 * (c2z * c2z + c2x * c2x) + I2y
    M12 = m2 * (c2z * r2z + c2x * r2x) + I2y
    M22 = prm[ARMATURE + 2] + m2 * (r2z * r2z + r2x * r2x) + I2y
    return M00, M01, M02, M01, M11, M12, M02, M12, M22


@jit
def nonlinear_torques(prm, q0, q1, q2, w0, w1, w2, gx, gy, gz):
    """``n = C(q, dq) dq + G(q)`` (3-tuple, N m) of eq:swing_leg_control by recursive Newton-Euler
    with zero joint acceleration, gravity ``(gx, gy, gz)`` in B (m/s^2) (a base acceleration of
    ``-g`` stands in for gravity)."""
    m0, m1, m2 = prm[MASS], prm[MASS + 1], prm[MASS + 2]
    c0x, c0y, c0z = prm[COM], prm[COM + 1], prm[COM + 2]
    I1x, I1y, I1z = prm[INERTIA + 3], prm[INERTIA + 4], prm[INERTIA + 5]
    I2x, I2y, I2z = prm[INERTIA + 6], prm[INERTIA + 7], prm[INERTIA + 8]
    y0 = prm[D_Y]
    (r1x, r1y, r1z), (r2x, r2y, r2z), ex_, ez_, c1, s1, c12, s12 = _link_geometry(prm, q1, q2)
    c0_, s0_ = math.cos(q0), math.sin(q0)
    # -g in A: Rx(q0)^T (-g_B)
    ax, ay, az = -gx, -(c0_ * gy + s0_ * gz), -(-s0_ * gy + c0_ * gz)
    # link 0: w = (w0, 0, 0), dw = 0
    u0, u1, u2 = _cross(w0, 0.0, 0.0, c0x, c0y, c0z)
    a0, a1, a2 = _cross(w0, 0.0, 0.0, u0, u1, u2)
    F0x, F0y, F0z = m0 * (ax + a0), m0 * (ay + a1), m0 * (az + a2)
    N0x = 0.0  # I dw + w x (I w) with w along x_A (a principal axis) and dw = 0: zero
    # origin of joint 1: acc += w x (w x d), d = (0, y0, 0)
    u0, u1, u2 = _cross(w0, 0.0, 0.0, 0.0, y0, 0.0)
    t0, t1, t2 = _cross(w0, 0.0, 0.0, u0, u1, u2)
    ax, ay, az = ax + t0, ay + t1, az + t2
    # link 1: w = (w0, w1, 0), dw = (0, 0, w0 w1)
    dz1 = w0 * w1
    t0, t1, t2 = _cross(0.0, 0.0, dz1, r1x, r1y, r1z)
    u0, u1, u2 = _cross(w0, w1, 0.0, r1x, r1y, r1z)
    v0, v1, v2 = _cross(w0, w1, 0.0, u0, u1, u2)
    F1x, F1y, F1z = m1 * (ax + t0 + v0), m1 * (ay + t1 + v1), m1 * (az + t2 + v2)
    N1x, N1y, N1z = _inertia_moment(c1, s1, I1x, I1y, I1z, w0, w1, 0.0, dz1)
    # origin of joint 2: acc += dw x e + w x (w x e), e = (ex_, 0, ez_)
    t0, t1, t2 = _cross(0.0, 0.0, dz1, ex_, 0.0, ez_)
    u0, u1, u2 = _cross(w0, w1, 0.0, ex_, 0.0, ez_)
    v0, v1, v2 = _cross(w0, w1, 0.0, u0, u1, u2)
    ax, ay, az = ax + t0 + v0, ay + t1 + v1, az + t2 + v2
    # link 2: w = (w0, w1 + w2, 0), dw = (0, 0, w0 (w1 + w2))
    wb = w1 + w2
    dz2 = dz1 + w0 * w2
    t0, t1, t2 = _cross(0.0, 0.0, dz2, r2x, r2y, r2z)
    u0, u1, u2 = _cross(w0, wb, 0.0, r2x, r2y, r2z)
    v0, v1, v2 = _cross(w0, wb, 0.0, u0, u1, u2)
    F2x, F2y, F2z = m2 * (ax + t0 + v0), m2 * (ay + t1 + v1), m2 * (az + t2 + v2)
    N2x, N2y, N2z = _inertia_moment(c12, s12, I2x, I2y, I2z, w0, wb, 0.0, dz2)
    # backward: moments about each joint origin of everything outboard of it
    t0, t1, t2 = _cross(r2x, r2y, r2z, F2x, F2y, F2z)
    n2x, n2y = N2x + t0, N2y + t1
    t0, t1, t2 = _cross(r1x, r1y, r1z, F1x, F1y, F1z)
    u0, u1, u2 = _cross(ex_, 0.0, ez_, F2x, F2y, F2z)
    # only the x (abduction) and y (thigh) moments are projected onto joint axes below
    n1x, n1y = N1x + t0 + n2x + u0, N1y + t1 + n2y + u1
    fx, fy, fz = F1x + F2x, F1y + F2y, F1z + F2z
    t0, t1, t2 = _cross(c0x, c0y, c0z, F0x, F0y, F0z)
    u0, u1, u2 = _cross(0.0, y0, 0.0, fx, fy, fz)
    n0x = N0x + t0 + n1x + u0
    return n0x, n1y, n2y


@jit
def operational_inertia(J, M, damping):
    """``Lambda = (J M^-1 J^T + damping I)^-1`` (3, 3) (kg) from the row-major 9-tuples ``J``, ``M``."""
    Mm = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Mm[r, c] = M[3 * r + c]
    Mi = inv3(Mm)
    X = np.empty(9)
    for r in range(3):
        for c in range(3):
            X[3 * r + c] = J[3 * r] * Mi[0, c] + J[3 * r + 1] * Mi[1, c] + J[3 * r + 2] * Mi[2, c]
    S = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            S[r, c] = X[3 * r] * J[3 * c] + X[3 * r + 1] * J[3 * c + 1] + X[3 * r + 2] * J[3 * c + 2]
        S[r, r] += damping
    return inv3(S)


@jit
def swing_feedforward(prm, q0, q1, q2, d0, d1, d2, ax, ay, az, gx, gy, gz, damping):
    """``J^T Lambda (a_ref - Jdot dq) + n`` (3-tuple, N m) of eq:swing_leg_control: the torque that
    gives the foot the reference acceleration ``a_ref`` (B, m/s^2) under gravity ``g`` (B, m/s^2)."""
    M = mass_matrix(prm, q1, q2)
    n0, n1, n2 = nonlinear_torques(prm, q0, q1, q2, d0, d1, d2, gx, gy, gz)
    _, J = foot_kinematics(prm, q0, q1, q2)
    L = operational_inertia(J, M, damping)
    j0, j1, j2 = jdot_qdot(prm, q0, q1, q2, d0, d1, d2, 1e-6)
    e0, e1, e2 = ax - j0, ay - j1, az - j2
    f0 = L[0, 0] * e0 + L[0, 1] * e1 + L[0, 2] * e2
    f1 = L[1, 0] * e0 + L[1, 1] * e1 + L[1, 2] * e2
    f2 = L[2, 0] * e0 + L[2, 1] * e1 + L[2, 2] * e2
    return (J[0] * f0 + J[3] * f1 + J[6] * f2 + n0,
            J[1] * f0 + J[4] * f1 + J[7] * f2 + n1,
            J[2] * f0 + J[5] * f1 + J[8] * f2 + n2)


@jit
def foot_references(q, stance, R, p_base, v_base, w_body, swing_start, footholds, phase, duty, swing_T,
                    swing_height, depth, params):
    """Foot references in B (position m, velocity m/s, acceleration m/s^2), each (4, 3).

    A stance foot stays where it is in the world: its reference is where it is, with velocity
    ``-R^T v - omega_B x p_i``.  A swing foot follows ``swing.swing_point`` (world) from its lift-off
    point to ``depth`` (m) below its foothold (so that it lands firmly), at swing progress
    ``(phase - duty) / (1 - duty)`` (``gait``), mapped into B:
    ``R^T (p_w - p)``, ``R^T (v_w - v) - omega_B x p_ref``, ``R^T a_w``.
    """
    ref_p, ref_v, ref_a = np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3))
    vx, vy, vz = v_base[0], v_base[1], v_base[2]
    w0, w1, w2 = w_body[0], w_body[1], w_body[2]
    # R^T v: the base velocity in B
    bx = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
    by = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
    bz = R[0, 2] * vx + R[1, 2] * vy + R[2, 2] * vz
    for i in range(4):
        if stance[i]:
            p, _ = foot_kinematics(params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
            ref_p[i, 0], ref_p[i, 1], ref_p[i, 2] = p[0], p[1], p[2]
            ref_v[i, 0] = -bx - (w1 * p[2] - w2 * p[1])
            ref_v[i, 1] = -by - (w2 * p[0] - w0 * p[2])
            ref_v[i, 2] = -bz - (w0 * p[1] - w1 * p[0])
            continue
        target = (footholds[i, 0], footholds[i, 1], footholds[i, 2] - depth)
        start = (swing_start[i, 0], swing_start[i, 1], swing_start[i, 2])
        progress = (phase[i] - duty) / (1.0 - duty) if phase[i] >= duty else 0.0
        pwx, pwy, pwz, vwx, vwy, vwz, awx, awy, awz = swing_point(start, target, swing_T, swing_height, progress)
        ex, ey, ez = pwx - p_base[0], pwy - p_base[1], pwz - p_base[2]
        r0 = R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez
        r1 = R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez
        r2 = R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez
        ref_p[i, 0], ref_p[i, 1], ref_p[i, 2] = r0, r1, r2
        ex, ey, ez = vwx - vx, vwy - vy, vwz - vz
        ref_v[i, 0] = (R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez) - (w1 * r2 - w2 * r1)
        ref_v[i, 1] = (R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez) - (w2 * r0 - w0 * r2)
        ref_v[i, 2] = (R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez) - (w0 * r1 - w1 * r0)
        for j in range(3):
            ref_a[i, j] = R[0, j] * awx + R[1, j] * awy + R[2, j] * awz
    return ref_p, ref_v, ref_a


@jit
def leg_control_law(params, q, dq, stance, ref_p, ref_v, ref_a, grf, R, gains, feedforward, scale):
    """eq:leg_control for the four legs: joint torques (12,) (N m), clipped to ``scale`` times the
    torque limits.

    Args:
        params: (4, N_PARAMS) leg parameter rows.  q, dq: leg joints (12,) (rad, rad/s).
        stance: (4,) bool.  ref_p, ref_v, ref_a: foot references in B (4, 3).
        grf: MPC ground reaction forces (4, 3), world (N); stance feed-forward ``J^T R^T (-f)``.
        R: estimated ``R_I_B`` (3, 3).
        gains: (4, 3) rows ``kp_stance, kd_stance, kp_swing, kd_swing`` (N/m, N s/m).
        feedforward: add eq:swing_leg_control's ``J^T Lambda (a - Jdot dq) + n`` for swing legs.
    """
    tau = np.empty(12)
    # gravity in B: R^T (0, 0, -GRAVITY)
    gx, gy, gz = -GRAVITY * R[2, 0], -GRAVITY * R[2, 1], -GRAVITY * R[2, 2]
    for i in range(4):
        prm = params[i]
        q0, q1, q2 = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        d0, d1, d2 = dq[3 * i], dq[3 * i + 1], dq[3 * i + 2]
        p, J = foot_kinematics(prm, q0, q1, q2)
        # foot velocity relative to the body, in B: J dq
        u0 = J[0] * d0 + J[1] * d1 + J[2] * d2
        u1 = J[3] * d0 + J[4] * d1 + J[5] * d2
        u2 = J[6] * d0 + J[7] * d1 + J[8] * d2
        if stance[i]:
            k = 0
            # R^T (-f_i), then J^T of it
            f0, f1, f2 = -grf[i, 0], -grf[i, 1], -grf[i, 2]
            h0 = R[0, 0] * f0 + R[1, 0] * f1 + R[2, 0] * f2
            h1 = R[0, 1] * f0 + R[1, 1] * f1 + R[2, 1] * f2
            h2 = R[0, 2] * f0 + R[1, 2] * f1 + R[2, 2] * f2
            ff0 = J[0] * h0 + J[3] * h1 + J[6] * h2
            ff1 = J[1] * h0 + J[4] * h1 + J[7] * h2
            ff2 = J[2] * h0 + J[5] * h1 + J[8] * h2
        else:
            k = 2
            if feedforward:
                ff0, ff1, ff2 = swing_feedforward(prm, q0, q1, q2, d0, d1, d2, ref_a[i, 0], ref_a[i, 1],
                                                  ref_a[i, 2], gx, gy, gz, 1e-6)
            else:
                ff0, ff1, ff2 = 0.0, 0.0, 0.0
        e0 = gains[k, 0] * (ref_p[i, 0] - p[0]) + gains[k + 1, 0] * (ref_v[i, 0] - u0)
        e1 = gains[k, 1] * (ref_p[i, 1] - p[1]) + gains[k + 1, 1] * (ref_v[i, 1] - u1)
        e2 = gains[k, 2] * (ref_p[i, 2] - p[2]) + gains[k + 1, 2] * (ref_v[i, 2] - u2)
        t0 = J[0] * e0 + J[3] * e1 + J[6] * e2 + ff0
        t1 = J[1] * e0 + J[4] * e1 + J[7] * e2 + ff1
        t2 = J[2] * e0 + J[5] * e1 + J[8] * e2 + ff2
        l0, l1, l2 = scale * prm[LIMITS], scale * prm[LIMITS + 1], scale * prm[LIMITS + 2]
        tau[3 * i] = min(max(t0, -l0), l0)
        tau[3 * i + 1] = min(max(t1, -l1), l1)
        tau[3 * i + 2] = min(max(t2, -l2), l2)
    return tau


@record
class LegTickModel(NamedTuple):
    """The torque tick's constants for one gait (built once from the description and the config).

    Attributes:
        params: (4, N_PARAMS) leg parameter rows.  gains: (4, 3) rows ``kp_stance, kd_stance,
        kp_swing, kd_swing`` (N/m, N s/m).  duty: the gait's stance fraction.  swing_T: swing
        duration (s).  swing_height: apex of the swing (m).  depth: how far below its foothold a
        swing aims (m).  feedforward: add eq:swing_leg_control's feed-forward.  scale: fraction of
        the torque limits the torques are clipped to.
    """

    params: Array
    gains: Array
    duty: float
    swing_T: float
    swing_height: float
    depth: float
    feedforward: bool
    scale: float


@record
class LegTickWork(NamedTuple):
    """What the torque tick writes in place: the world lift-off points ``swing_start`` (4, 3) (m),
    each written when its leg lifts off, and the last tick's stance flags ``was_stance`` (4,) bool."""

    swing_start: Array
    was_stance: Array


@jit
def torque_tick(model, q, dq, stance, R, p_base, v_base, w_body, grf, swing_start, footholds, phase):
    """``foot_references`` then ``leg_control_law``: one 500 Hz tick, joint torques (12,) (N m).

    ``model``: a :class:`LegTickModel`.  q, dq: leg joints (12,).  stance: (4,) bool.  R: ``R_I_B``
    (3, 3).  p_base, v_base: base position and velocity, world (3,).  w_body: body rate in B (3,).
    grf: MPC forces (4, 3), world (N).  swing_start, footholds: (4, 3), world (m).  phase: (4,).
    """
    ref_p, ref_v, ref_a = foot_references(q, stance, R, p_base, v_base, w_body, swing_start, footholds,
                                          phase, model.duty, model.swing_T, model.swing_height, model.depth,
                                          model.params)
    return leg_control_law(model.params, q, dq, stance, ref_p, ref_v, ref_a, grf, R, model.gains,
                           model.feedforward, model.scale)


@jit
def torque_tick_with_liftoff(model, work, q, dq, stance, R, p_base, v_base, w_body, grf, footholds, phase):
    """``torque_tick`` after recording lift-offs in ``work`` (:class:`LegTickWork`): a leg in
    ``was_stance`` and not in ``stance`` starts its swing at its current world foot position
    (written into ``swing_start``); ``was_stance`` is then set to ``stance``."""
    swing_start, was_stance = work.swing_start, work.was_stance
    for i in range(4):
        if was_stance[i] and not stance[i]:
            f, _ = foot_kinematics(model.params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
            for k in range(3):
                swing_start[i, k] = p_base[k] + R[k, 0] * f[0] + R[k, 1] * f[1] + R[k, 2] * f[2]
        was_stance[i] = stance[i]
    return torque_tick(model, q, dq, stance, R, p_base, v_base, w_body, grf, swing_start, footholds, phase)


@jit
def feet_in_world(params, q, p_base, R):
    """World foot centres (4, 3) (m): ``p + R p_i^B(q_i)``."""
    out = np.empty((4, 3))
    for i in range(4):
        f, _ = foot_kinematics(params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
        for k in range(3):
            out[i, k] = p_base[k] + R[k, 0] * f[0] + R[k, 1] * f[1] + R[k, 2] * f[2]
    return out
