"""A kinematic world to run the visual servo without legs (``--world kinematic``).

* The body's linear velocity follows the command through a first-order lag (time constant
  ``body_lag``); its height stays at the nominal height and its yaw at zero.
* The body rolls and pitches like a trotting base: ``roll = A_r sin(2 pi f t)``,
  ``pitch = A_p sin(2 pi f t + phase)`` about the body origin (defaults: 3 deg at 2 Hz).
* The arm integrates joint-velocity commands and stops at its joint limits.
* The camera sits on the body (robot description); the target's feature points are projected
  through the pinhole model, with optional pixel noise; a point outside the image or behind the
  camera makes the detection fail, as a real detector would.

The world's ``base_state`` is exact: it plays the part of the state estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.geometry import camera_rotation_in_body, euler_zyx_to_matrix
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.target_motion import TargetMotion
from quadtrack.state import FEATURE_OFFSETS, BaseState
from quadtrack.vision.camera import PinholeCamera


@dataclass(frozen=True)
class KinematicWorldConfig:
    """Parameters of the kinematic world.

    Attributes:
        body_lag: time constant (s) of the body velocity response.
        roll_amplitude, pitch_amplitude: oscillation amplitudes (rad).
        oscillation_frequency: (Hz).  pitch_phase: phase of pitch relative to roll (rad).
        pixel_noise: standard deviation of Gaussian pixel noise (px).
    """

    body_lag: float = 0.15
    roll_amplitude: float = math.radians(3.0)
    pitch_amplitude: float = math.radians(3.0)
    oscillation_frequency: float = 2.0
    pitch_phase: float = math.pi / 2
    pixel_noise: float = 0.0

    def __post_init__(self) -> None:
        if not self.body_lag > 0:
            raise ConfigError(f"body_lag must be > 0 s, got {self.body_lag}")
        if self.oscillation_frequency < 0 or self.pixel_noise < 0:
            raise ConfigError("oscillation_frequency and pixel_noise must be >= 0")


class KinematicWorld:
    """Body + arm + camera + moving target, integrated kinematically."""

    def __init__(self, robot: RobotDescription, motion: TargetMotion, config: KinematicWorldConfig | None = None,
                 seed: int = 0):
        self.robot = robot
        self.config = config or KinematicWorldConfig()
        self.motion = motion
        self.arm = ArmKinematics(robot.arm)
        self.camera = PinholeCamera(robot.camera)
        self.R_B_C = camera_rotation_in_body(robot.camera.pitch_down)
        self.t_B_c = np.asarray(robot.camera.mount_position, dtype=float)
        self.feature_offsets = np.asarray(FEATURE_OFFSETS, dtype=float)
        self.rng = np.random.default_rng(seed)
        self.t = 0.0
        self.p_B = np.array([0.0, 0.0, robot.nominal_height])
        self.v_B = np.zeros(3)
        self.q_arm = np.asarray(robot.arm.ready_pose, dtype=float).copy()
        self.v_cmd = np.zeros(3)
        self.qdot_cmd = np.zeros(self.arm.dof)
        self._update_attitude()

    # --- attitude of the trotting base -------------------------------------------------------
    def roll_pitch(self, t: float) -> tuple[float, float, float, float]:
        """Roll, pitch (rad) and their rates (rad/s) at time t."""
        c = self.config
        w = 2 * math.pi * c.oscillation_frequency
        roll = c.roll_amplitude * math.sin(w * t)
        pitch = c.pitch_amplitude * math.sin(w * t + c.pitch_phase)
        droll = c.roll_amplitude * w * math.cos(w * t)
        dpitch = c.pitch_amplitude * w * math.cos(w * t + c.pitch_phase)
        return roll, pitch, droll, dpitch

    def _update_attitude(self) -> None:
        roll, pitch, droll, dpitch = self.roll_pitch(self.t)
        self._R_I_B = euler_zyx_to_matrix(0.0, pitch, roll)
        # body angular velocity from ZYX Euler rates with zero yaw rate
        self._omega_B = np.array([droll, dpitch * math.cos(roll), -dpitch * math.sin(roll)])

    def R_I_B(self) -> np.ndarray:
        """Base orientation (3, 3) now."""
        return self._R_I_B

    def omega_B(self) -> np.ndarray:
        """Base angular velocity in the body frame (3,) (rad/s) now."""
        return self._omega_B.copy()

    # --- sensors ------------------------------------------------------------------------------
    def base_state(self) -> BaseState:
        return BaseState(R_I_B=self.R_I_B(), omega_B=self.omega_B(), v_B=self.v_B.copy())

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera origin (3,) and ``R_I_C`` (3, 3) in the world."""
        R = self.R_I_B()
        return self.p_B + R @ self.t_B_c, R @ self.R_B_C

    def feature_points_world(self) -> np.ndarray:
        """True 3-D feature points of the target (m, 3) in the world."""
        return self.motion.position(self.t)[None, :] + self.feature_offsets

    def detect(self) -> np.ndarray | None:
        """Pixels (m, 2) of the target's feature points, or None when any is not in the image."""
        p_c, R_I_C = self.camera_pose()
        Q = (self.feature_points_world() - p_c) @ R_I_C
        if Q[:, 2].min() <= 0.05:
            return None
        pixels = self.camera.project(Q)
        if self.config.pixel_noise > 0:
            pixels = pixels + self.rng.normal(0.0, self.config.pixel_noise, pixels.shape)
        return pixels if np.all(self.camera.in_image(pixels)) else None

    # --- ground truth (metrics only) ----------------------------------------------------------
    def end_effector_world_batch(self, t: np.ndarray, p_B: np.ndarray, q_arm: np.ndarray) -> np.ndarray:
        """End-effector positions (n, 3) for logged times (n,), body positions (n, 3), joints (n, dof)."""
        p_e = self.arm.forward_batch(q_arm) @ self.arm.R_B_S.T + self.arm.t_B_S[None, :]
        out = np.empty_like(p_B)
        for k, tk in enumerate(t):
            roll, pitch, _, _ = self.roll_pitch(tk)
            out[k] = p_B[k] + euler_zyx_to_matrix(0.0, pitch, roll) @ p_e[k]
        return out

    def target_position(self) -> np.ndarray:
        return self.motion.position(self.t)

    def target_velocity(self) -> np.ndarray:
        return self.motion.velocity(self.t)

    # --- actuation ----------------------------------------------------------------------------
    def command(self, v_B: np.ndarray, q_arm_dot: np.ndarray) -> None:
        """Set the body velocity (world, m/s; vertical ignored) and arm joint velocities (rad/s)."""
        v = np.asarray(v_B, dtype=float).copy()
        v[2] = 0.0
        self.v_cmd = v
        self.qdot_cmd = np.asarray(q_arm_dot, dtype=float).copy()

    def advance(self, duration: float) -> None:
        """Integrate exactly over ``duration`` s with the commands held constant.

        The lag has the closed form ``v(t) = v_cmd + (v0 - v_cmd) exp(-t / body_lag)``, and a constant
        joint rate stopped by a limit ends at the clipped value, so no sub-stepping is needed.
        """
        decay = math.exp(-duration / self.config.body_lag)
        dv = self.v_B - self.v_cmd
        self.p_B = self.p_B + self.v_cmd * duration + dv * self.config.body_lag * (1.0 - decay)
        self.v_B = self.v_cmd + dv * decay
        self.q_arm = self.arm.clamp(self.q_arm + self.qdot_cmd * duration)
        self.t += duration
        self._update_attitude()
