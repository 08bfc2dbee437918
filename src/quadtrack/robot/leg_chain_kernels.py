"""Compiled kernels of a general three-hinge leg: kinematics, Jacobian, ``Jdot dq``, mass matrix,
Newton-Euler bias torques.

A leg is any serial chain of three hinges on the body (hip abduction, thigh, knee) ending in a foot
point, described at the model's reference configuration (all joint angles 0) in the body frame B
(``robot.leg_chain.LegChain``): joint anchors ``o_j^0``, unit axes ``a_j^0``, the foot centre
``p^0``, link masses ``m_k``, CoMs ``c_k^0`` and inertias about them ``I_k^0`` (full 3x3, B axes).
Nothing is assumed about the offsets, the axes' directions or the knee's bending direction.

Kinematics is the product of exponentials: link ``k`` turns by ``R_k = Rot(a_0^0, q_0) ...
Rot(a_k^0, q_k)`` about the anchors, so at ``q``

    o_j = o_{j-1} + R_{j-1} (o_j^0 - o_{j-1}^0),  a_j = R_{j-1} a_j^0,  (R_{-1} = I)
    p   = o_2 + R_2 (p^0 - o_2^0),   c_k = o_k + R_k (c_k^0 - o_k^0),   I_k = R_k I_k^0 R_k^T

Foot Jacobian ``J = dp/dq`` (3, 3): column ``j`` is ``a_j x (p - o_j)``.  ``Jdot dq`` is the foot's
acceleration at zero joint acceleration (velocity-product terms of the forward recursion below).

Dynamics (fixed base, eq:swing_leg_control neglects the base motion)::

    M(q) = sum_k m_k Jv_k^T Jv_k + Jw_k^T I_k Jw_k + diag(armature)
    n(q, dq) = C(q, dq) dq + G(q)      (RNEA with zero joint acceleration, base acceleration -g)

with ``Jv_k`` column ``j <= k``: ``a_j x (c_k - o_j)`` and ``Jw_k`` column ``j <= k``: ``a_j``.
``M`` does not depend on ``q_0`` (it is evaluated in the hip link's frame, ``q_0 = 0``).

Everything is in scalar tuples so that Numba keeps it in registers: the torque loop evaluates it
for four legs at 500 Hz.  Parameter row layout: the constants below (``N_PARAMS`` floats).
"""

from __future__ import annotations

import math

from quadtrack.jit import jit

#: Parameter row of one leg (float64), all in B at the reference configuration: joint anchors (3 x
#: 3), joint axes (3 x 3, unit), foot centre (3), link masses (3), link CoMs (3 x 3), link inertias
#: about their CoMs (3 x 6: xx, yy, zz, xy, xz, yz), joint armatures (3), torque limits (3).
ANCHOR, AXIS, FOOT, MASS, COM, INERTIA, ARMATURE, LIMITS = 0, 9, 18, 21, 24, 33, 51, 54
N_PARAMS = 57


@jit
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@jit
def _mv(R, v):
    """``R v`` for the row-major 9-tuple ``R``."""
    return (R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
            R[6] * v[0] + R[7] * v[1] + R[8] * v[2])


@jit
def _mtv(R, v):
    """``R^T v`` for the row-major 9-tuple ``R``."""
    return (R[0] * v[0] + R[3] * v[1] + R[6] * v[2], R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
            R[2] * v[0] + R[5] * v[1] + R[8] * v[2])


@jit
def _mm(A, B):
    out0 = A[0] * B[0] + A[1] * B[3] + A[2] * B[6]
    out1 = A[0] * B[1] + A[1] * B[4] + A[2] * B[7]
    out2 = A[0] * B[2] + A[1] * B[5] + A[2] * B[8]
    out3 = A[3] * B[0] + A[4] * B[3] + A[5] * B[6]
    out4 = A[3] * B[1] + A[4] * B[4] + A[5] * B[7]
    out5 = A[3] * B[2] + A[4] * B[5] + A[5] * B[8]
    out6 = A[6] * B[0] + A[7] * B[3] + A[8] * B[6]
    out7 = A[6] * B[1] + A[7] * B[4] + A[8] * B[7]
    out8 = A[6] * B[2] + A[7] * B[5] + A[8] * B[8]
    return (out0, out1, out2, out3, out4, out5, out6, out7, out8)


@jit
def _rot(a, q):
    """Rodrigues: the rotation (row-major 9-tuple) by ``q`` rad about the unit axis ``a``."""
    c, s = math.cos(q), math.sin(q)
    t = 1.0 - c
    x, y, z = a[0], a[1], a[2]
    return (c + t * x * x, t * x * y - s * z, t * x * z + s * y,
            t * x * y + s * z, c + t * y * y, t * y * z - s * x,
            t * x * z - s * y, t * y * z + s * x, c + t * z * z)


@jit
def _vec(prm, i):
    return (prm[i], prm[i + 1], prm[i + 2])


