"""Rotations, frame conventions and the small linear-algebra primitives — the only module where
conventions live, compiled once (``quadtrack.jit``) for the loops and the readable code alike.

Conventions (see ARCHITECTURE.md):

* World frame ``I``: z up; gravity is ``-GRAVITY e_z``.  Body frame ``B``: x forward, z up.
* Camera frame ``C``: z along the optical axis, x right, y down (OpenCV).
* ``R_a_b`` maps coordinates in frame ``b`` to frame ``a``: ``p_a = R_a_b @ p_b``.
* Quaternions are MuJoCo's ``(w, x, y, z)``.
* Euler angles are ZYX: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, as the paper's ``Phi_B``, and come
  as ``(yaw, pitch, roll)``.  (The SRB state of the MPC stores the same three angles in the order
  ``(roll, pitch, yaw)`` of Di Carlo 2018: ``srb_model.THETA``.)

Every function takes and returns float64 NumPy arrays (or floats); the kernels of the other modules
call them from compiled code.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.jit import jit

Array = np.ndarray

#: Magnitude of gravity (m/s^2); world gravity is ``(0, 0, -GRAVITY)``.
GRAVITY = 9.81


@jit
def skew(v):
    """Skew-symmetric matrix ``[v]x`` (3, 3) such that ``[v]x @ w == cross(v, w)``; ``v`` (3,)."""
    x, y, z = v[0], v[1], v[2]
    S = np.empty((3, 3))
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -z, y
    S[1, 0], S[1, 1], S[1, 2] = z, 0.0, -x
    S[2, 0], S[2, 1], S[2, 2] = -y, x, 0.0
    return S


@jit
def inv3(M):
    """Inverse (3, 3) of a (3, 3) matrix by its adjugate, ``adj(M) / det(M)`` (several times faster
    than ``np.linalg.inv`` at this size); raises ``LinAlgError`` when ``|det M| < 1e-300``."""
    r = inv3_rows((M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2]))
    co = np.empty((3, 3))
    for k in range(9):
        co[k // 3, k % 3] = r[k]
    return co


@jit
def inv3_rows(m):
    """:func:`inv3` of a row-major 9-tuple, as a row-major 9-tuple (no array: the compiled loops
    call it per leg and tick)."""
    a, b, c, d, e, f, g, h, i = m
    c00, c01, c02 = e * i - f * h, c * h - b * i, b * f - c * e
    c10, c11, c12 = f * g - d * i, a * i - c * g, c * d - a * f
    c20, c21, c22 = d * h - e * g, b * g - a * h, a * e - b * d
    det = a * c00 + b * c10 + c * c20
    if abs(det) < 1e-300:
        raise np.linalg.LinAlgError("singular 3x3 matrix")
    return (c00 / det, c01 / det, c02 / det, c10 / det, c11 / det, c12 / det, c20 / det, c21 / det, c22 / det)


@jit
def rot_x(angle):
    """Rotation (3, 3) about x by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.zeros((3, 3))
    R[0, 0], R[1, 1], R[1, 2], R[2, 1], R[2, 2] = 1.0, c, -s, s, c
    return R


@jit
def rot_y(angle):
    """Rotation (3, 3) about y by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.zeros((3, 3))
    R[0, 0], R[0, 2], R[1, 1], R[2, 0], R[2, 2] = c, s, 1.0, -s, c
    return R


@jit
def rot_z(angle):
    """Rotation (3, 3) about z by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.zeros((3, 3))
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c, -s, s, c, 1.0
    return R


@jit
def _mul3(A, B):
    """``A @ B`` of two (3, 3) matrices, summed in index order."""
    C = np.empty((3, 3))
    for r in range(3):
        for k in range(3):
            C[r, k] = A[r, 0] * B[0, k] + A[r, 1] * B[1, k] + A[r, 2] * B[2, k]
    return C


@jit
def euler_zyx_to_matrix(yaw, pitch, roll):
    """``R_I_B = Rz(yaw) Ry(pitch) Rx(roll)`` (3, 3); angles in rad."""
    return _mul3(_mul3(rot_z(yaw), rot_y(pitch)), rot_x(roll))


@jit
def yaw_of(R):
    """The heading ``yaw`` (rad) of ``R = Rz(yaw) Ry(pitch) Rx(roll)``: ``atan2(R_10, R_00)``."""
    return math.atan2(R[1, 0], R[0, 0])


@jit
def matrix_to_euler_zyx(R):
    """Inverse of :func:`euler_zyx_to_matrix`: ``(yaw, pitch, roll)`` (3,) in rad, pitch in
    ``[-pi/2, pi/2]``: ``pitch = -asin(R_20)``, ``roll = atan2(R_21, R_22)``, ``yaw = atan2(R_10, R_00)``."""
    out = np.empty(3)
    out[0] = yaw_of(R)
    out[1] = -math.asin(min(max(R[2, 0], -1.0), 1.0))
    out[2] = math.atan2(R[2, 1], R[2, 2])
    return out


