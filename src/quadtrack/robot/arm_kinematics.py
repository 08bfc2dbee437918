"""Forward kinematics and geometric Jacobian of a DH arm (the controller's arm model).

Used for the virtual points ``Q_ti`` (eq:visual_manipulator) and the arm Jacobian ``J_e`` of
eq:arm_joint.  All quantities are in the arm base frame ``S`` unless a name says otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.errors import ModelError
from quadtrack.geometry import euler_zyx_to_matrix
from quadtrack.jit import jit
from quadtrack.robot.description import ArmDescription, DHLink


def dh_transform(link: DHLink, q: float) -> np.ndarray:
    """Homogeneous transform (4, 4) ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` of one DH link at joint angle q."""
    theta = link.sign * q + link.theta_offset
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(link.alpha), np.sin(link.alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, link.a * ct],
            [st, ct * ca, -ct * sa, link.a * st],
            [0.0, sa, ca, link.d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


class ArmKinematics:
    """Kinematics of the arm described by an :class:`ArmDescription`.

    Attributes:
        R_B_S: orientation of the arm base S in the body frame (3, 3).
        t_B_S: origin of S in the body frame (3,) (m).
        lower, upper: joint limits (dof,), ``-inf``/``inf`` for continuous joints.
    """

    def __init__(self, arm: ArmDescription):
        self.arm = arm
        self.links = arm.links
        self.dof = arm.dof
        roll, pitch, yaw = arm.mount_rpy
        self.R_B_S = euler_zyx_to_matrix(yaw, pitch, roll)
        self.t_B_S = np.asarray(arm.mount_position, dtype=float)
        self.lower = np.array([-np.inf if lk.lower is None else lk.lower for lk in self.links])
        self.upper = np.array([np.inf if lk.upper is None else lk.upper for lk in self.links])
        self._signs = np.array([lk.sign for lk in self.links])
        self._offsets = np.array([lk.theta_offset for lk in self.links])
        self._constant = np.stack([dh_transform(DHLink(lk.alpha, lk.a, lk.d), 0.0) for lk in self.links])

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ModelError(f"arm joint vector must have shape ({self.dof},), got {q.shape}")
        return q

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Transforms (dof + 1, 4, 4) of DH frames 0..dof in S; frame 0 is S itself, the last is E."""
        return _dh_frames(self._constant, self._signs, self._offsets, self._check(q))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``^s t_e`` (3,) (m) and orientation ``R_S_E`` (3, 3)."""
        T = self.frames(q)[-1]
        return T[:3, 3].copy(), T[:3, :3].copy()

    def forward_batch(self, Q: np.ndarray) -> np.ndarray:
        """End-effector positions (n, 3) in S for joint vectors Q (n, dof), vectorised over n."""
        Q = np.asarray(Q, dtype=float)
        theta = Q * self._signs[None, :] + self._offsets[None, :]
        cos, sin = np.cos(theta)[..., None], np.sin(theta)[..., None]
        C = self._constant[None]
        local = np.repeat(C, len(Q), axis=0)
        local[:, :, 0] = cos * C[:, :, 0] - sin * C[:, :, 1]
        local[:, :, 1] = sin * C[:, :, 0] + cos * C[:, :, 1]
        T = local[:, 0]
        for i in range(1, self.dof):
            T = T @ local[:, i]
        return T[:, :3, 3].copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian ``J_e`` (6, dof) in S: ``[^s t_dot_e; ^s w_e] = J_e @ q_dot``.

        Column i is ``[sign_i z_{i-1} x (p_e - p_{i-1}); sign_i z_{i-1}]``.
        """
        return self.forward_jacobian(q)[2]

    def forward_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(^s t_e, R_S_E, J_e)`` from one pass over the chain (the servo needs all three)."""
        return _dh_forward_jacobian(self._constant, self._signs, self._offsets, self._check(q))

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """Joint angles clipped to the limits."""
        return np.clip(q, self.lower, self.upper)


@jit
def _dh_frames(constant, signs, offsets, q):
    """DH frames 0..dof (dof + 1, 4, 4): ``T_i = T_{i-1} Rz(theta_i) C_i`` with the constant part
    ``C_i = Tz(d) Tx(a) Rx(alpha)`` precomputed (``Rz`` changes only rows 0 and 1 of ``C_i``) and
    ``theta_i = sign_i q_i + offset_i``."""
    dof = q.shape[0]
    out = np.zeros((dof + 1, 4, 4))
    for r in range(4):
        out[0, r, r] = 1.0
    local = np.empty((4, 4))
    for i in range(dof):
        theta = signs[i] * q[i] + offsets[i]
        c, s = math.cos(theta), math.sin(theta)
        C = constant[i]
        for col in range(4):
            local[0, col] = c * C[0, col] - s * C[1, col]
            local[1, col] = s * C[0, col] + c * C[1, col]
            local[2, col] = C[2, col]
            local[3, col] = C[3, col]
        for r in range(4):
            for col in range(4):
                v = 0.0
                for k in range(4):
                    v += out[i, r, k] * local[k, col]
                out[i + 1, r, col] = v
    return out


@jit
def _dh_forward_jacobian(constant, signs, offsets, q):
    """``(p_e (3,), R_S_E (3, 3), J_e (6, dof))``; column i of ``J_e`` is
    ``[sign_i z_{i-1} x (p_e - p_{i-1}); sign_i z_{i-1}]``."""
    frames = _dh_frames(constant, signs, offsets, q)
    dof = q.shape[0]
    p_e = frames[dof, :3, 3].copy()
    J = np.empty((6, dof))
    for i in range(dof):
        zx, zy, zz = signs[i] * frames[i, 0, 2], signs[i] * frames[i, 1, 2], signs[i] * frames[i, 2, 2]
        dx, dy, dz = p_e[0] - frames[i, 0, 3], p_e[1] - frames[i, 1, 3], p_e[2] - frames[i, 2, 3]
        J[0, i], J[1, i], J[2, i] = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
        J[3, i], J[4, i], J[5, i] = zx, zy, zz
    return p_e, frames[dof, :3, :3].copy(), J
