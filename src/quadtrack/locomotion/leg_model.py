"""Per-leg kinematics and fixed-base dynamics: the controller's own leg model.

Geometry (``robot.description.LegDescription``; body frame B, leg ``i`` with side signs
``(s_x, s_y) = LEG_SIDES[i]``)::

    o_0 = (s_x hip_x, s_y hip_y, 0)                      hip abduction joint, axis x_B
    o_1 = o_0 + Rx(q_0) (0, s_y d, 0)                     thigh joint, axis Rx(q_0) y
    o_2 = o_1 + Rx(q_0) Ry(q_1) (0, 0, -l_1)              knee, same axis
    p   = o_2 + Rx(q_0) Ry(q_1 + q_2) (0, 0, -l_2)        foot (sphere) centre

Foot Jacobian ``J = dp/dq`` (3, 3) is analytic: column ``j`` is ``a_j x (p - o_j)``.

Dynamics: each leg is treated as a fixed-base 3-link chain on the body (the paper's
eq:swing_leg_control is written in B and neglects the base motion), so

    M(q) qdd + n(q, qd) = tau,   M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
    n = C(q, qd) qd + G(q),      G = -sum_k m_k Jv_k^T g_B

with ``Jv_k, Jw_k`` the Jacobians of link ``k``'s CoM and ``g_B`` gravity in B (from the estimated
attitude).  ``n`` comes from recursive Newton-Euler with zero joint acceleration.  Both are
evaluated in plain floats in the abduction frame ``A = Rx(q_0)^T B`` (every link rotation there is a
``Ry``), which the torque loop needs at 500 Hz; the tests check them against the generic screw form
and MuJoCo.  Mass properties
are the description's (front-right values; the other legs mirror y, and the rear hips mirror x —
the same rule as ``robot.mjcf``).

This model, not a MuJoCo model, is the controller's: it is fed the estimated state only, costs no
simulator handle, and is checked against MuJoCo's own fixed-base dynamics in the tests.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.geometry import rot_x, rot_y
from quadtrack.robot.description import LEG_SIDES, LegDescription

Array = np.ndarray
_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])


def cross3(a: Array, b: Array) -> Array:
    """``a x b`` of two (3,) vectors; ``np.cross`` costs about 30x more on one pair, and the torque
    loop calls this thousands of times per simulated second."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class LegModel:
    """Kinematics and dynamics of leg ``index`` (``LEG_NAMES`` order) in the body frame."""

    def __init__(self, leg: LegDescription, index: int) -> None:
        self.leg = leg
        self.index = index
        sx, sy = LEG_SIDES[index]
        self.sx, self.sy = sx, sy
        self.hip = np.array([sx * leg.hip_x, sy * leg.hip_y, 0.0])
        self.shoulder = self.hip + np.array([0.0, sy * leg.thigh_offset, 0.0])
        self._d = np.array([0.0, sy * leg.thigh_offset, 0.0])
        self._l1 = np.array([0.0, 0.0, -leg.thigh_length])
        self._l2 = np.array([0.0, 0.0, -leg.calf_length])

        def mirrored(link, flip_x):
            cx, cy, cz = link.com
            return np.array([sx * cx if flip_x else cx, -sy * cy, cz]), np.diag(link.inertia), link.mass

        self._links = [mirrored(leg.hip, True), mirrored(leg.thigh, False), mirrored(leg.calf, False)]
        self._armature = np.array([leg.hip_joint.armature, leg.thigh_joint.armature, leg.calf_joint.armature])
        self._cache_key: tuple[float, float, float] | None = None
        self._cache = None
        self._foot_key: tuple[float, float, float] | None = None
        self._foot_terms: tuple[tuple, tuple] | None = None
        # the same constants as plain floats for the scalar hot paths
        self._hip_t = tuple(float(v) for v in self.hip)
        self._d_y = float(self._d[1])
        self._l1_len, self._l2_len = float(leg.thigh_length), float(leg.calf_length)
        self._links_scalar = [(float(m), tuple(float(v) for v in com), tuple(float(v) for v in np.diag(inertia)))
                              for com, inertia, m in self._links]
        self._armature_t = tuple(float(v) for v in self._armature)
        self.torque_limits = np.array([leg.hip_joint.torque_limit, leg.thigh_joint.torque_limit,
                                       leg.calf_joint.torque_limit])
        self.torque_limits_t = tuple(float(v) for v in self.torque_limits)

    # ---------------------------------------------------------------- kinematics
    def _frames(self, q: Array):
        # the torque loop asks for FK, J, M and n at the same q: compute the frames once
        key = (float(q[0]), float(q[1]), float(q[2]))
        if key == self._cache_key:
            return self._cache
        self._cache_key = key
        self._cache = self._compute_frames(q)
        return self._cache

    def _compute_frames(self, q: Array):
        R0 = rot_x(q[0])
        R1 = R0 @ rot_y(q[1])
        R2 = R0 @ rot_y(q[1] + q[2])
        o0 = self.hip
        o1 = o0 + R0 @ self._d
        o2 = o1 + R1 @ self._l1
        p = o2 + R2 @ self._l2
        a1 = R0 @ _EY
        return (R0, R1, R2), (o0, o1, o2), (_EX, a1, a1), p

    def _foot_scalar(self, q0: float, q1: float, q2: float):
        """Foot centre ``p`` (3-tuple, B, m) and Jacobian ``J`` (row-major 9-tuple) in closed form.

        In the abduction frame the foot is ``(x, y0, z0) = (-l1 s1 - l2 s12, s_y d, -l1 c1 - l2 c12)``,
        then rotated by ``Rx(q0)``.
        """
        l1, l2 = self._l1_len, self._l2_len
        c0, s0 = math.cos(q0), math.sin(q0)
        c1, s1 = math.cos(q1), math.sin(q1)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        x = -l1 * s1 - l2 * s12
        y0 = self._d_y
        z0 = -l1 * c1 - l2 * c12
        hx, hy, hz = self._hip_t
        p = (hx + x, hy + (c0 * y0 - s0 * z0), hz + (s0 * y0 + c0 * z0))
        J = (0.0, z0, -l2 * c12,
             -s0 * y0 - c0 * z0, s0 * x, -s0 * l2 * s12,
             c0 * y0 - s0 * z0, -c0 * x, c0 * l2 * s12)
        return p, J

    def foot_terms(self, q) -> tuple[tuple, tuple]:
        """``(p, J)`` as tuples (3-tuple, row-major 9-tuple) for joint angles ``q`` (three floats),
        cached on ``q``: the torque loop and the estimator ask for the same pose several times."""
        key = (float(q[0]), float(q[1]), float(q[2]))
        if key != self._foot_key:
            self._foot_key, self._foot_terms = key, self._foot_scalar(*key)
        return self._foot_terms

    def _foot(self, q: Array) -> tuple[Array, Array]:
        p, J = self.foot_terms(q)
        return np.array(p), np.array(J).reshape(3, 3)

    def _jdot_qdot_scalar(self, q0, q1, q2, d0, d1, d2, eps: float = 1e-6):
        """``Jdot dq`` (3-tuple) by central differences of the closed-form ``J`` along ``dq``."""
        n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if n < 1e-12:
            return 0.0, 0.0, 0.0
        h = eps / n
        _, Jp = self._foot_scalar(q0 + h * d0, q1 + h * d1, q2 + h * d2)
        _, Jm = self._foot_scalar(q0 - h * d0, q1 - h * d1, q2 - h * d2)
        k = 1.0 / (2.0 * h)
        return tuple(((Jp[3 * r] - Jm[3 * r]) * d0 + (Jp[3 * r + 1] - Jm[3 * r + 1]) * d1
                      + (Jp[3 * r + 2] - Jm[3 * r + 2]) * d2) * k for r in range(3))

    def forward(self, q: Array) -> Array:
        """Foot centre in B (m), (3,)."""
        return self._foot(q)[0]

    def jacobian(self, q: Array) -> Array:
        """Foot Jacobian ``dp/dq`` in B (3, 3) (m/rad); column ``j`` equals ``a_j x (p - o_j)``."""
        return self._foot(q)[1]

    def foot_velocity(self, q: Array, dq: Array) -> Array:
        """Foot velocity relative to the body, in B (m/s), (3,): ``J dq``."""
        return self.jacobian(q) @ np.asarray(dq, float)

    def calf_angular_velocity(self, q: Array, dq: Array) -> Array:
        """Angular velocity of the calf (and foot sphere) relative to the body, in B (rad/s), (3,)."""
        # axes: x_B for the abduction, Rx(q0) y_B = (0, cos q0, sin q0) for thigh and knee
        w = float(dq[1] + dq[2])
        return np.array([float(dq[0]), np.cos(q[0]) * w, np.sin(q[0]) * w])

    def jacobian_dot_qdot(self, q: Array, dq: Array, eps: float = 1e-6) -> Array:
        """``Jdot dq`` (3,) (m/s^2): the derivative of ``J`` along ``dq``, by central differences."""
        return np.array(self._jdot_qdot_scalar(float(q[0]), float(q[1]), float(q[2]),
                                               float(dq[0]), float(dq[1]), float(dq[2]), eps))

    def inverse(self, p: Array, q_guess: Array | None = None, iterations: int = 50) -> Array:
        """Joint angles (3,) placing the foot centre at ``p`` (B, m) by damped Newton steps (knee back)."""
        p = np.asarray(p, float)
        q = np.array([0.0, 0.8, -1.6]) if q_guess is None else np.array(q_guess, float)
        for _ in range(iterations):
            e = p - self.forward(q)
            if np.linalg.norm(e) < 1e-10:
                break
            J = self.jacobian(q)
            q = q + np.linalg.solve(J.T @ J + 1e-6 * np.eye(3), J.T @ e)
        return q

    # ---------------------------------------------------------------- dynamics
    # All dynamics are evaluated in scalar Python floats in the abduction frame A = Rx(q_0)^T B
    # (origin at the hip joint): there the thigh and calf turn about y_A, every link rotation is
    # Ry(.), and the joint axes are a_0 = x_A, a_1 = a_2 = y_A.  Joint-space quantities (M, n, tau)
    # are frame invariant, so nothing has to be rotated back.  At 3x3 size numpy's per-call overhead
    # (about 1 us per op) is far above the arithmetic; the torque loop evaluates these at 500 Hz.

    def _dynamics(self, q0: float, q1: float, q2: float, dq=None, gravity_body=None):
        """``(M, tau)``: ``M`` as a row-major 9-tuple and, when ``dq`` and ``gravity_body`` are given,
        the RNEA torques ``n = C dq + G`` (3-tuple, N m) with zero joint acceleration."""
        (m0, c0, I0), (m1, com1, I1), (m2, com2, I2) = self._links_scalar
        l1 = self.leg.thigh_length
        y0 = self._d_y
        c1, s1 = math.cos(q1), math.sin(q1)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        # link CoMs relative to the joint origins, in A: r1 = Ry(q1) com1, r2 = Ry(q1 + q2) com2
        r1x, r1y, r1z = c1 * com1[0] + s1 * com1[2], com1[1], -s1 * com1[0] + c1 * com1[2]
        r2x, r2y, r2z = c12 * com2[0] + s12 * com2[2], com2[1], -s12 * com2[0] + c12 * com2[2]
        # knee origin relative to the thigh joint: Ry(q1) (0, 0, -l1)
        ex_, ez_ = -l1 * s1, -l1 * c1
        # CoMs relative to the hip (o_0 = 0 in A); o_1 = (0, y0, 0), o_2 = o_1 + (ex_, 0, ez_)
        c0x, c0y, c0z = c0
        c1y, c1z = y0 + r1y, r1z  # c1x = r1x
        c2x, c2y, c2z = ex_ + r2x, y0 + r2y, ez_ + r2z
        # linear-velocity Jacobian columns: x_A x c = (0, -c_z, c_y),  y_A x r = (r_z, 0, -r_x)
        # link 0: col0 = (0, -c0z, c0y)
        # link 1: col0 = (0, -c1z, c1y), col1 = (r1z, 0, -r1x)
        # link 2: col0 = (0, -c2z, c2y), col1 = (c2z, 0, -c2x) (about o_1: c2 - o_1 = (c2x, r2y, c2z)),
        #         col2 = (r2z, 0, -r2x)
        # rotational part: a_i^T R_k I_k R_k^T a_j with R_k = Ry(.): x_A^T I x_A = c^2 Ix + s^2 Iz,
        # y_A^T I y_A = Iy, x_A^T I y_A = 0
        arm0, arm1, arm2 = self._armature_t
        M00 = (arm0 + m0 * (c0z * c0z + c0y * c0y) + I0[0]
               + m1 * (c1z * c1z + c1y * c1y) + c1 * c1 * I1[0] + s1 * s1 * I1[2]
               + m2 * (c2z * c2z + c2y * c2y) + c12 * c12 * I2[0] + s12 * s12 * I2[2])
        M01 = -(m1 * (c1y * r1x) + m2 * (c2y * c2x))
        M02 = -(m2 * (c2y * r2x))
        M11 = arm1 + m1 * (r1z * r1z + r1x * r1x) + I1[1] + m2 * (c2z * c2z + c2x * c2x) + I2[1]
        M12 = m2 * (c2z * r2z + c2x * r2x) + I2[1]
        M22 = arm2 + m2 * (r2z * r2z + r2x * r2x) + I2[1]
        M = (M00, M01, M02, M01, M11, M12, M02, M12, M22)
        if dq is None:
            return M, None
        # recursive Newton-Euler in A (fixed base; a base acceleration of -g stands in for gravity)
        c0_, s0_ = math.cos(q0), math.sin(q0)
        gx, gy, gz = gravity_body
        # -g in A: Rx(q0)^T (-g_B)
        ax, ay, az = -gx, -(c0_ * gy + s0_ * gz), -(-s0_ * gy + c0_ * gz)
        w0, w1, w2 = float(dq[0]), float(dq[1]), float(dq[2])
        # link 0: w = (w0, 0, 0), dw = 0
        a0c = _cross(w0, 0.0, 0.0, *_cross(w0, 0.0, 0.0, c0x, c0y, c0z))
        F0 = (m0 * (ax + a0c[0]), m0 * (ay + a0c[1]), m0 * (az + a0c[2]))
        N0 = _cross(w0, 0.0, 0.0, I0[0] * w0, 0.0, 0.0)
        # origin of joint 1: acc += w x (w x d), d = (0, y0, 0)
        t = _cross(w0, 0.0, 0.0, *_cross(w0, 0.0, 0.0, 0.0, y0, 0.0))
        ax, ay, az = ax + t[0], ay + t[1], az + t[2]
        # link 1: w = (w0, w1, 0), dw = (w0, 0, 0) x (0, w1, 0) = (0, 0, w0 w1)
        wa = w1
        dz1 = w0 * wa
        t1 = _cross(0.0, 0.0, dz1, r1x, r1y, r1z)
        t2 = _cross(w0, wa, 0.0, *_cross(w0, wa, 0.0, r1x, r1y, r1z))
        F1 = (m1 * (ax + t1[0] + t2[0]), m1 * (ay + t1[1] + t2[1]), m1 * (az + t1[2] + t2[2]))
        N1 = _inertia_moment(c1, s1, I1, w0, wa, 0.0, dz1)
        # origin of joint 2: acc += dw x e + w x (w x e), e = (ex_, 0, ez_)
        t1 = _cross(0.0, 0.0, dz1, ex_, 0.0, ez_)
        t2 = _cross(w0, wa, 0.0, *_cross(w0, wa, 0.0, ex_, 0.0, ez_))
        ax, ay, az = ax + t1[0] + t2[0], ay + t1[1] + t2[1], az + t1[2] + t2[2]
        # link 2: w = (w0, w1 + w2, 0), dw = (0, 0, w0 w1) + (w0, w1, 0) x (0, w2, 0) = (0, 0, w0 (w1 + w2))
        wb = w1 + w2
        dz2 = dz1 + w0 * w2
        t1 = _cross(0.0, 0.0, dz2, r2x, r2y, r2z)
        t2 = _cross(w0, wb, 0.0, *_cross(w0, wb, 0.0, r2x, r2y, r2z))
        F2 = (m2 * (ax + t1[0] + t2[0]), m2 * (ay + t1[1] + t2[1]), m2 * (az + t1[2] + t2[2]))
        N2 = _inertia_moment(c12, s12, I2, w0, wb, 0.0, dz2)
        # backward: moments about each joint origin of everything outboard of it
        t = _cross(r2x, r2y, r2z, *F2)
        n2 = (N2[0] + t[0], N2[1] + t[1], N2[2] + t[2])
        f = F2
        t = _cross(r1x, r1y, r1z, *F1)
        u = _cross(ex_, 0.0, ez_, *f)
        n1 = (N1[0] + t[0] + n2[0] + u[0], N1[1] + t[1] + n2[1] + u[1], N1[2] + t[2] + n2[2] + u[2])
        f = (F1[0] + f[0], F1[1] + f[1], F1[2] + f[2])
        t = _cross(c0x, c0y, c0z, *F0)
        u = _cross(0.0, y0, 0.0, *f)
        n0x = N0[0] + t[0] + n1[0] + u[0]
        return M, (n0x, n1[1], n2[1])

    def mass_moment(self, q: Array) -> Array:
        """``sum_k m_k c_k`` (3,) (kg m): the first mass moment of the leg's links in B."""
        rots, origins, _, _ = self._frames(np.asarray(q, float))
        return sum(m * (origins[k] + rots[k] @ com) for k, (com, _I, m) in enumerate(self._links))

    def mass_matrix(self, q: Array) -> Array:
        """Joint-space inertia ``M(q)`` (3, 3) (kg m^2), armature included::

            M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
        """
        M, _ = self._dynamics(float(q[0]), float(q[1]), float(q[2]))
        return np.array(M).reshape(3, 3)

    def gravity_torque(self, q: Array, gravity_body: Array) -> Array:
        """``G(q)`` (3,) (N m) for gravity ``gravity_body`` (m/s^2) in B (e.g. ``R_I_B^T (0, 0, -9.81)``)."""
        return self.nonlinear(q, np.zeros(3), gravity_body)

    def coriolis(self, q: Array, dq: Array) -> Array:
        """``C(q, dq) dq`` (3,) (N m): velocity-product torques (RNEA without gravity)."""
        return self.nonlinear(q, dq, np.zeros(3))

    def nonlinear(self, q: Array, dq: Array, gravity_body: Array) -> Array:
        """``n = C dq + G`` (3,) (N m) of eq:swing_leg_control, by recursive Newton-Euler with zero
        joint acceleration."""
        g = np.asarray(gravity_body, float)
        _, n = self._dynamics(float(q[0]), float(q[1]), float(q[2]), np.asarray(dq, float),
                              (float(g[0]), float(g[1]), float(g[2])))
        return np.array(n)

    def operational_inertia(self, q: Array, damping: float = 1e-6) -> Array:
        """``Lambda = (J M^-1 J^T)^-1`` (3, 3) (kg), regularised near singular (straight-leg) poses."""
        q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
        M, _ = self._dynamics(q0, q1, q2)
        _, J = self._foot_scalar(q0, q1, q2)
        return np.array(_operational_inertia(J, M, damping)).reshape(3, 3)

    def swing_feedforward(self, q, dq, a_ref, gravity_body, damping: float = 1e-6):
        """``J^T Lambda (a_ref - Jdot dq) + n`` (3-tuple, N m) of eq:swing_leg_control, all in scalars.

        Args:
            q, dq: joint angles (rad) and rates (rad/s), three floats each.
            a_ref: reference foot acceleration in B (m/s^2), three floats.
            gravity_body: gravity in B (m/s^2), three floats.
        """
        q0, q1, q2 = q
        M, n = self._dynamics(q0, q1, q2, dq, gravity_body)
        _, J = self.foot_terms(q)
        L = _operational_inertia(J, M, damping)
        jd = self._jdot_qdot_scalar(q0, q1, q2, dq[0], dq[1], dq[2])
        e0, e1, e2 = a_ref[0] - jd[0], a_ref[1] - jd[1], a_ref[2] - jd[2]
        f0 = L[0] * e0 + L[1] * e1 + L[2] * e2
        f1 = L[3] * e0 + L[4] * e1 + L[5] * e2
        f2 = L[6] * e0 + L[7] * e1 + L[8] * e2
        return (J[0] * f0 + J[3] * f1 + J[6] * f2 + n[0],
                J[1] * f0 + J[4] * f1 + J[7] * f2 + n[1],
                J[2] * f0 + J[5] * f1 + J[8] * f2 + n[2])