@jit
def yaw_only(R):
    """The heading part ``Rz(yaw)`` (3, 3) of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    return rot_z(yaw_of(R))


@jit
def gravity_direction(q):
    """The world's up axis in body coordinates, ``R(q)^T e_z`` (3,) — the third row of
    :func:`quat_to_matrix` — of a unit quaternion ``q = (w, x, y, z)`` (4,) (not normalised here)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    v = np.empty(3)
    v[0], v[1], v[2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return v


@jit
def quat_to_matrix(q):
    """Rotation (3, 3) of the quaternion ``q = (w, x, y, z)`` (4,), normalised first."""
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    up = gravity_direction(np.array([w, x, y, z]))
    R[2, 0], R[2, 1], R[2, 2] = up[0], up[1], up[2]
    return R


@jit
def quat_multiply(p, q):
    """Hamilton product ``p ⊗ q`` (4,) of quaternions ``(w, x, y, z)`` (4,): the rotation ``R(p) R(q)``."""
    w, x, y, z = p[0], p[1], p[2], p[3]
    out = np.empty(4)
    out[0] = w * q[0] - x * q[1] - y * q[2] - z * q[3]
    out[1] = w * q[1] + x * q[0] + y * q[3] - z * q[2]
    out[2] = w * q[2] - x * q[3] + y * q[0] + z * q[1]
    out[3] = w * q[3] + x * q[2] - y * q[1] + z * q[0]
    return out


def euler_zyx_to_quat(yaw: float, pitch: float, roll: float) -> Array:
    """The quaternion ``(w, x, y, z)`` (4,) of ``Rz(yaw) Ry(pitch) Rx(roll)`` (rad), half-angle products."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


@jit
def matrix_to_quat(R):
    """Unit quaternion ``(w, x, y, z)`` (4,) with ``w >= 0`` of a rotation matrix (3, 3), by
    Shepperd's method (the largest of ``w, x, y, z`` first, so no division by a small number)."""
    q = np.empty(4)
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0:
        s = 2.0 * math.sqrt(t + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    else:
        i = 0
        if R[1, 1] > R[i, i]:
            i = 1
        if R[2, 2] > R[i, i]:
            i = 2
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    if q[0] < 0:
        for c in range(4):
            q[c] = -q[c]
    return q


@jit
def axis_rotation_entries(a, c, s):
    """Rodrigues' formula, ``R = c I + s [a]x + (1 - c) a a^T``: the rotation about the unit axis ``a``
    (3,) by the angle of cosine ``c`` and sine ``s``, as its nine entries row by row (a 9-tuple, so
    the compiled chains use it without an array)."""
    ax, ay, az = a[0], a[1], a[2]
    t = 1.0 - c
    return (c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay,
            t * ax * ay + s * az, c + t * ay * ay, t * ay * az - s * ax,
            t * ax * az - s * ay, t * ay * az + s * ax, c + t * az * az)


@jit
def axis_rotation_into(a, c, s, out):
    """:func:`axis_rotation_entries` written into the top-left block of ``out`` (3, 3) or (4, 4)
    (the arm's hinge writes its 4x4 motion in place)."""
    r = axis_rotation_entries(a, c, s)
    out[0, 0], out[0, 1], out[0, 2] = r[0], r[1], r[2]
    out[1, 0], out[1, 1], out[1, 2] = r[3], r[4], r[5]
    out[2, 0], out[2, 1], out[2, 2] = r[6], r[7], r[8]


@jit
def rotate_about_axis(a, c, s, v):
    """``R v`` (3-tuple) for :func:`axis_rotation_entries`' ``R``: ``v`` (3,) turned about the unit axis
    ``a`` (3,) by the angle of cosine ``c`` and sine ``s`` (the legs' chains, general axes)."""
    r = axis_rotation_entries(a, c, s)
    return (r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
            r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2])


@jit
def exp_so3(w):
    """Rotation ``exp([w]x)`` (3, 3) of a rotation vector ``w`` (3,) (rad): Rodrigues' formula
    (:func:`axis_rotation_entries`) about ``w / |w|`` by ``|w|`` (``I + [w]x`` below 1e-12 rad)."""
    angle = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if angle < 1e-12:
        R = skew(w)
        for r in range(3):
            R[r, r] += 1.0
        return R
    R = np.empty((3, 3))
    axis_rotation_into(w / angle, math.cos(angle), math.sin(angle), R)
    return R


@jit
def camera_rotation_in_body(pitch_down):
    """``R_B_C`` (3, 3) of a camera looking along body +x, tilted down by ``pitch_down`` rad.

    Camera axes in body coordinates (the columns): x_c = right = -y_B, z_c = forward and down
    ``(cos, 0, -sin)``, y_c = z_c x x_c.
    """
    c, s = math.cos(pitch_down), math.sin(pitch_down)
    R = np.zeros((3, 3))
    R[1, 0] = -1.0                                # x_c
    R[0, 1], R[2, 1] = -s, -c                     # y_c = z_c x x_c = (-s, 0, -c)
    R[0, 2], R[2, 2] = c, -s                      # z_c
    return R
