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

Everything is in scalar tuples so that Numba keeps it in registers (no arrays, no lists, no tuple
indexed at run time): the torque loop evaluates it for four legs at 500 Hz.  Rotations are applied to
vectors: a plane rotation about a coordinate axis, Rodrigues' formula (``geometry.rotate_about_axis``,
the matrix's entries as scalars) about any other, and the chain is first evaluated in the hip
link's frame "A" (``q_0 = 0``), where ``M`` and the outboard links' geometry do not depend on ``q_0``;
only the results that live in B (foot, Jacobian, mass moment, gravity) are turned by ``Rot(a_0, q_0)``
about ``o_0``.  Parameter row layout: the constants below (``N_PARAMS`` floats).
"""

from __future__ import annotations

import math

from quadtrack.geometry import rotate_about_axis
from quadtrack.jit import jit

#: Parameter row of one leg (float64), all in B at the reference configuration: joint anchors (3 x
#: 3), joint axes (3 x 3, unit), foot centre (3), link masses (3), link CoMs (3 x 3), link inertias
#: about their CoMs (3 x 6: xx, yy, zz, xy, xz, yz), joint armatures (3), torque limits (3), per
#: joint an axis code (3): ``+-1, +-2, +-3`` when the axis is exactly ``+-x, +-y, +-z`` of B, else 0
#: (:func:`axis_code`), the joints' viscous damping (3, N m s/rad), and ``CONSTANT``: the terms of
#: :func:`mass_matrix_cs` that do not depend on ``q`` (:func:`constant_terms`, 21), computed once.
ANCHOR, AXIS, FOOT, MASS, COM, INERTIA, ARMATURE, LIMITS, AXIS_CODE, DAMPING, CONSTANT = (
    0, 9, 18, 21, 24, 33, 51, 54, 57, 60, 63)
N_PARAMS = 84


def axis_code(axis) -> float:
    """``+-1, +-2, +-3`` for a unit axis exactly along ``+-x, +-y, +-z``, else 0: the joints whose
    rotations :func:`_rj` applies as a plane rotation (most legs' are: the same formula, fewer
    multiplications, the same numbers to rounding)."""
    nonzero = [i for i, v in enumerate(axis) if v != 0.0]
    if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1.0:
        return float((nonzero[0] + 1) * (1 if axis[nonzero[0]] > 0 else -1))
    return 0.0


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
def _vec(prm, i):
    return (prm[i], prm[i + 1], prm[i + 2])


@jit
def _rj(prm, j, c, s, v):
    """``Rot(a_j^0, q) v`` for joint ``j``'s reference axis (cosine ``c``, sine ``s`` of ``q``):
    Rodrigues (``geometry.rotate_about_axis``) for a general axis, a plane rotation for one along a
    coordinate axis (``AXIS_CODE``)."""
    code = prm[AXIS_CODE + j]
    if code == 0.0:
        return rotate_about_axis(_vec(prm, AXIS + 3 * j), c, s, v)
    if code < 0.0:
        code, s = -code, -s
    if code == 1.0:
        return (v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])
    if code == 2.0:
        return (c * v[0] + s * v[2], v[1], c * v[2] - s * v[0])
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


@jit
def _sym(prm, i, u):
    """``I u`` (3-tuple) for the symmetric inertia ``(xx, yy, zz, xy, xz, yz)`` at ``prm[i:i + 6]``."""
    return (prm[i] * u[0] + prm[i + 3] * u[1] + prm[i + 4] * u[2],
            prm[i + 3] * u[0] + prm[i + 1] * u[1] + prm[i + 5] * u[2],
            prm[i + 4] * u[0] + prm[i + 5] * u[1] + prm[i + 2] * u[2])


@jit
def _outboard(prm, c1, s1, c2, s2):
    """In the hip link's frame A (``q_0 = 0``): the knee anchor ``o_2``, the knee axis ``a_2`` and the
    foot ``p`` (3-tuples, m) at thigh and knee angles of cosines/sines ``(c1, s1)``, ``(c2, s2)``:
    ``o_2 = o_1 + Rot(a_1, q_1) (o_2^0 - o_1^0)``, ``a_2 = Rot(a_1, q_1) a_2^0``,
    ``p = o_2 + Rot(a_1, q_1) Rot(a_2^0, q_2) (p^0 - o_2^0)``."""
    o1, o2r = _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    a2r = _vec(prm, AXIS + 6)
    o2 = _add(o1, _rj(prm, 1, c1, s1, _sub(o2r, o1)))
    a2 = _rj(prm, 1, c1, s1, a2r)
    p = _add(o2, _rj(prm, 1, c1, s1, _rj(prm, 2, c2, s2, _sub(_vec(prm, FOOT), o2r))))
    return o2, a2, p


@jit
def _coms_a(prm, o2, c1, s1, c2, s2):
    """Link CoMs in A: ``c_0 = c_0^0``, ``c_1 = o_1 + R_1 (c_1^0 - o_1^0)``, ``c_2 = o_2 + R_2 (c_2^0 - o_2^0)``."""
    o1, o2r = _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    k1 = _add(o1, _rj(prm, 1, c1, s1, _sub(_vec(prm, COM + 3), o1)))
    k2 = _add(o2, _rj(prm, 1, c1, s1, _rj(prm, 2, c2, s2, _sub(_vec(prm, COM + 6), o2r))))
    return _vec(prm, COM), k1, k2


@jit
def _to_body(prm, c0, s0, x):
    """A point ``x`` of frame A in B: ``o_0 + Rot(a_0, q_0) (x - o_0)``."""
    o0 = _vec(prm, ANCHOR)
    return _add(o0, _rj(prm, 0, c0, s0, _sub(x, o0)))


@jit
def chain_points(prm, q0, q1, q2):
    """Joint anchors ``o_0, o_1, o_2`` and foot ``p`` (four 3-tuples, B, m) at ``q``."""
    c0, s0 = math.cos(q0), math.sin(q0)
    o2, _, p = _outboard(prm, math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2))
    return (_vec(prm, ANCHOR), _to_body(prm, c0, s0, _vec(prm, ANCHOR + 3)), _to_body(prm, c0, s0, o2),
            _to_body(prm, c0, s0, p))


@jit
def foot_kinematics(prm, q0, q1, q2):
    """Foot centre ``p`` (3-tuple, B, m) and Jacobian ``J = dp/dq`` (row-major 9-tuple, m/rad),
    column ``j`` ``a_j x (p - o_j)`` (columns 1 and 2 formed in A, then turned into B)."""
    c0, s0, c1, s1, c2, s2 = joint_trig(q0, q1, q2)
    return foot_kinematics_cs(prm, c0, s0, c1, s1, c2, s2)


@jit
def joint_trig(q0, q1, q2):
    """``(cos q0, sin q0, cos q1, sin q1, cos q2, sin q2)``: what the ``*_cs`` kernels take, so that a
    caller that needs several of them computes the sines and cosines once."""
    return math.cos(q0), math.sin(q0), math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)


@jit
def foot_kinematics_cs(prm, c0, s0, c1, s1, c2, s2):
    """:func:`foot_kinematics` from the joints' cosines and sines (:func:`joint_trig`)."""
    o2, a2, pa = _outboard(prm, c1, s1, c2, s2)
    a0, o0 = _vec(prm, AXIS), _vec(prm, ANCHOR)
    k1 = _cross(_vec(prm, AXIS + 3), _sub(pa, _vec(prm, ANCHOR + 3)))
    k2 = _cross(a2, _sub(pa, o2))
    p = _add(o0, _rj(prm, 0, c0, s0, _sub(pa, o0)))
    j0 = _cross(a0, _sub(p, o0))
    j1 = _rj(prm, 0, c0, s0, k1)
    j2 = _rj(prm, 0, c0, s0, k2)
    return p, (j0[0], j1[0], j2[0], j0[1], j1[1], j2[1], j0[2], j1[2], j2[2])


