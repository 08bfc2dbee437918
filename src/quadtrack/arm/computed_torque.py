"""Floating-base-coupled computed-torque control of the arm (eq:arm_control_3, after Rehman 2016).

With the legs' motion neglected (paper), the arm's equation of motion on a free-floating base is::

    M^fl q_arm_ddot + n^fl = tau_arm
    M^fl = M_arm - F^T M_B^-1 F,        n^fl = n_arm - F^T M_B^-1 n_B

where ``M_B`` (6, 6) is the base block of the mass matrix, ``F`` (6, dof) its coupling with the arm,
and ``n`` the nonlinear effects.  One correction to the literal formula: the stance legs carry the
base's weight (the MPC's ground reaction forces), so the gravity part of ``n_B`` is balanced by the
ground and is left out of the coupling term.  Used literally, the formula treats the robot as
free-falling, cancels the arm's gravity torque and lets the arm sag (``floating_base_gravity``
keeps the literal form for comparison).  The commanded acceleration is::

    q_arm_ddot = q_arm_ddot^d + K_d (q_arm_dot^d - q_arm_dot) + K_p (q_arm^d - q_arm)

The desired trajectory comes from the servo's ``q_arm_dot^d`` (30 Hz): :class:`ArmReference`
low-pass filters it, integrates it to ``q_arm^d`` and differentiates it to ``q_arm_ddot^d``.

Passive joint forces.  MuJoCo's ``n`` leaves out the joints' own dry friction ``f`` and damping
``b``.  Against a light link the law's stiffness ``M_jj K_p`` (N m/rad) is small, and dry friction
alone holds a static error of ``f / (M_jj K_p)`` rad: 0.3 rad on a Z1-class wrist (f = 1 N m), under
0.02 rad on a Kinova-class one.  Joints whose error would reach ``friction_compensation_min_error``
get the model's passive forces added to their torque (``computed_torque_kernels.passive_compensation``);
the others keep the paper's law unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.arm import computed_torque_kernels as K
from quadtrack.arm.dynamics_model import ControllerDynamics
from quadtrack.errors import ConfigError


@dataclass(frozen=True)
class ArmControlConfig:
    """Gains of the arm's torque loop.

    Attributes:
        kp: position gain (1/s^2).  kd: velocity gain (1/s).
        reference_tau: time constant (s) of the filter that smooths the 30 Hz velocity reference.
        floating_base: use ``M^fl, n^fl`` (paper) rather than the fixed-base ``M_arm, n_arm``.
        floating_base_gravity: keep gravity in ``n_B`` (the literal, free-falling form).
        max_tracking_error: cap on ``|q_arm^d - q_arm|`` per joint (rad), so a blocked arm does not
            wind up its reference.
        max_joint_speed: cap on each commanded joint rate (rad/s): a faulty command is clamped (the
            reference is also integrated within the joint limits).
        friction_compensation_min_error: static error (rad) that a joint's dry friction would hold,
            ``f / (M_jj kp)`` at the first tick's pose, from which that joint's friction and damping are
            compensated (0 compensates every joint; ``inf`` none).
        friction_smoothing: velocity scale ``s_eps`` (rad/s) over which the friction term changes sign.
    """

    kp: float = 150.0
    kd: float = 25.0
    reference_tau: float = 0.05
    floating_base: bool = True
    floating_base_gravity: bool = False
    max_tracking_error: float = 0.2
    max_joint_speed: float = 1.5
    friction_compensation_min_error: float = 0.02
    friction_smoothing: float = 0.02

    def __post_init__(self) -> None:
        if not (self.kp > 0 and self.kd > 0 and self.reference_tau > 0 and self.max_tracking_error > 0
                and self.max_joint_speed > 0):
            raise ConfigError("arm gains kp, kd, reference_tau, max_tracking_error and max_joint_speed must be > 0")
        if not (self.friction_compensation_min_error >= 0 and self.friction_smoothing > 0):
            raise ConfigError("arm.friction_compensation_min_error must be >= 0 (rad) and arm.friction_smoothing "
                              f"> 0 (rad/s); got {self.friction_compensation_min_error}, {self.friction_smoothing}")


class ArmReference:
    """``q^d, q_dot^d, q_ddot^d`` (dof,) from a piecewise-constant joint-velocity command; advanced in
    place at each torque tick by ``computed_torque_kernels.reference_and_torques`` (first-order
    filter of the command, integrated within the joint limits and near the measurement)."""

    def __init__(self, q0: np.ndarray, config: ArmControlConfig):
        self.config = config
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.qdd = np.zeros_like(self.q)
        self.command = np.zeros_like(self.q)

    def reset(self, q: np.ndarray) -> None:
        self.q = np.array(q, dtype=float)
        self.qd[:] = 0.0
        self.qdd[:] = 0.0
        self.command[:] = 0.0

    def set_command(self, q_dot_des: np.ndarray) -> None:
        """Joint-rate command (rad/s), (dof,), clamped to ``max_joint_speed``; non-finite is refused."""
        q_dot = np.asarray(q_dot_des, dtype=float)
        if q_dot.shape != self.q.shape or not np.isfinite(q_dot).all():
            raise ConfigError(f"arm joint-rate command must be {self.q.size} finite values (rad/s), got {q_dot!r}")
        self.command = np.clip(q_dot, -self.config.max_joint_speed, self.config.max_joint_speed)


class ComputedTorqueArm:
    """eq:arm_control_3 on the controller's dynamics model."""

    def __init__(self, dynamics: ControllerDynamics, q0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 torque_limits: np.ndarray, config: ArmControlConfig | None = None):
        self.config = config or ArmControlConfig()
        self.dyn = dynamics
        self.reference = ArmReference(q0, self.config)
        self.lower, self.upper = lower, upper
        self.torque_limits = np.asarray(torque_limits, dtype=float)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        # the compiled law reads the blocks as index ranges: base dofs 0..5, the arm's in one run
        arm = np.asarray(dynamics.arm_v)
        if not (np.array_equal(dynamics.base_v, np.arange(6))
                and np.array_equal(arm, np.arange(arm[0], arm[0] + arm.size))):
            raise ConfigError("the controller model must have the free base's dofs first and the arm's "
                              f"contiguous; got base {list(dynamics.base_v)}, arm {list(arm)}")
        self._a0 = int(arm[0])
        self._friction_all = np.asarray(dynamics.model.dof_frictionloss[arm], dtype=float)
        self._damping_all = np.asarray(dynamics.model.dof_damping[arm], dtype=float)
        self._passive: tuple[np.ndarray, np.ndarray] | None = None

    def compensated_joints(self) -> np.ndarray:
        """Mask (dof,) of the joints whose passive forces are compensated: dry friction would hold a
        static error ``f / (M^fl_jj kp)`` of at least ``friction_compensation_min_error`` rad in the
        dynamics model's current state."""
        M_fl, _ = self.floating_base_terms()
        static_error = self._friction_all / (np.diag(M_fl) * self.config.kp)
        return static_error >= self.config.friction_compensation_min_error

    def _passive_terms(self) -> tuple[np.ndarray, np.ndarray]:
        # chosen once, at the first tick (the ready pose): a joint that switched in and out of
        # compensation as the arm moved would kick the tool
        if self._passive is None:
            mask = self.compensated_joints()
            self._passive = (np.where(mask, self._friction_all, 0.0), np.where(mask, self._damping_all, 0.0))
        return self._passive

    def floating_base_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """``(M^fl, n^fl)`` (dof, dof), (dof,) from the dynamics model's current state."""
        c = self.config
        return K.floating_base_terms(self.dyn.M, self.dyn.n, self.dyn.g_base, self._a0, self.reference.q.size,
                                     c.floating_base, c.floating_base_gravity)

    def torques(self, dt: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Arm torques (dof,) N m after advancing the reference by ``dt`` s; the dynamics model must
        already hold the current state (``ControllerDynamics.update``)."""
        ref, c = self.reference, self.config
        friction, damping = self._passive_terms()
        return K.reference_and_torques(self.dyn.M, self.dyn.n, self.dyn.g_base, self._a0, ref.q, ref.qd, ref.qdd,
                                       ref.command, float(dt), c.reference_tau, self.lower, self.upper,
                                       c.max_tracking_error, np.asarray(q, float), np.asarray(dq, float), c.kp, c.kd,
                                       c.floating_base, c.floating_base_gravity, self.torque_limits,
                                       friction, damping, c.friction_smoothing)
