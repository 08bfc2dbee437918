"""Rotations and frame conventions — the only module where conventions live.

Conventions (see ARCHITECTURE.md):

* World frame ``I``: z up.  Body frame ``B``: x forward, z up.
* Camera frame ``C``: z along the optical axis, x right, y down (OpenCV).
* ``R_a_b`` maps coordinates in frame ``b`` to frame ``a``: ``p_a = R_a_b @ p_b``.
* Quaternions are MuJoCo's ``(w, x, y, z)``.
* Euler angles are ZYX: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, as the paper's ``Phi_B``.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def skew(v: Array) -> Array:
    """Skew-symmetric matrix ``[v]x`` (3, 3) such that ``[v]x @ w == cross(v, w)``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def inv3(M: Array) -> Array:
    """Inverse of a (3, 3) matrix by its adjugate (several times faster than ``np.linalg.inv`` at
    this size, which matters in the 30 Hz servo loop)."""
    a, b, c = M[0]
    d, e, f = M[1]
    g, h, i = M[2]
    co = np.array([[e * i - f * h, c * h - b * i, b * f - c * e],
                   [f * g - d * i, a * i - c * g, c * d - a * f],
                   [d * h - e * g, b * g - a * h, a * e - b * d]])
    det = a * co[0, 0] + b * co[1, 0] + c * co[2, 0]
    if abs(det) < 1e-300:
        raise np.linalg.LinAlgError("singular 3x3 matrix")
    return co / det


def rot_x(angle: float) -> Array:
    """Rotation (3, 3) about x by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Array:
    """Rotation (3, 3) about y by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Array:
    """Rotation (3, 3) about z by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_zyx_to_matrix(yaw: float, pitch: float, roll: float) -> Array:
    """``R_I_B = Rz(yaw) Ry(pitch) Rx(roll)`` (3, 3)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_to_euler_zyx(R: Array) -> Array:
    """Inverse of :func:`euler_zyx_to_matrix`: returns ``(yaw, pitch, roll)`` in rad."""
    pitch = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([yaw, pitch, roll])


def yaw_only(R: Array) -> Array:
    """The heading part ``Rz(yaw)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    return rot_z(matrix_to_euler_zyx(R)[0])


def quat_to_matrix(q: Array) -> Array:
    """Rotation (3, 3) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: Array) -> Array:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    return q if q[0] >= 0 else -q


def exp_so3(w: Array) -> Array:
    """Rotation ``exp([w]x)`` (3, 3) of a rotation vector ``w`` (rad), by Rodrigues' formula."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3) + skew(w)
    K = skew(np.asarray(w) / angle)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def transform(R: Array, p: Array) -> Array:
    """Homogeneous transform (4, 4) from rotation ``R`` (3, 3) and translation ``p`` (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def camera_rotation_in_body(pitch_down: float) -> Array:
    """``R_B_C`` (3, 3) of a camera looking along body +x, tilted down by ``pitch_down`` rad.

    Camera axes in body coordinates: x_c = right = -y_B, z_c = forward and down, y_c = z_c x x_c.
    """
    z_c = np.array([np.cos(pitch_down), 0.0, -np.sin(pitch_down)])
    x_c = np.array([0.0, -1.0, 0.0])
    y_c = np.cross(z_c, x_c)
    return np.column_stack([x_c, y_c, z_c])