@jit
def mass_moment(prm, q0, q1, q2):
    """First mass moment ``sum_k m_k c_k`` (3-tuple, kg m) of the leg's three links in B."""
    c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
    o2, _, _ = _outboard(prm, c1, s1, c2, s2)
    k0, k1, k2 = _coms_a(prm, o2, c1, s1, c2, s2)
    m0, m1, m2 = prm[MASS], prm[MASS + 1], prm[MASS + 2]
    m = m0 + m1 + m2
    o0 = _vec(prm, ANCHOR)
    r = _add(_add(_scale(m0, _sub(k0, o0)), _scale(m1, _sub(k1, o0))), _scale(m2, _sub(k2, o0)))
    return _add(_scale(m, o0), _rj(prm, 0, math.cos(q0), math.sin(q0), r))


@jit
def mass_matrix(prm, q1, q2):
    """:func:`mass_matrix_cs` at thigh and knee angles ``q1``, ``q2`` (rad)."""
    return mass_matrix_cs(prm, math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2))


@jit
def mass_matrix_cs(prm, c1, s1, c2, s2):
    """Joint-space inertia ``M(q)`` (row-major 9-tuple, kg m^2), armature included (independent of
    the abduction angle ``q0``)::

        M_ij = sum_{k >= max(i, j)} m_k (a_i x (c_k - o_i)) . (a_j x (c_k - o_j)) + a_i . I_k a_j

    each link's term in its own reference axes (link k's frame turned back by ``R_k``), where its CoM
    offset ``c_k - o_k``, inertia ``I_k^0`` and axis ``a_k^0`` are constants and only the inboard axes
    and anchors turn: ``x' = Rot(a_k^0, -q_k) x`` from link k-1's axes to link k's.  ``c1, s1, c2,
    s2``: the thigh and knee angles' cosines and sines.
    """
    o0, o1, o2 = _vec(prm, ANCHOR), _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    a0, a1 = _vec(prm, AXIS), _vec(prm, AXIS + 3)
    m1, m2 = prm[MASS + 1], prm[MASS + 2]
    I1, I2 = INERTIA + 6, INERTIA + 12
    k = CONSTANT  # the q-independent terms (constant_terms)
    r1, v11, w1 = _vec(prm, k + 3), _vec(prm, k + 6), _vec(prm, k + 9)
    r2, v22, w2 = _vec(prm, k + 12), _vec(prm, k + 15), _vec(prm, k + 18)
    # link 1, in its axes: a_0' = Rot(a_1, -q_1) a_0, c_1 - o_0 = (c_1^0 - o_1^0) + Rot(a_1, -q_1) (o_1^0 - o_0^0)
    u0 = _rj(prm, 1, c1, -s1, a0)
    e01 = _rj(prm, 1, c1, -s1, _sub(o1, o0))
    v10 = _cross(u0, _add(r1, e01))
    w0 = _sym(prm, I1, u0)
    M00 = prm[k] + m1 * _dot(v10, v10) + _dot(u0, w0)
    M01 = m1 * _dot(v10, v11) + _dot(u0, w1)
    M11 = prm[k + 1]
    # link 2, in its axes: the two inboard axes and anchors turned once more by Rot(a_2, -q_2)
    u0 = _rj(prm, 2, c2, -s2, u0)
    u1 = _rj(prm, 2, c2, -s2, a1)
    b1 = _add(r2, _rj(prm, 2, c2, -s2, _sub(o2, o1)))
    b0 = _add(b1, _rj(prm, 2, c2, -s2, e01))
    v20, v21 = _cross(u0, b0), _cross(u1, b1)
    w0, w1 = _sym(prm, I2, u0), _sym(prm, I2, u1)
    M00 += m2 * _dot(v20, v20) + _dot(u0, w0)
    M01 += m2 * _dot(v20, v21) + _dot(u0, w1)
    M02 = m2 * _dot(v20, v22) + _dot(u0, w2)
    M11 += m2 * _dot(v21, v21) + _dot(u1, w1)
    M12 = m2 * _dot(v21, v22) + _dot(u1, w2)
    return M00, M01, M02, M01, M11, M12, M02, M12, prm[k + 2]


