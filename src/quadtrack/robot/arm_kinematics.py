"""Forward kinematics and geometric Jacobian of the arm as a serial chain of hinges (the controller's
arm model).

Used for the virtual points ``Q_ti`` (eq:visual_manipulator), the arm Jacobian ``J_e`` of
eq:arm_joint, the computed-torque arm's limits, the grasp and the kinematic world.  The chain is
:class:`~quadtrack.robot.description.SerialChain`: a DH table converts to it exactly
(``description.chain_from_dh``) and an MJCF arm is one as it stands (body pos/quat, hinge axis/pos),
so both go through the one kernel here.  All quantities are in the arm base frame ``S`` unless a
name says otherwise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quadtrack.errors import ModelError
from quadtrack.geometry import axis_rotation_into, quat_to_matrix
from quadtrack.jit import jit
from quadtrack.robot.description import ArmDescription, SerialChain


class ArmChain(NamedTuple):
    """The chain's constants as arrays for the compiled kernels.

    Attributes:
        fixed: ``F_1 .. F_n, F_E`` (dof + 1, 4, 4): joint i's placement in the previous joint's frame
            (S for the first), then the end effector's in the last joint's frame.
        axis: hinge directions in the joints' frames (dof, 3), unit.
        pivot: a point on each hinge in its joint's frame (dof, 3) (m).
    """

    fixed: np.ndarray
    axis: np.ndarray
    pivot: np.ndarray


def _placement(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(np.asarray(quat, dtype=float))
    T[:3, 3] = pos
    return T


def arm_chain(chain: SerialChain) -> ArmChain:
    """The arrays of a :class:`SerialChain`."""
    fixed = np.stack([_placement(j.pos, j.quat) for j in chain.joints] + [_placement(chain.ee_pos, chain.ee_quat)])
    axis = np.array([j.axis for j in chain.joints], dtype=float)
    pivot = np.array([j.pivot for j in chain.joints], dtype=float)
    return ArmChain(fixed, axis, pivot)


class ArmKinematics:
    """Kinematics of the arm described by an :class:`ArmDescription` (its ``serial_chain``).

    Attributes:
        chain: the kernels' constants (:class:`ArmChain`).
        R_B_S: orientation of the arm base S in the body frame (3, 3).
        t_B_S: origin of S in the body frame (3,) (m).
        lower, upper: joint limits (dof,), ``-inf``/``inf`` for continuous joints.
    """

    def __init__(self, arm: ArmDescription):
        self.arm = arm
        serial = arm.serial_chain
        self.dof = serial.dof
        self.R_B_S = arm.mount_rotation()
        self.t_B_S = np.asarray(arm.mount_position, dtype=float)
        self.lower = np.array([-np.inf if j.lower is None else j.lower for j in serial.joints])
        self.upper = np.array([np.inf if j.upper is None else j.upper for j in serial.joints])
        self.chain = arm_chain(serial)

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ModelError(f"arm joint vector must have shape ({self.dof},), got {q.shape}")
        return q

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Transforms (dof + 1, 4, 4) in S: frame i < dof is joint i+1's frame (where its axis and
        pivot are given; for a DH arm, DH frame i turned about its z), the last is E."""
        return _chain_frames(*self.chain, self._check(q))

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        """Transforms (dof, 4, 4) in S of the links, each its joint's frame after the joint's motion
        (the MJCF body frame of the link)."""
        return _chain_link_frames(*self.chain, self._check(q))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``^s t_e`` (3,) (m) and orientation ``R_S_E`` (3, 3)."""
        T = self.frames(q)[-1]
        return T[:3, 3].copy(), T[:3, :3].copy()

    def forward_batch(self, Q: np.ndarray) -> np.ndarray:
        """End-effector positions (n, 3) in S for joint vectors Q (n, dof)."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            raise ModelError(f"arm joint vectors must have shape (n, {self.dof}), got {Q.shape}")
        return _chain_positions(*self.chain, Q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian ``J_e`` (6, dof) in S: ``[^s t_dot_e; ^s w_e] = J_e @ q_dot``.

        Column i is ``[a_i x (p_e - o_i); a_i]`` with ``a_i`` joint i's axis and ``o_i`` its pivot in S.
        """
        return self.forward_jacobian(q)[2]

    def forward_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(^s t_e, R_S_E, J_e)`` from one pass over the chain (the servo needs all three)."""
        return _chain_forward_jacobian(*self.chain, self._check(q))

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """Joint angles clipped to the limits."""
        return np.clip(q, self.lower, self.upper)


@jit
def _hinge(axis, pivot, angle, out):
    """``out`` (4, 4) = the motion of a hinge: rotation ``R = c I + s [a]x + (1 - c) a a^T`` (Rodrigues)
    about unit axis ``a`` through ``pivot`` ``o``, translation ``o - R o``."""
    axis_rotation_into(axis, math.cos(angle), math.sin(angle), out)
    for r in range(3):
        out[r, 3] = pivot[r] - (out[r, 0] * pivot[0] + out[r, 1] * pivot[1] + out[r, 2] * pivot[2])
        out[3, r] = 0.0
    out[3, 3] = 1.0


@jit
def _matmul4(A, B, out):
    for r in range(4):
        for col in range(4):
            v = 0.0
            for k in range(4):
                v += A[r, k] * B[k, col]
            out[r, col] = v


@jit
def _chain_frames(fixed, axis, pivot, q):
    """Joint frames and E (dof + 1, 4, 4) in S: ``T_i = T_{i-1}' F_i`` with ``T_{i-1}'`` the frame of
    joint i-1 after its hinge motion ``H_{i-1}(q_{i-1})`` (S for i = 1), and ``T_E = T_n' F_E``."""
    dof = q.shape[0]
    out = np.empty((dof + 1, 4, 4))
    moved = np.eye(4)
    hinge = np.empty((4, 4))
    for i in range(dof):
        _matmul4(moved, fixed[i], out[i])
        _hinge(axis[i], pivot[i], q[i], hinge)
        _matmul4(out[i], hinge, moved)
    _matmul4(moved, fixed[dof], out[dof])
    return out


@jit
def _chain_link_frames(fixed, axis, pivot, q):
    """Link frames (dof, 4, 4) in S: joint i's frame after its hinge motion, ``T_i H_i(q_i)``."""
    dof = q.shape[0]
    frames = _chain_frames(fixed, axis, pivot, q)
    out = np.empty((dof, 4, 4))
    hinge = np.empty((4, 4))
    for i in range(dof):
        _hinge(axis[i], pivot[i], q[i], hinge)
        _matmul4(frames[i], hinge, out[i])
    return out


@jit
def _chain_positions(fixed, axis, pivot, Q):
    """End-effector positions (n, 3) in S for the joint vectors Q (n, dof)."""
    n, dof = Q.shape
    out = np.empty((n, 3))
    for k in range(n):
        T = _chain_frames(fixed, axis, pivot, Q[k])
        for r in range(3):
            out[k, r] = T[dof, r, 3]
    return out


@jit
def _chain_forward_jacobian(fixed, axis, pivot, q):
    """``(p_e (3,), R_S_E (3, 3), J_e (6, dof))``; column i of ``J_e`` is ``[a_i x (p_e - o_i); a_i]``
    with ``a_i = R_i axis_i`` and ``o_i = T_i pivot_i`` (the hinge motion leaves both in place)."""
    frames = _chain_frames(fixed, axis, pivot, q)
    dof = q.shape[0]
    p_e = frames[dof, :3, 3].copy()
    J = np.empty((6, dof))
    for i in range(dof):
        F = frames[i]
        zx = F[0, 0] * axis[i, 0] + F[0, 1] * axis[i, 1] + F[0, 2] * axis[i, 2]
        zy = F[1, 0] * axis[i, 0] + F[1, 1] * axis[i, 1] + F[1, 2] * axis[i, 2]
        zz = F[2, 0] * axis[i, 0] + F[2, 1] * axis[i, 1] + F[2, 2] * axis[i, 2]
        ox = F[0, 0] * pivot[i, 0] + F[0, 1] * pivot[i, 1] + F[0, 2] * pivot[i, 2] + F[0, 3]
        oy = F[1, 0] * pivot[i, 0] + F[1, 1] * pivot[i, 1] + F[1, 2] * pivot[i, 2] + F[1, 3]
        oz = F[2, 0] * pivot[i, 0] + F[2, 1] * pivot[i, 1] + F[2, 2] * pivot[i, 2] + F[2, 3]
        dx, dy, dz = p_e[0] - ox, p_e[1] - oy, p_e[2] - oz
        J[0, i], J[1, i], J[2, i] = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
        J[3, i], J[4, i], J[5, i] = zx, zy, zz
    return p_e, frames[dof, :3, :3].copy(), J
