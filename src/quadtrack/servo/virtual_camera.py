"""Virtual points around the end effector, seen from the virtual camera frame ``C'``.

The virtual camera ``C'`` shares the camera's origin and heading but has the base's roll and pitch
removed: ``R_I_C' = Rz(yaw) R_B_C``.  Equations (paper labels):

* eq:visual_manipulator   ``Q'_ti = (R_C'_C)^T Q_ti``: where the virtual point would be seen if the
  base were level, expressed in the real camera frame ``C`` (so it compares with the target's rays).
* eq:Qti_kinematics       ``Q'_ti_dot = (R_C'_C)^T Q_ti_dot - [Omega_c]x Q'_ti``  (zero yaw rate).
* eq:arm_joint            ``Q_ti_dot = J_ti J_e q_arm_dot``, ``J_ti = R_C_S [I, -[R_S_E drho_i]x]``.
* eq:ht_ht_dot            ``h_t = (1/m) sum s'_ti``, ``L_t = (1/m) sum pi'_ti / |Q'_ti|``,
  ``h_t_dot = -[Omega_c]x h_t + A q_arm_dot`` with ``A = (1/m) sum pi'_ti / |Q'_ti| (R_C'_C)^T J_ti J_e``.

The paper factors ``A`` as ``L_t (R_C'_C)^T J_t J_e`` with ``J_t`` the mean of ``J_ti``; that is exact
when the offsets do not rotate with the end effector and close otherwise.  We keep the exact sum,
which is what ``h_t_dot`` really is (checked by finite differences in the tests).

The offsets ``drho_i`` are given either in the end-effector frame E (the paper's eq:arm_joint:
they turn with the gripper) or fixed to the arm base (the authors' released code: only the
end-effector position moves them, so ``e = 0`` pins the end-effector position, not its orientation).
Fixed to the arm base, they describe the upright target's feature layout in the body frame B (for
the authors' arm S and B are parallel) and are used in S as ``drho_i^S = R_B_S^T drho_i``, so an arm
mounted pitched, rolled or yawed on the trunk sees the same goal ``h_t`` for the same end-effector
point in B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from quadtrack.errors import ConfigError, FeatureError
from quadtrack.geometry import camera_rotation_in_body, rot_y, skew
from quadtrack.jit import jit
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import CameraDescription
from quadtrack.state import FEATURE_OFFSETS
from quadtrack.vision.spherical_features import MIN_POINTS, point_features


@dataclass(frozen=True)
class VirtualPointsConfig:
    """Where the virtual points sit relative to the end effector.

    Attributes:
        offsets: ``drho_i`` (m, 3) in m; by default the target's feature layout, so that ``e = 0``
            when the end effector is at the grasp point.
        frame: ``"arm_base"`` (offsets fixed to the arm base, given along the body axes B) or
            ``"end_effector"`` (offsets fixed in E).
    """

    offsets: tuple[tuple[float, float, float], ...] = field(default=FEATURE_OFFSETS)
    frame: Literal["arm_base", "end_effector"] = "arm_base"

    def __post_init__(self) -> None:
        arr = np.asarray(self.offsets, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < MIN_POINTS:
            raise ConfigError(f"virtual point offsets must be (m, 3) with m >= {MIN_POINTS}, got {arr.shape}")
        if self.frame not in ("arm_base", "end_effector"):
            raise ConfigError(f"virtual point frame must be 'arm_base' or 'end_effector', got {self.frame!r}")


@dataclass(frozen=True)
class VirtualFeatures:
    """Arm features at one instant, all in the real camera frame C.

    Attributes:
        h_t: centroid (3,).   L_t: interaction matrix (3, 3) in 1/m.
        A: arm interaction ``d h_t / d q_arm`` (3, dof) in 1/rad — ``L_t R^T J_t J_e`` of eq:ht_dot.
        Q_prime: virtual points ``Q'_ti`` (m, 3) in m.   R_Cp_C: ``R_C'_C`` (3, 3).
        p_e: end-effector position in the arm base frame S (3,) in m.
    """

    h_t: np.ndarray
    L_t: np.ndarray
    A: np.ndarray
    Q_prime: np.ndarray
    R_Cp_C: np.ndarray
    p_e: np.ndarray


class VirtualCamera:
    """Computes ``h_t, L_t`` and the arm interaction ``A`` from arm joints and base attitude."""

    def __init__(self, arm: ArmKinematics, camera: CameraDescription, config: VirtualPointsConfig | None = None):
        self.arm = arm
        self.config = config or VirtualPointsConfig()
        self.offsets = np.asarray(self.config.offsets, dtype=float)  # the layout, as configured
        # the offsets the chain uses: fixed to the arm base, along the body axes, into S (the mount's
        # orientation); fixed in E as they are
        self._rho = np.ascontiguousarray(self.offsets @ arm.R_B_S) if self.config.frame == "arm_base" \
            else self.offsets
        self.R_B_C = camera_rotation_in_body(camera.pitch_down)
        self.t_B_c = np.asarray(camera.mount_position, dtype=float)
        self.R_C_S = self.R_B_C.T @ arm.R_B_S
        self.t_C_S = self.R_B_C.T @ (arm.t_B_S - self.t_B_c)

    def R_Cp_C(self, R_I_B: np.ndarray) -> np.ndarray:
        """``R_C'_C = R_B_C^T R_rp R_B_C`` (3, 3), with ``R_rp = Rz(yaw)^T R_I_B`` the roll-pitch part."""
        return virtual_camera_rotation(np.ascontiguousarray(R_I_B, dtype=float), self.R_B_C)

    def _offsets_in_S(self, R_S_E: np.ndarray) -> np.ndarray:
        return self._rho @ R_S_E.T if self.config.frame == "end_effector" else self._rho

    def points_camera(self, q_arm: np.ndarray) -> np.ndarray:
        """Virtual points ``Q_ti`` (m, 3) in the camera frame (before the virtual-camera correction)."""
        p_e, R_S_E = self.arm.forward(q_arm)
        pts_S = p_e[None, :] + self._offsets_in_S(R_S_E)
        return pts_S @ self.R_C_S.T + self.t_C_S[None, :]

    def features(self, q_arm: np.ndarray, R_I_B: np.ndarray, reference_pitch: float = 0.0) -> VirtualFeatures:
        """``h_t, L_t, A, Q'_ti`` at arm joints ``q_arm`` (dof,) and base attitude ``R_I_B`` (3, 3).

        ``reference_pitch`` (rad) is a commanded body pitch: the virtual camera then removes the
        base's roll and pitch about ``Rz(yaw) Ry(reference_pitch)`` instead of the level attitude, and
        arm-base offsets, which describe the upright target, are turned back by it so that they stay
        upright (``R_S_W' = R_B_S^T Ry(reference_pitch)^T``)."""
        p_e, R_S_E, J_e = self.arm.forward_jacobian(q_arm)
        offsets = self._rho
        if reference_pitch != 0.0:
            R_I_B = R_I_B @ rot_y(reference_pitch).T
            if self.config.frame == "arm_base":
                offsets = np.ascontiguousarray(self.offsets @ rot_y(reference_pitch) @ self.arm.R_B_S)
        h_t, L_t, A, Q_prime, R_Cp_C, ok = _features(np.ascontiguousarray(R_I_B, dtype=float), self.R_B_C,
                                                     self.R_C_S, self.t_C_S, offsets,
                                                     self.config.frame == "end_effector", p_e, R_S_E, J_e)
        if not ok:
            raise FeatureError("a virtual point coincides with the camera centre")
        return VirtualFeatures(h_t=h_t, L_t=L_t, A=A, Q_prime=Q_prime, R_Cp_C=R_Cp_C, p_e=p_e)

    def ht_rate(self, q_arm: np.ndarray, q_arm_dot: np.ndarray, R_I_B: np.ndarray, omega_c: np.ndarray,
                yaw_rate: float = 0.0) -> np.ndarray:
        """``h_t_dot`` (3,) — eq:ht_dot, plus the base yaw-rate term the paper leaves out.

        ``omega_c`` is the camera's angular velocity in C (rad/s).  A yaw rate turns ``C'`` with the
        base, so the rotation seen by the virtual points is ``Omega_c - yaw_rate R_C_I e_z``.
        """
        f = self.features(q_arm, R_I_B)
        R_C_I = (R_I_B @ self.R_B_C).T
        omega_eff = np.asarray(omega_c) - yaw_rate * R_C_I[:, 2]
        return -skew(omega_eff) @ f.h_t + f.A @ np.asarray(q_arm_dot)