@jit
def constant_terms(prm):
    """The q-independent terms of :func:`mass_matrix_cs` (21-tuple), each link's in its own axes:
    ``M00`` of the hip link, ``armature_0 + m_0 |a_0 x (c_0 - o_0)|^2 + a_0 . I_0 a_0``; ``M11`` of
    the thigh link, ``armature_1 + m_1 |v_11|^2 + a_1 . w_1``; all of ``M22``,
    ``armature_2 + m_2 |v_22|^2 + a_2 . w_2``; then ``r_1 = c_1 - o_1``, ``v_11 = a_1 x r_1``,
    ``w_1 = I_1 a_1``, ``r_2 = c_2 - o_2``, ``v_22 = a_2 x r_2``, ``w_2 = I_2 a_2`` (3 each); the
    layout ``CONSTANT`` of the parameter row, filled by ``LegChain.params``."""
    o0, o1, o2 = _vec(prm, ANCHOR), _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    a0, a1, a2 = _vec(prm, AXIS), _vec(prm, AXIS + 3), _vec(prm, AXIS + 6)
    v00 = _cross(a0, _sub(_vec(prm, COM), o0))
    M00 = prm[ARMATURE] + prm[MASS] * _dot(v00, v00) + _dot(a0, _sym(prm, INERTIA, a0))
    r1 = _sub(_vec(prm, COM + 3), o1)
    v11, w1 = _cross(a1, r1), _sym(prm, INERTIA + 6, a1)
    M11 = prm[ARMATURE + 1] + prm[MASS + 1] * _dot(v11, v11) + _dot(a1, w1)
    r2 = _sub(_vec(prm, COM + 6), o2)
    v22, w2 = _cross(a2, r2), _sym(prm, INERTIA + 12, a2)
    M22 = prm[ARMATURE + 2] + prm[MASS + 2] * _dot(v22, v22) + _dot(a2, w2)
    return (M00, M11, M22, r1[0], r1[1], r1[2], v11[0], v11[1], v11[2], w1[0], w1[1], w1[2],
            r2[0], r2[1], r2[2], v22[0], v22[1], v22[2], w2[0], w2[1], w2[2])


