"""Forward kinematics and geometric Jacobian of a DH arm (the controller's arm model).

Used for the virtual points ``Q_ti`` (eq:visual_manipulator) and the arm Jacobian ``J_e`` of
eq:arm_joint.  All quantities are in the arm base frame ``S`` unless a name says otherwise.
"""

from __future__ import annotations

import numpy as np

from quadtrack.errors import ModelError
from quadtrack.geometry import euler_zyx_to_matrix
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


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (``np.cross`` costs more than the arithmetic here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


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
        self._identity = np.eye(4)
        self._constant = np.stack([dh_transform(DHLink(lk.alpha, lk.a, lk.d), 0.0) for lk in self.links])

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ModelError(f"arm joint vector must have shape ({self.dof},), got {q.shape}")
        return q

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Transforms (dof + 1, 4, 4) of DH frames 0..dof in S; frame 0 is S itself, the last is E."""
        q = self._check(q)
        theta = self._signs * q + self._offsets
        cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
        # Rz(theta_i) @ C_i with C_i = Tz(d) Tx(a) Rx(alpha) precomputed: only rows 0 and 1 change.
        C = self._constant
        local = C.copy()
        local[:, 0] = cos * C[:, 0] - sin * C[:, 1]
        local[:, 1] = sin * C[:, 0] + cos * C[:, 1]
        out = np.empty((self.dof + 1, 4, 4))
        out[0] = self._identity
        for i in range(self.dof):
            np.matmul(out[i], local[i], out=out[i + 1])
        return out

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
        frames = self.frames(q)
        z = frames[:-1, :3, 2] * self._signs[:, None]
        p_e = frames[-1, :3, 3]
        J = np.empty((6, self.dof))
        J[:3] = cross_rows(z, p_e[None, :] - frames[:-1, :3, 3]).T
        J[3:] = z.T
        return p_e.copy(), frames[-1, :3, :3].copy(), J

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """Joint angles clipped to the limits."""
        return np.clip(q, self.lower, self.upper)
