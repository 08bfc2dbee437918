"""A kinematic world to run the visual servo without legs (``--world kinematic``).

* The body's planar velocity and yaw rate follow their commands through a first-order lag (time
  constant ``body_lag``); the yaw integrates the yaw rate.
* The posture the behaviours command (height offset from the nominal height, pitch) follows through
  a first-order lag of time constant ``posture_lag``, as the MPC's reference does on legs.
* On top of it the body rolls and pitches like a trotting base: ``roll = A_r sin(2 pi f t)``,
  ``pitch = theta_posture + A_p sin(2 pi f t + phase)`` about the body origin (defaults: 3 deg at
  2 Hz), so ``R_I_B = Rz(yaw) Ry(pitch) Rx(roll)``.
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
from quadtrack.geometry import camera_rotation_in_body, euler_zyx_to_matrix, rot_z
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.target_motion import TargetMotion
from quadtrack.state import FEATURE_OFFSETS, BaseState
from quadtrack.vision.camera import PinholeCamera


@dataclass(frozen=True)
class KinematicWorldConfig:
    """Parameters of the kinematic world.

    Attributes:
        body_lag: time constant (s) of the body's velocity and yaw-rate response.
        posture_lag: time constant (s) of the height and pitch response to the posture command.
        roll_amplitude, pitch_amplitude: oscillation amplitudes (rad).
        oscillation_frequency: (Hz).  pitch_phase: phase of pitch relative to roll (rad).
        pixel_noise: standard deviation of Gaussian pixel noise (px).
    """

    body_lag: float = 0.15
    posture_lag: float = 0.3
    roll_amplitude: float = math.radians(3.0)
    pitch_amplitude: float = math.radians(3.0)
    oscillation_frequency: float = 2.0
    pitch_phase: float = math.pi / 2
    pixel_noise: float = 0.0

    def __post_init__(self) -> None:
        for name in ("body_lag", "posture_lag"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"kinematic.{name} must be > 0 s, got {getattr(self, name)}")
        if self.oscillation_frequency < 0 or self.pixel_noise < 0:
            raise ConfigError("oscillation_frequency and pixel_noise must be >= 0")


def _lag(x0, x_cmd, tau: float, duration: float):
    """First-order lag ``x' = (x_cmd - x) / tau`` over ``duration`` s with ``x_cmd`` held: the new
    value and the integral of ``x`` over the interval (closed form, no sub-stepping)."""
    decay = math.exp(-duration / tau)
    dx = x0 - x_cmd
    return x_cmd + dx * decay, x_cmd * duration + dx * tau * (1.0 - decay)


class KinematicWorld:
    """Body + arm + camera + moving target, integrated kinematically.

    ``feature_offsets``: the target's feature points from the grasp point (m), (4, 3), in the target
    frame before its heading (``state.feature_layout``; default :data:`state.FEATURE_OFFSETS`): a run
    passes the layout its servo's virtual points are built from."""

    def __init__(self, robot: RobotDescription, motion: TargetMotion, config: KinematicWorldConfig | None = None,
                 seed: int = 0, feature_offsets: np.ndarray | None = None):
        self.robot = robot
        self.config = config or KinematicWorldConfig()
        self.motion = motion
        self.arm = ArmKinematics(robot.arm)
        self.camera = PinholeCamera(robot.camera)
        self.R_B_C = camera_rotation_in_body(robot.camera.pitch_down)
        self.t_B_c = np.asarray(robot.camera.mount_position, dtype=float)
        # the board's layout turned to the target frame's heading, as the MuJoCo world draws it
        layout = FEATURE_OFFSETS if feature_offsets is None else feature_offsets
        self.feature_offsets = np.asarray(layout, dtype=float) @ rot_z(float(motion.yaw)).T
        self.rng = np.random.default_rng(seed)
        self.t = 0.0
        self.nominal_height = float(robot.nominal_height)
        self.p_B = np.array([0.0, 0.0, self.nominal_height])
        self.v_B = np.zeros(3)
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.posture = np.zeros(2)  # height offset (m), pitch (rad)
        self.q_arm = np.asarray(robot.arm.ready_pose, dtype=float).copy()
        self.v_cmd = np.zeros(3)
        self.yaw_rate_cmd = 0.0
        self.posture_cmd = np.zeros(2)
        self.qdot_cmd = np.zeros(self.arm.dof)
        self._update_attitude()

    # --- attitude of the trotting base -------------------------------------------------------
    def roll_pitch(self, t: float) -> tuple[float, float, float, float]:
        """The trot's roll and pitch oscillation (rad) and their rates (rad/s) at time t."""
        c = self.config
        w = 2 * math.pi * c.oscillation_frequency
        roll = c.roll_amplitude * math.sin(w * t)
        pitch = c.pitch_amplitude * math.sin(w * t + c.pitch_phase)
        droll = c.roll_amplitude * w * math.cos(w * t)
        dpitch = c.pitch_amplitude * w * math.cos(w * t + c.pitch_phase)
        return roll, pitch, droll, dpitch

    def _update_attitude(self) -> None:
        """``R_I_B = Rz(psi) Ry(theta) Rx(phi)`` and the body angular velocity from the ZYX rates:
        ``omega_B = (phi' - sin(theta) psi', cos(phi) theta' + sin(phi) cos(theta) psi',
        -sin(phi) theta' + cos(phi) cos(theta) psi')`` (rad/s)."""
        roll, pitch_osc, droll, dpitch_osc = self.roll_pitch(self.t)
        pitch = self.posture[1] + pitch_osc
        dpitch = dpitch_osc + (self.posture_cmd[1] - self.posture[1]) / self.config.posture_lag
        dyaw = self.yaw_rate
        self._R_I_B = euler_zyx_to_matrix(self.yaw, pitch, roll)
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        self._omega_B = np.array([droll - sp * dyaw, cr * dpitch + sr * cp * dyaw, -sr * dpitch + cr * cp * dyaw])

    def R_I_B(self) -> np.ndarray:
        """Base orientation (3, 3) now."""
        return self._R_I_B

    def omega_B(self) -> np.ndarray:
        """Base angular velocity in the body frame (3,) (rad/s) now."""
        return self._omega_B.copy()

    # --- sensors ------------------------------------------------------------------------------
    def base_state(self) -> BaseState:
        """The exact base state (this world's stand-in for the state estimator); ``v_B`` in the world."""
        return BaseState(R_I_B=self.R_I_B(), omega_B=self.omega_B(), v_B=self.v_B.copy(), p_B=self.p_B.copy())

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
    def end_effector_world(self) -> np.ndarray:
        """The end effector's position (3,) in the world now (m)."""
        p_S = self.arm.forward(self.q_arm)[0]
        return self.p_B + self.R_I_B() @ (self.arm.R_B_S @ p_S + self.arm.t_B_S)

    def target_position(self) -> np.ndarray:
        return self.motion.position(self.t)

    def target_velocity(self) -> np.ndarray:
        return self.motion.velocity(self.t)

    # --- actuation ----------------------------------------------------------------------------
    def command(self, v_B: np.ndarray, q_arm_dot: np.ndarray, yaw_rate: float = 0.0,
                posture: tuple[float, float] = (0.0, 0.0)) -> None:
        """Set the body velocity (world, m/s; vertical ignored), the arm joint velocities (rad/s), the
        yaw rate (rad/s) and the posture (height offset from the nominal height in m, pitch in rad)."""
        v = np.asarray(v_B, dtype=float).copy()
        v[2] = 0.0
        self.v_cmd = v
        self.qdot_cmd = np.asarray(q_arm_dot, dtype=float).copy()
        self.yaw_rate_cmd = float(yaw_rate)
        self.posture_cmd = np.asarray(posture, dtype=float).copy()

    def advance(self, duration: float) -> None:
        """Integrate exactly over ``duration`` s with the commands held constant (the lags in closed
        form; a constant joint rate stopped by a limit ends at the clipped value)."""
        c = self.config
        self.v_B, dp = _lag(self.v_B, self.v_cmd, c.body_lag, duration)
        self.yaw_rate, dyaw = _lag(self.yaw_rate, self.yaw_rate_cmd, c.body_lag, duration)
        self.posture, _ = _lag(self.posture, self.posture_cmd, c.posture_lag, duration)
        self.p_B = self.p_B + dp
        self.p_B[2] = self.nominal_height + self.posture[0]
        self.yaw = (self.yaw + dyaw + math.pi) % (2.0 * math.pi) - math.pi
        self.q_arm = self.arm.clamp(self.q_arm + self.qdot_cmd * duration)
        self.t += duration
        self._update_attitude()
