"""Reference law for the body velocity and the arm joint velocities (eq:desired_traj).

::

    v_B^d      = R_I_C (K_b e + v_T^c) + R_I_B [^B t_c]x omega_B
    q_arm_dot^d = K_a (L_t R_C'_C^T J_t J_e)^+ e      (= K_a A^+ e, A from the virtual camera)

with the desired base angular velocity zero (paper).  From eq:error_dot, with ``L_o ~ L_t`` this
gives ``e_dot ~ -(L_o K_b + K_a) e``: the visual error converges whatever the base's roll and pitch.

Choices the paper leaves open, each a field of :class:`ReferenceLawConfig`:

* ``body_gain_form``: ``"interaction_inverse"`` (default) uses ``K_b = k_b L_t^-1``, as the authors'
  released code does, so the body command is a metric displacement (m) times a rate (1/s) and the
  loop gain is about ``k_b`` whatever the distance; ``"diagonal"`` uses ``K_b = k_b I`` (m/s) literally.
* The vertical body velocity is zeroed (a trotting base keeps its height; the arm takes up height).
* The arm acts only while the target is within its workspace (paper: "the manipulator is only
  controlled when the target is in the workspace"): the horizontal metric error ``|L_t^-1 e|`` is
  below ``arm_engage_distance`` and the end effector within ``arm_reach`` of the arm base, with a
  hysteresis factor; otherwise it returns to its ready pose.
* A damped pseudo-inverse and a null-space pull to the ready pose keep the arm away from
  singularities and joint limits without changing ``A q_dot``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.geometry import inv3, skew


@dataclass(frozen=True)
class ReferenceLawConfig:
    """Gains and limits of eq:desired_traj.

    Attributes:
        k_b: body gain (1/s for ``interaction_inverse``, m/s for ``diagonal``); the default's
            reason is in docs/design.md ("Choices where the paper is silent").
        body_gain_form: ``"interaction_inverse"`` or ``"diagonal"``.
        k_a: arm gain (1/s).
        damping: damping of the pseudo-inverse (1/rad).
        null_space_gain: pull toward the ready pose in the null space of A (1/s).
        feedforward: add the observed target velocity ``v_T^c`` (the STO's output).
        compensate_body_rotation: add ``R_I_B [^B t_c]x omega_B`` (paper).
        zero_vertical: drop the vertical component of ``v_B^d``.
        arm_engage_distance: horizontal metric error (m) below which the arm servos.
        arm_reach: the arm servos only while the end effector is within this distance of S (m).
        hysteresis: the arm disengages at ``hysteresis`` times the engage thresholds.
        ready_gain: rate (1/s) at which an idle arm returns to its ready pose.
        max_body_speed: cap on ``|v_B^d|`` (m/s).  max_joint_speed: cap on each joint rate (rad/s).
        arm_centering_gain: rate (1/s) at which the body moves to bring the servoing arm's end
            effector back to its ready position (horizontally).  The law is redundant — body and
            arm both reduce ``e`` — so without this the arm keeps whatever offset the transient left
            and the camera can end up too close to the target (docs/design.md, "Arm centering").  0 is the
            paper's law.
    """

    k_b: float = 1.5
    body_gain_form: str = "interaction_inverse"
    k_a: float = 1.0
    damping: float = 0.05
    null_space_gain: float = 0.5
    feedforward: bool = True
    compensate_body_rotation: bool = True
    zero_vertical: bool = True
    arm_engage_distance: float = 0.15
    arm_reach: float = 0.80
    hysteresis: float = 1.5
    ready_gain: float = 1.0
    max_body_speed: float = 1.0
    max_joint_speed: float = 1.2
    arm_centering_gain: float = 0.5

    def __post_init__(self) -> None:
        if self.body_gain_form not in ("interaction_inverse", "diagonal"):
            raise ConfigError("body_gain_form must be 'interaction_inverse' or 'diagonal', "
                              f"got {self.body_gain_form!r}")
        for name in ("k_b", "k_a", "max_body_speed", "max_joint_speed", "arm_reach", "arm_engage_distance"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"reference law {name} must be > 0, got {getattr(self, name)}")
        for name in ("damping", "null_space_gain", "ready_gain", "arm_centering_gain"):
            if getattr(self, name) < 0:
                raise ConfigError(f"reference law {name} must be >= 0, got {getattr(self, name)}")
        if self.hysteresis < 1.0:
            raise ConfigError(f"hysteresis must be >= 1, got {self.hysteresis}")


@dataclass(frozen=True)
class ReferenceCommand:
    """Output of the reference law.

    Attributes:
        v_B: desired base linear velocity in the world frame (3,) (m/s).
        omega_B: desired base angular velocity (3,) (rad/s) — zero, as the paper.
        q_arm_dot: desired arm joint velocities (dof,) (rad/s).
        arm_active: whether the arm is servoing on e (else it returns to its ready pose).
    """

    v_B: np.ndarray
    omega_B: np.ndarray
    q_arm_dot: np.ndarray
    arm_active: bool


def damped_pinv(A: np.ndarray, damping: float) -> np.ndarray:
    """``A^T (A A^T + damping^2 I)^-1`` (n, m) of A (m, n)."""
    G = A @ A.T + damping**2 * np.eye(A.shape[0])
    return A.T @ (inv3(G) if G.shape == (3, 3) else np.linalg.inv(G))


class ReferenceLaw:
    """eq:desired_traj with workspace gating of the arm (stateful only through the gate)."""

    def __init__(self, config: ReferenceLawConfig | None = None):
        self.config = config or ReferenceLawConfig()
        self.arm_active = False

    def reset(self) -> None:
        self.arm_active = False

    def body_velocity(self, e: np.ndarray, v_T_c: np.ndarray, metric_error: np.ndarray, R_I_C: np.ndarray,
                      R_I_B: np.ndarray, omega_B: np.ndarray, t_B_c: np.ndarray) -> np.ndarray:
        """``v_B^d`` (3,) in the world frame (m/s); ``metric_error`` is ``L_t^-1 e`` (3,) in m."""
        c = self.config
        K_b_e = c.k_b * (metric_error if c.body_gain_form == "interaction_inverse" else e)
        v = R_I_C @ (K_b_e + (v_T_c if c.feedforward else 0.0))
        if c.compensate_body_rotation:
            v = v + R_I_B @ skew(t_B_c) @ omega_B
        if c.zero_vertical:
            v[2] = 0.0
        speed = float(np.linalg.norm(v))
        return v * (c.max_body_speed / speed) if speed > c.max_body_speed else v

    def _update_gate(self, metric_error: np.ndarray, R_I_C: np.ndarray, reach: float) -> bool:
        c = self.config
        metric = R_I_C @ metric_error
        horizontal = float(np.hypot(metric[0], metric[1]))
        factor = c.hysteresis if self.arm_active else 1.0
        self.arm_active = horizontal <= c.arm_engage_distance * factor and reach <= c.arm_reach * factor
        return self.arm_active

    def arm_velocity(self, e: np.ndarray, A: np.ndarray, q_arm: np.ndarray, q_ready: np.ndarray,
                     active: bool) -> np.ndarray:
        """``q_arm_dot^d`` (dof,) in rad/s."""
        c = self.config
        if active:
            A_pinv = damped_pinv(A, c.damping)
            pull = c.null_space_gain * (q_ready - q_arm)
            # (I - A^+ A) pull, without forming the (dof, dof) projector
            qdot = A_pinv @ (c.k_a * e - A @ pull) + pull
        else:
            qdot = c.ready_gain * (q_ready - q_arm)
        return np.clip(qdot, -c.max_joint_speed, c.max_joint_speed)

    def compute(self, e: np.ndarray, v_T_c: np.ndarray, L_t: np.ndarray, A: np.ndarray, R_I_C: np.ndarray,
                R_I_B: np.ndarray, omega_B: np.ndarray, t_B_c: np.ndarray, q_arm: np.ndarray,
                q_ready: np.ndarray, reach: float, ee_offset_B: np.ndarray | None = None) -> ReferenceCommand:
        """Both halves of eq:desired_traj.  ``reach`` is ``|^s t_e|`` (m); ``omega_B`` is in the body frame;
        ``ee_offset_B`` is the end effector's displacement from its ready position in the body frame (m)."""
        metric_error = inv3(L_t) @ e
        v_B = self.body_velocity(e, v_T_c, metric_error, R_I_C, R_I_B, omega_B, t_B_c)
        active = self._update_gate(metric_error, R_I_C, reach)
        if active and self.config.arm_centering_gain > 0 and ee_offset_B is not None:
            centering = R_I_B @ ee_offset_B * self.config.arm_centering_gain
            v_B = v_B + np.array([centering[0], centering[1], 0.0])
        qdot = self.arm_velocity(e, A, q_arm, q_ready, active)
        return ReferenceCommand(v_B=v_B, omega_B=np.zeros(3), q_arm_dot=qdot, arm_active=active)
