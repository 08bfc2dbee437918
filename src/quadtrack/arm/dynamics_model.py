"""The controller's own rigid-body model of the robot (the paper uses Pinocchio; we use MuJoCo's
dynamics functions on a separate, robot-only model: the robot's own MjSpec, compiled from the
description the controller was given).

It is fed the *estimated* base state and the joint encoders — never the simulator's state — and
gives the joint-space mass matrix ``M(q)`` and the nonlinear effects ``n(q, v)`` (Coriolis,
centrifugal, gravity) of eq:arm_control_3.

Generalised velocity layout (MuJoCo's free joint): base linear velocity in the world frame (3),
base angular velocity in the body frame (3), then the joints in ``robot_interface`` order.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.geometry import matrix_to_quat
from quadtrack.jit import jit
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotModel


class ControllerDynamics:
    """Robot-only MuJoCo model with the state set from measurements."""

    def __init__(self, desc: RobotDescription, robot: RobotModel | None = None):
        """Args:
            desc: the description the model is built from.
            robot: the robot whose spec and names to use (default the default robot).
        """
        from quadtrack.mujoco_runtime import import_mujoco
        from quadtrack.robot.catalog import default_robot

        self.mujoco = import_mujoco()
        robot = robot or default_robot()
        names = robot.names
        self.model = robot.spec(desc).compile()
        self.data = self.mujoco.MjData(self.model)
        m = self.model
        self.leg_q = np.array([m.joint(n).qposadr[0] for n in names.leg_joints])
        self.leg_v = np.array([m.joint(n).dofadr[0] for n in names.leg_joints])
        self.arm_q = np.array([m.joint(n).qposadr[0] for n in names.arm_joints])
        self.arm_v = np.array([m.joint(n).dofadr[0] for n in names.arm_joints])
        self.base_v = np.arange(6)
        self._M = np.zeros((m.nv, m.nv))
        self._root = m.body(names.base_body).id
        self._total_mass = float(m.body_subtreemass[self._root])
        self._g = -float(m.opt.gravity[2])
        self._g_base = np.zeros(6)
        # MjData's arrays are allocated once: keep views, and write the state through one kernel
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._subtree_com, self._xpos = self.data.subtree_com, self.data.xpos
        self._idx = tuple(np.asarray(i, dtype=np.int64) for i in (self.leg_q, self.leg_v, self.arm_q, self.arm_v))

    def update(self, p_B: np.ndarray, R_I_B: np.ndarray, v_B: np.ndarray, omega_B: np.ndarray,
               q_legs: np.ndarray, dq_legs: np.ndarray, q_arm: np.ndarray, dq_arm: np.ndarray) -> None:
        """Set the state: base position (3,) m, ``R_I_B`` (3, 3), base velocity (3,) m/s in the world,
        angular velocity (3,) rad/s in the body frame, joint angles and rates; then compute M, n and
        the base's gravity wrench."""
        d, mj, m = self.data, self.mujoco, self.model
        set_floating_state(self._qpos, self._qvel, p_B, R_I_B, v_B, omega_B, q_legs, dq_legs, q_arm, dq_arm,
                           *self._idx)
        # Only what M and the bias forces need: kinematics, composite inertia, RNE with zero qacc.
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_crb(m, d)
        mj.mj_fullM(m, d, self._M)
        mj.mj_comVel(m, d)
        mj.mj_rne(m, d, 0, d.qfrc_bias)
        # gravity's share of the free joint's bias, in closed form (no second RNE pass): the weight
        # M_tot g at the whole robot's CoM c, as (world force, body-frame moment about p_B)
        _base_gravity(self._g_base, self._total_mass * self._g, self._subtree_com[self._root], self._xpos[self._root],
                      R_I_B)

    @property
    def M(self) -> np.ndarray:
        """Joint-space mass matrix (nv, nv)."""
        return self._M

    @property
    def n(self) -> np.ndarray:
        """Nonlinear effects ``n = C(q, v) v + g(q)`` (nv,)."""
        return self.data.qfrc_bias

    @property
    def g_base(self) -> np.ndarray:
        """The gravity part of ``n`` on the base's six dofs (6,): ``(0, 0, M_tot g)`` (N, world) and
        ``R_I_B^T ((c - p_B) x (0, 0, M_tot g))`` (N m, body frame), ``c`` the whole robot's CoM."""
        return self._g_base


@jit
def set_floating_state(qpos, qvel, p, R, v, w, q_legs, dq_legs, q_arm, dq_arm, leg_q, leg_v, arm_q, arm_v):
    """Write the free base (position, ``R_I_B`` as a unit quaternion ``(w, x, y, z)`` with ``w >= 0``,
    by ``geometry.matrix_to_quat``; world velocity, body rate) and the joints into
    MuJoCo's ``qpos`` / ``qvel``."""
    for k in range(3):
        qpos[k] = p[k]
        qvel[k] = v[k]
        qvel[3 + k] = w[k]
    q = matrix_to_quat(R)
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for k in range(4):
        qpos[3 + k] = q[k] / n
    for k in range(leg_q.shape[0]):
        qpos[leg_q[k]] = q_legs[k]
        qvel[leg_v[k]] = dq_legs[k]
    for k in range(arm_q.shape[0]):
        qpos[arm_q[k]] = q_arm[k]
        qvel[arm_v[k]] = dq_arm[k]


@jit
def _base_gravity(out, weight, com, p, R):
    """``out = (0, 0, w, R^T ((c - p) x (0, 0, w)))``: gravity's share of the free joint's bias, the
    weight ``w = M_tot g`` (N) at the whole robot's CoM ``c``, as a world force and a body-frame
    moment about the base origin ``p``."""
    mx, my = (com[1] - p[1]) * weight, -(com[0] - p[0]) * weight   # the z part of the moment is zero
    out[0], out[1], out[2] = 0.0, 0.0, weight
    for k in range(3):
        out[3 + k] = R[0, k] * mx + R[1, k] * my