@jit
def _point_acceleration(acc, al, w, r):
    """Acceleration of a point at ``r`` from a link's origin: ``acc + al x r + w x (w x r)``."""
    return _add(_add(acc, _cross(al, r)), _cross(w, _cross(w, r)))


@jit
def _forward(prm, o2, a2, d0, d1, d2, acc0):
    """The forward recursion at zero joint acceleration, in A: per link ``k`` its angular velocity
    ``w_k = w_{k-1} + a_k dq_k``, angular acceleration ``al_k = al_{k-1} + w_{k-1} x a_k dq_k`` and the
    linear acceleration of its joint origin ``acc_k = acc_{k-1} + al_{k-1} x (o_k - o_{k-1})
    + w_{k-1} x (w_{k-1} x (o_k - o_{k-1}))`` from ``acc_0 = acc0`` (3-tuples)."""
    o0, o1 = _vec(prm, ANCHOR), _vec(prm, ANCHOR + 3)
    w0 = _scale(d0, _vec(prm, AXIS))
    e = _sub(o1, o0)
    acc1 = _add(acc0, _cross(w0, _cross(w0, e)))  # al_0 = 0
    u1 = _scale(d1, _vec(prm, AXIS + 3))
    w1 = _add(w0, u1)
    al1 = _cross(w0, u1)
    acc2 = _point_acceleration(acc1, al1, w1, _sub(o2, o1))
    u2 = _scale(d2, a2)
    w2 = _add(w1, u2)
    al2 = _add(al1, _cross(w1, u2))
    return w0, w1, w2, al1, al2, acc1, acc2


@jit
def jdot_qdot(prm, q0, q1, q2, d0, d1, d2):
    """``Jdot dq`` (3-tuple, m/s^2): the foot's acceleration in B at zero joint acceleration."""
    return jdot_qdot_cs(prm, joint_trig(q0, q1, q2), d0, d1, d2)


@jit
def jdot_qdot_cs(prm, trig, d0, d1, d2):
    """:func:`jdot_qdot` from the joints' cosines and sines ``trig`` (:func:`joint_trig`)."""
    c0, s0, c1, s1, c2, s2 = trig
    o2, a2, p = _outboard(prm, c1, s1, c2, s2)
    _, _, w2, _, al2, _, acc2 = _forward(prm, o2, a2, d0, d1, d2, (0.0, 0.0, 0.0))
    return _rj(prm, 0, c0, s0, _point_acceleration(acc2, al2, w2, _sub(p, o2)))


@jit
def _link_force(prm, k, acc, al, w):
    """Link ``k``'s inertial force ``F = m (acc + al x r + w x (w x r))`` and moment about its CoM
    ``N = I al + w x I w`` in its own axes (``r = c_k^0 - o_k^0``, ``I = I_k^0``)."""
    r = _sub(_vec(prm, COM + 3 * k), _vec(prm, ANCHOR + 3 * k))
    F = _scale(prm[MASS + k], _point_acceleration(acc, al, w, r))
    i = INERTIA + 6 * k
    return F, _add(_add(_sym(prm, i, al), _cross(w, _sym(prm, i, w))), _cross(r, F))