@jit
def _chain(prm, q0, q1, q2):
    """Anchors ``o_j``, axes ``a_j``, link rotations ``R_k`` (row-major 9-tuples) and the foot ``p``
    at ``q`` (module docstring), in B."""
    o0r, o1r, o2r = _vec(prm, ANCHOR), _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    a0 = _vec(prm, AXIS)
    R0 = _rot(a0, q0)
    o1 = _add(o0r, _mv(R0, _sub(o1r, o0r)))
    a1 = _mv(R0, _vec(prm, AXIS + 3))
    R1 = _mm(R0, _rot(_vec(prm, AXIS + 3), q1))
    o2 = _add(o1, _mv(R1, _sub(o2r, o1r)))
    a2 = _mv(R1, _vec(prm, AXIS + 6))
    R2 = _mm(R1, _rot(_vec(prm, AXIS + 6), q2))
    p = _add(o2, _mv(R2, _sub(_vec(prm, FOOT), o2r)))
    return (o0r, o1, o2), (a0, a1, a2), (R0, R1, R2), p


@jit
def chain_points(prm, q0, q1, q2):
    """Joint anchors ``o_0, o_1, o_2`` and foot ``p`` (four 3-tuples, B, m) at ``q``."""
    o, _, _, p = _chain(prm, q0, q1, q2)
    return o[0], o[1], o[2], p


@jit
def foot_kinematics(prm, q0, q1, q2):
    """Foot centre ``p`` (3-tuple, B, m) and Jacobian ``J = dp/dq`` (row-major 9-tuple, m/rad),
    column ``j`` ``a_j x (p - o_j)``."""
    (o0, o1, o2), (a0, a1, a2), _, p = _chain(prm, q0, q1, q2)
    c0 = _cross(a0, _sub(p, o0))
    c1 = _cross(a1, _sub(p, o1))
    c2 = _cross(a2, _sub(p, o2))
    return p, (c0[0], c1[0], c2[0], c0[1], c1[1], c2[1], c0[2], c1[2], c2[2])


@jit
def _coms(prm, o, R):
    """Link CoMs ``c_k = o_k + R_k (c_k^0 - o_k^0)`` (three 3-tuples, B)."""
    c0 = _add(o[0], _mv(R[0], _sub(_vec(prm, COM), _vec(prm, ANCHOR))))
    c1 = _add(o[1], _mv(R[1], _sub(_vec(prm, COM + 3), _vec(prm, ANCHOR + 3))))
    c2 = _add(o[2], _mv(R[2], _sub(_vec(prm, COM + 6), _vec(prm, ANCHOR + 6))))
    return c0, c1, c2


@jit
def _inertia_times(prm, k, R, v):
    """``I_k v = R_k I_k^0 R_k^T v`` (3-tuple) for link ``k`` at rotation ``R`` (9-tuple)."""
    i = INERTIA + 6 * k
    u = _mtv(R, v)
    w = (prm[i] * u[0] + prm[i + 3] * u[1] + prm[i + 4] * u[2],
         prm[i + 3] * u[0] + prm[i + 1] * u[1] + prm[i + 5] * u[2],
         prm[i + 4] * u[0] + prm[i + 5] * u[1] + prm[i + 2] * u[2])
    return _mv(R, w)


@jit
def mass_moment(prm, q0, q1, q2):
    """First mass moment ``sum_k m_k c_k`` (3-tuple, kg m) of the leg's three links in B."""
    o, _, R, _ = _chain(prm, q0, q1, q2)
    c0, c1, c2 = _coms(prm, o, R)
    m0, m1, m2 = prm[MASS], prm[MASS + 1], prm[MASS + 2]
    return _add(_add(_scale(m0, c0), _scale(m1, c1)), _scale(m2, c2))


@jit
def mass_matrix(prm, q1, q2):
    """Joint-space inertia ``M(q)`` (row-major 9-tuple, kg m^2), armature included (independent of
    the abduction angle ``q0``)::

        M_ij = sum_{k >= max(i, j)} m_k (a_i x (c_k - o_i)) . (a_j x (c_k - o_j)) + a_i . I_k a_j
    """
    o, a, R, _ = _chain(prm, 0.0, q1, q2)
    c = _coms(prm, o, R)
    M00, M01, M02, M11, M12, M22 = prm[ARMATURE], 0.0, 0.0, prm[ARMATURE + 1], 0.0, prm[ARMATURE + 2]
    for k in range(3):
        m = prm[MASS + k]
        ck = c[k]
        v0 = _cross(a[0], _sub(ck, o[0]))
        i0 = _inertia_times(prm, k, R[k], a[0])
        M00 += m * _dot(v0, v0) + _dot(a[0], i0)
        if k >= 1:
            v1 = _cross(a[1], _sub(ck, o[1]))
            i1 = _inertia_times(prm, k, R[k], a[1])
            M01 += m * _dot(v0, v1) + _dot(a[0], i1)
            M11 += m * _dot(v1, v1) + _dot(a[1], i1)
            if k == 2:
                v2 = _cross(a[2], _sub(ck, o[2]))
                i2 = _inertia_times(prm, k, R[k], a[2])
                M02 += m * _dot(v0, v2) + _dot(a[0], i2)
                M12 += m * _dot(v1, v2) + _dot(a[1], i2)
                M22 += m * _dot(v2, v2) + _dot(a[2], i2)
    return M00, M01, M02, M01, M11, M12, M02, M12, M22