def _cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> tuple[float, float, float]:
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


def _inertia_moment(c: float, s: float, I, wx: float, wy: float, wz: float, dwz: float):
    """``I_A dw + w x (I_A w)`` (3-tuple) for ``I_A = Ry I Ry^T`` (``Ry`` of cosine ``c``, sine ``s``,
    ``I`` the principal moments) and ``dw = (0, 0, dwz)``."""
    def apply(vx, vy, vz):
        # Ry diag(I) Ry^T v
        ux, uz = c * vx - s * vz, s * vx + c * vz
        ux, uy, uz = I[0] * ux, I[1] * vy, I[2] * uz
        return c * ux + s * uz, uy, -s * ux + c * uz
    a = apply(0.0, 0.0, dwz)
    b = apply(wx, wy, wz)
    t = _cross(wx, wy, wz, *b)
    return a[0] + t[0], a[1] + t[1], a[2] + t[2]


def _inv3(m):
    """Inverse of a row-major (3, 3) 9-tuple by its adjugate."""
    a, b, c, d, e, f, g, h, i = m
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if abs(det) < 1e-300:
        raise np.linalg.LinAlgError("singular 3x3 matrix")
    r = 1.0 / det
    return (A * r, (c * h - b * i) * r, (b * f - c * e) * r,
            B * r, (a * i - c * g) * r, (c * d - a * f) * r,
            C * r, (b * g - a * h) * r, (a * e - b * d) * r)


def _operational_inertia(J, M, damping: float):
    """``(J M^-1 J^T + damping I)^-1`` as a row-major 9-tuple (``J``, ``M`` row-major 9-tuples)."""
    Mi = _inv3(M)
    # X = J Mi (3x3), then S = X J^T
    X = [J[3 * r] * Mi[c] + J[3 * r + 1] * Mi[3 + c] + J[3 * r + 2] * Mi[6 + c] for r in range(3) for c in range(3)]
    S = [X[3 * r] * J[3 * c] + X[3 * r + 1] * J[3 * c + 1] + X[3 * r + 2] * J[3 * c + 2]
         for r in range(3) for c in range(3)]
    S[0] += damping
    S[4] += damping
    S[8] += damping
    return _inv3(S)


def make_leg_models(leg: LegDescription) -> list[LegModel]:
    """The four legs in ``LEG_NAMES`` order."""
    return [LegModel(leg, i) for i in range(4)]