@jit
def _matmul(A, B):
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@jit
def virtual_camera_rotation(R_I_B, R_B_C):
    """``R_C'_C = R_B_C^T (Rz(yaw)^T R_I_B) R_B_C`` (3, 3): the base's roll and pitch seen in the
    camera frame (eq:visual_manipulator), with ``Rz(yaw)`` read off ``R_I_B`` (3, 3) as
    ``cos = R_00 / n``, ``sin = R_10 / n``, ``n = hypot(R_00, R_10)``."""
    c, s = R_I_B[0, 0], R_I_B[1, 0]
    n = math.sqrt(c * c + s * s)
    Rz_T = np.array([[c / n, s / n, 0.0], [-s / n, c / n, 0.0], [0.0, 0.0, 1.0]])
    return _matmul(_matmul(R_B_C.T.copy(), _matmul(Rz_T, R_I_B)), R_B_C)


@jit
def _features(R_I_B, R_B_C, R_C_S, t_C_S, offsets, end_effector_frame, p_e, R_S_E, J_e):
    """``(h_t, L_t, A, Q', R_C'_C, ok)`` of ``VirtualCamera.features`` (the module's equations),
    compiled: the servo evaluates them every 30 Hz tick.  ``ok`` is False when a virtual point
    coincides with the camera centre."""
    R_Cp_C = virtual_camera_rotation(R_I_B, R_B_C)
    R_C_Cp = R_Cp_C.T.copy()
    m = offsets.shape[0]
    rho = _matmul(offsets, R_S_E.T.copy()) if end_effector_frame else offsets.copy()
    M_C = _matmul(R_C_Cp, R_C_S)  # S-frame vectors into C, through the virtual camera
    # eq:visual_manipulator: Q'_ti = R_C'_C^T Q_ti with Q_ti = R_C_S (p_e + drho_i) + t_C_S
    Q = np.empty((m, 3))
    for i in range(m):
        for k in range(3):
            v = R_C_Cp[k, 0] * t_C_S[0] + R_C_Cp[k, 1] * t_C_S[1] + R_C_Cp[k, 2] * t_C_S[2]
            for j in range(3):
                v += M_C[k, j] * (p_e[j] + rho[i, j])
            Q[i, k] = v
    # h_t and L_t = (1/m) sum (I - s_i s_i^T) / r_i of the virtual points (eq:ht)
    h_t, L_t, r, S, ok = point_features(Q)
    J_lin = _matmul(M_C, J_e[:3].copy())
    dof = J_e.shape[1]
    if not end_effector_frame:
        # offsets fixed in S: every J_ti J_e is the same, and the sum factors exactly
        return h_t, L_t, _matmul(L_t, J_lin), Q, R_Cp_C, ok
    # J_ti J_e = R_C_S (J_v - [R_S_E drho_i]x J_w), eq:arm_joint; each point has its own P_i
    A = np.zeros((3, dof))
    cols = np.empty((3, dof))
    for i in range(m):
        for j in range(dof):
            wx, wy, wz = J_e[3, j], J_e[4, j], J_e[5, j]
            # -rho_i x w
            cols[0, j] = -(rho[i, 1] * wz - rho[i, 2] * wy)
            cols[1, j] = -(rho[i, 2] * wx - rho[i, 0] * wz)
            cols[2, j] = -(rho[i, 0] * wy - rho[i, 1] * wx)
        G = _matmul(M_C, cols)
        for a in range(3):
            for j in range(dof):
                v = 0.0
                for b in range(3):
                    P_ab = ((1.0 if a == b else 0.0) - S[i, a] * S[i, b]) / r[i]
                    v += P_ab * (J_lin[b, j] + G[b, j])
                A[a, j] += v / m
    return h_t, L_t, A, Q, R_Cp_C, ok