@jit
def _forward(o, a, d0, d1, d2, acc0):
    """The forward recursion at zero joint acceleration: per link ``k`` its angular velocity
    ``w_k = w_{k-1} + a_k dq_k``, angular acceleration ``al_k = al_{k-1} + w_{k-1} x a_k dq_k`` and the
    linear acceleration of its joint origin ``acc_k = acc_{k-1} + al_{k-1} x (o_k - o_{k-1})
    + w_{k-1} x (w_{k-1} x (o_k - o_{k-1}))`` from ``acc_0 = acc0`` (3-tuples, B)."""
    w0 = _scale(d0, a[0])
    al0 = (0.0, 0.0, 0.0)
    e = _sub(o[1], o[0])
    acc1 = _add(_add(acc0, _cross(al0, e)), _cross(w0, _cross(w0, e)))
    u1 = _scale(d1, a[1])
    w1 = _add(w0, u1)
    al1 = _add(al0, _cross(w0, u1))
    e = _sub(o[2], o[1])
    acc2 = _add(_add(acc1, _cross(al1, e)), _cross(w1, _cross(w1, e)))
    u2 = _scale(d2, a[2])
    w2 = _add(w1, u2)
    al2 = _add(al1, _cross(w1, u2))
    return (w0, w1, w2), (al0, al1, al2), (acc0, acc1, acc2)


@jit
def _point_acceleration(acc, al, w, r):
    """Acceleration of a point at ``r`` from a link's origin: ``acc + al x r + w x (w x r)``."""
    return _add(_add(acc, _cross(al, r)), _cross(w, _cross(w, r)))


@jit
def jdot_qdot(prm, q0, q1, q2, d0, d1, d2):
    """``Jdot dq`` (3-tuple, m/s^2): the foot's acceleration in B at zero joint acceleration."""
    o, a, _, p = _chain(prm, q0, q1, q2)
    w, al, acc = _forward(o, a, d0, d1, d2, (0.0, 0.0, 0.0))
    return _point_acceleration(acc[2], al[2], w[2], _sub(p, o[2]))


@jit
def nonlinear_torques(prm, q0, q1, q2, d0, d1, d2, gx, gy, gz):
    """``n = C(q, dq) dq + G(q)`` (3-tuple, N m) of eq:swing_leg_control by recursive Newton-Euler
    with zero joint acceleration, gravity ``(gx, gy, gz)`` in B (m/s^2) (a base acceleration of
    ``-g`` stands in for gravity).

    Backward pass: ``f_k = F_k + f_{k+1}``, moment about ``o_k``: ``n_k = N_k + (c_k - o_k) x F_k
    + n_{k+1} + (o_{k+1} - o_k) x f_{k+1}``, ``tau_k = a_k . n_k``, with ``F_k = m_k acc(c_k)`` and
    ``N_k = I_k al_k + w_k x I_k w_k``.
    """
    o, a, R, _ = _chain(prm, q0, q1, q2)
    c = _coms(prm, o, R)
    w, al, acc = _forward(o, a, d0, d1, d2, (-gx, -gy, -gz))
    f = (0.0, 0.0, 0.0)
    n = (0.0, 0.0, 0.0)
    tau = [0.0, 0.0, 0.0]
    for j in range(3):
        k = 2 - j
        r = _sub(c[k], o[k])
        F = _scale(prm[MASS + k], _point_acceleration(acc[k], al[k], w[k], r))
        N = _add(_inertia_times(prm, k, R[k], al[k]), _cross(w[k], _inertia_times(prm, k, R[k], w[k])))
        if k < 2:
            n = _add(n, _cross(_sub(o[k + 1], o[k]), f))
        n = _add(_add(N, _cross(r, F)), n)
        f = _add(F, f)
        tau[k] = _dot(a[k], n)
    return tau[0], tau[1], tau[2]


@jit
def link_angular_velocity(prm, q0, q1, q2, d0, d1, d2):
    """Angular velocity (3-tuple, rad/s, B) of the last link (the calf and its foot) relative to the
    body: ``sum_j a_j dq_j``."""
    _, a, _, _ = _chain(prm, q0, q1, q2)
    return _add(_add(_scale(d0, a[0]), _scale(d1, a[1])), _scale(d2, a[2]))