@jit
def nonlinear_torques(prm, q0, q1, q2, d0, d1, d2, gx, gy, gz):
    """:func:`nonlinear_torques_cs` at the joint angles ``q`` (rad)."""
    return nonlinear_torques_cs(prm, joint_trig(q0, q1, q2), d0, d1, d2, gx, gy, gz)


@jit
def nonlinear_torques_cs(prm, trig, d0, d1, d2, gx, gy, gz):
    """``n = C(q, dq) dq + G(q)`` (3-tuple, N m) of eq:swing_leg_control by recursive Newton-Euler
    with zero joint acceleration, gravity ``(gx, gy, gz)`` in B (m/s^2) (a base acceleration of
    ``-g`` stands in for gravity).

    Each link's quantities in its own reference axes (its offsets, CoM, inertia and axis constant
    there); ``x' = Rot(a_k^0, -q_k) x`` carries a vector from link k-1's axes to link k's.  Forward:
    ``w_k = w_{k-1}' + a_k dq_k``, ``al_k = al_{k-1}' + w_{k-1}' x a_k dq_k``, joint-origin
    acceleration ``acc_k = (acc_{k-1} + al_{k-1} x e + w_{k-1} x (w_{k-1} x e))'`` with ``e = o_k^0 -
    o_{k-1}^0``.  Backward: ``f_k = F_k + f_{k+1}``, moment about ``o_k``: ``n_k = N_k + r_k x F_k +
    n_{k+1} + e x f_{k+1}`` (the outboard ones carried back by ``Rot(a_{k+1}^0, q_{k+1})``),
    ``tau_k = a_k . n_k``.  ``trig``: :func:`joint_trig` of the joint angles.
    """
    c0, s0, c1, s1, c2, s2 = trig
    o0, o1, o2 = _vec(prm, ANCHOR), _vec(prm, ANCHOR + 3), _vec(prm, ANCHOR + 6)
    a0, a1, a2 = _vec(prm, AXIS), _vec(prm, AXIS + 3), _vec(prm, AXIS + 6)
    e01, e12 = _sub(o1, o0), _sub(o2, o1)
    # link 0: w = a_0 dq_0 (a_0 is fixed in its axes), al = 0
    acc0 = _rj(prm, 0, c0, -s0, (-gx, -gy, -gz))
    w0 = _scale(d0, a0)
    # link 1
    acc1 = _rj(prm, 1, c1, -s1, _add(acc0, _cross(w0, _cross(w0, e01))))
    wp = _rj(prm, 1, c1, -s1, w0)
    u = _scale(d1, a1)
    w1 = _add(wp, u)
    al1 = _cross(wp, u)
    # link 2
    acc2 = _rj(prm, 2, c2, -s2, _point_acceleration(acc1, al1, w1, e12))
    wp = _rj(prm, 2, c2, -s2, w1)
    u = _scale(d2, a2)
    w2 = _add(wp, u)
    al2 = _add(_rj(prm, 2, c2, -s2, al1), _cross(wp, u))
    # backward
    f2, n2 = _link_force(prm, 2, acc2, al2, w2)
    f = _rj(prm, 2, c2, s2, f2)
    F1, n1 = _link_force(prm, 1, acc1, al1, w1)
    n1 = _add(_add(n1, _rj(prm, 2, c2, s2, n2)), _cross(e12, f))
    f1 = _add(F1, f)
    f = _rj(prm, 1, c1, s1, f1)
    _, n0 = _link_force(prm, 0, acc0, (0.0, 0.0, 0.0), w0)
    n0 = _add(_add(n0, _rj(prm, 1, c1, s1, n1)), _cross(e01, f))
    return _dot(a0, n0), _dot(a1, n1), _dot(a2, n2)


@jit
def link_angular_velocity(prm, q0, q1, q2, d0, d1, d2):
    """Angular velocity (3-tuple, rad/s, B) of the last link (the calf and its foot) relative to the
    body: ``sum_j a_j dq_j``."""
    _, a2, _ = _outboard(prm, math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2))
    w = _add(_add(_scale(d0, _vec(prm, AXIS)), _scale(d1, _vec(prm, AXIS + 3))), _scale(d2, a2))
    return _rj(prm, 0, math.cos(q0), math.sin(q0), w)
