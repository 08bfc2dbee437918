"""The locomotion controller: estimator, gait, footholds, swing, MPC and leg torques wired together.

It is a pure function of measurements (``sim.robot_interface`` readings) and its own state; it never
sees the simulator.  The three rates are driven by the caller (``sim.runner``)::

    update_estimator(imu, joints)     400 Hz   base position/velocity       (estimator)
    update_mpc(t)                     100 Hz   GRFs, footholds                (mpc, footholds)
    leg_torques(t, joints) -> (12,)   500 Hz+  eq:leg_control                 (swing, leg_control)

Command: ``set_command(vx, vy, yaw_rate)`` — the body-frame planar velocity ``v_B^d`` (m/s) and yaw
rate (rad/s) that the servo layer produces (eq:desired_traj keeps the body angular velocity zero;
the behaviours around it turn the body toward the target).  Commands are clamped to ``max_speed``
and ``max_yaw_rate`` (a faulty upstream command cannot drive the legs beyond what they are made for),
a non-finite one is refused, and they are slew-limited by ``max_accel``.  ``set_posture(height_offset,
pitch)`` moves the body's height and pitch about the nominal stance, so that low and high targets
stay reachable and in view.

Start-up: the robot stands (all feet loaded, MPC balancing) for ``stand_time`` s, then trots.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.locomotion import leg_kernels
from quadtrack.locomotion.attitude_filter import AttitudeFilter, AttitudeFilterConfig
from quadtrack.locomotion.estimator import BaseEstimate, EstimatorConfig, LinearKalmanEstimator
from quadtrack.locomotion.footholds import FootholdConfig
from quadtrack.locomotion.gait import STAND, TROT, GaitConfig, PhaseGait
from quadtrack.locomotion.leg_control import LegControlConfig
from quadtrack.locomotion.leg_model import make_leg_models
from quadtrack.locomotion.margin import MarginConfig, MarginGovernor
from quadtrack.locomotion.mpc import ConvexMpc, MpcConfig, MpcOutput
from quadtrack.locomotion.mpc_kernels import integrate_command
from quadtrack.locomotion.mpc_problem import BodyCommand
from quadtrack.locomotion.plan_inputs import PlanModel, plan_inputs
from quadtrack.locomotion.srb_model import SrbParams
from quadtrack.robot.description import RobotDescription

Array = np.ndarray


@dataclass(frozen=True)
class LocomotionConfig:
    """Everything the controller needs, written out with each run.

    Attributes:
        mpc: MPC problem and backend.  gait: the walking gait.  footholds, swing_height (m),
        legs: leg torque gains.  estimator: Kalman filter noise and rate.
        attitude: the attitude filter used when the IMU reports no orientation (a 6-axis IMU).
        margin: the governor that scales the command down as slip, tilt or torque use the margin.
        stand_time: standing phase before trotting (s).
        max_accel: slew limit of the commanded planar velocity (m/s^2) and yaw rate (rad/s^2).
        trust_window: fraction of a stance at its start and end over which the estimator's trust
            in that foot ramps between 0 and 1.
        q_arm: arm pose for the SRB inertia (rad), (dof,); ``None`` = the description's ready pose.
        max_position_lead: how far (m) the integrated reference position may run ahead of the
            estimate; the reference is integrated from the command (not restarted at the robot
            each tick) so that the position weights act as integral action on the velocity error.
        max_yaw_lead: the same for the reference heading (rad).
        max_speed: cap on the commanded planar speed (m/s).  max_yaw_rate: on the yaw rate (rad/s).
    """

    mpc: MpcConfig = field(default_factory=MpcConfig)
    gait: GaitConfig = TROT
    footholds: FootholdConfig = field(default_factory=FootholdConfig)
    swing_height: float = 0.08
    touchdown_depth: float = 0.02
    legs: LegControlConfig = field(default_factory=LegControlConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    attitude: AttitudeFilterConfig = field(default_factory=AttitudeFilterConfig)
    margin: MarginConfig = field(default_factory=MarginConfig)
    stand_time: float = 0.5
    max_accel: float = 1.0
    trust_window: float = 0.1
    q_arm: tuple[float, ...] | None = None
    max_position_lead: float = 0.10
    max_yaw_lead: float = 0.20
    max_speed: float = 1.0
    max_yaw_rate: float = 1.0

    def __post_init__(self) -> None:
        require(self.stand_time >= 0, ConfigError, f"stand_time must be >= 0 s, got {self.stand_time}")
        require(self.max_accel > 0, ConfigError, f"max_accel must be > 0, got {self.max_accel}")
        require(self.max_speed > 0 and self.max_yaw_rate > 0, ConfigError,
                f"max_speed and max_yaw_rate must be > 0, got {self.max_speed}, {self.max_yaw_rate}")
        # checked here once: the torque loop evaluates the swing without building a SwingTrajectory
        require(self.swing_height >= 0, ConfigError, f"swing height must be >= 0 m, got {self.swing_height}")
        require(0 <= self.trust_window < 0.5, ConfigError, f"trust_window must be in [0, 0.5), got "
                                                           f"{self.trust_window}")
        if self.q_arm is not None:
            # a pose read back from JSON arrives as a list: keep the config hashable and comparable
            object.__setattr__(self, "q_arm", tuple(float(v) for v in self.q_arm))

    def to_dict(self) -> dict:
        return asdict(self)


class LocomotionController:
    """Trotting controller of the quadruped (arm treated as part of the body).

    Args:
        desc: robot description (leg geometry, masses, torque limits).
        config: controller settings.
    """

    def __init__(self, desc: RobotDescription | None = None, config: LocomotionConfig | None = None) -> None:
        self.desc = desc or RobotDescription()
        self.config = config or LocomotionConfig()
        c = self.config
        self.legs = make_leg_models(self.desc.leg_chains)
        # one contact height for the estimator and footholds: the feet are alike on every robot we know
        foot_radius = float(np.mean([leg.chain.foot_radius for leg in self.legs]))
        self._leg_params = np.array([leg.params for leg in self.legs])
        self._leg_gains = c.legs.gain_rows()
        q_arm = None if c.q_arm is None else np.asarray(c.q_arm, float)
        self.srb, self.com_body = SrbParams.from_description(self.desc, q_arm)
        self.mpc = ConvexMpc(self.srb, c.mpc)
        # the feet's contact height is the robot's, as for the footholds below
        self.estimator = LinearKalmanEstimator(self.legs, replace(c.estimator, foot_radius=foot_radius))
        self.attitude = AttitudeFilter(c.attitude)
        self.margin = MarginGovernor(c.margin)
        self._torque_limits = np.concatenate([leg.torque_limits for leg in self.legs])
        self._torque_fraction = 0.0
        self.footholds_config = FootholdConfig(**{**asdict(c.footholds),
                                                  "foot_radius": foot_radius,
                                                  "height": self.desc.nominal_height})
        self.shoulders = np.array([leg.shoulder for leg in self.legs])
        self.stand = PhaseGait(STAND)
        self.walk = PhaseGait(c.gait, t0=c.stand_time)
        self._plan_model = self._make_plan_model()
        self._command = np.zeros(3)    # target (vx, vy, yaw rate), body frame
        self._world_command: Array | None = None  # (vx, vy, yaw rate) in I, when commanded so
        self._command_now = np.zeros(3)  # slew-limited
        self._t_command = None
        self._posture = (0.0, 0.0)  # (height offset (m), pitch (rad)) about the nominal stance
        self.grf = np.zeros((4, 3))
        self.footholds = np.zeros((4, 3))
        # written by the torque kernel: lift-off points and the last stance flags
        self._tick_work = leg_kernels.LegTickWork(np.zeros((4, 3)), np.ones(4, dtype=bool))
        lc = c.legs
        # the torque tick's constants, per gait (stand, walk)
        self._tick_models = tuple(
            leg_kernels.LegTickModel(lc.leg_params(self._leg_params), self._leg_gains, float(gait.duty),
                                     float(c.gait.swing_duration), float(c.swing_height), float(c.touchdown_depth),
                                     bool(lc.swing_feedforward), float(lc.torque_scale)) for gait in (STAND, c.gait))
        self._joints = None
        self.last_imu = None  # the IMU reading the estimator last used (for the run's log)
        self.last_mpc: MpcOutput | None = None
        self._ref_origin: tuple[float, float, float] | None = None  # integrated (x, y, yaw) of the reference
        self._mpc_stance: list[bool] | None = None
        self._mpc_valid_until = -np.inf  # no stance change before this time (s)

    # ----------------------------------------------------------------------------- inputs
    def set_command(self, vx: float, vy: float, yaw_rate: float) -> None:
        """Body-frame planar velocity ``v_B^d`` (m/s) and yaw rate (rad/s), clamped to the limits."""
        self._command = self._clamped(vx, vy, yaw_rate)
        self._world_command = None

    def _clamped(self, vx: float, vy: float, yaw_rate: float) -> Array:
        """``(vx, vy, yaw_rate)`` with the planar speed and the yaw rate within the config's caps."""
        c = self.config
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(yaw_rate)):
            raise ConfigError(f"velocity command must be finite, got ({vx}, {vy}, {yaw_rate})")
        speed = math.hypot(vx, vy)
        scale = c.max_speed / speed if speed > c.max_speed else 1.0
        return np.array([vx * scale, vy * scale, min(max(yaw_rate, -c.max_yaw_rate), c.max_yaw_rate)])

    def set_world_velocity_command(self, v_world: Array, yaw_rate: float = 0.0) -> None:
        """World-frame base velocity (m/s), (3,) or (2,) — eq:desired_traj's ``v_B^d`` is in I — and yaw
        rate (rad/s).  The planar part is turned into the body frame with the estimated heading at
        each MPC tick; the vertical part is ignored (the body keeps its nominal height)."""
        v = np.asarray(v_world, dtype=float)
        if v.shape not in ((2,), (3,)) or not np.isfinite(v).all():  # the message only when raised (30 Hz)
            raise ConfigError(f"world velocity command must be 2 or 3 finite values (m/s), got {v!r}")
        self._world_command = self._clamped(float(v[0]), float(v[1]), float(yaw_rate))

    def set_posture(self, height_offset: float, pitch: float) -> None:
        """Body height offset (m) from the nominal standing height and pitch (rad, ZYX: positive
        lowers the nose) for the MPC's reference.  The caller keeps them within the legs' reach."""
        if not (math.isfinite(height_offset) and math.isfinite(pitch)):
            raise ConfigError(f"posture must be finite, got height offset {height_offset}, pitch {pitch}")
        self._posture = (float(height_offset), float(pitch))

    def set_arm_pose(self, q_arm: Array) -> None:
        """Re-derive the SRB mass properties for the arm at ``q_arm`` (rad), (dof,).  The paper uses
        one nominal arm inertia; call this when the arm moves far from it (a few ms: not per tick)."""
        self.srb, self.com_body = SrbParams.from_description(self.desc, np.asarray(q_arm, dtype=float))
        self.mpc.srb = self.srb
        self._plan_model = self._make_plan_model()

    def _make_plan_model(self) -> PlanModel:
        """``plan_inputs``' constants: the walking gait, the MPC's horizon, the body, the feet."""
        c, walk = self.config, self.walk
        return PlanModel(float(c.max_accel), float(c.stand_time), np.ascontiguousarray(self.com_body, dtype=float),
                         float(self.srb.gravity), self._leg_params, float(walk.t0), float(walk.config.period),
                         np.asarray(walk.config.offsets, dtype=float), float(walk.config.duty), int(self.mpc.horizon),
                         float(self.mpc.dt), self.shoulders, float(c.gait.stance_duration),
                         self.footholds_config.params())

    @property
    def plan_model(self) -> PlanModel:
        """The constants ``update_mpc`` hands to ``plan_inputs`` (rebuilt by ``set_arm_pose``)."""
        return self._plan_model

    @property
    def command(self) -> Array:
        """The slew-limited command now applied, ``(vx, vy, yaw_rate)``."""
        return self._command_now.copy()

    def gait_at(self, t: float) -> PhaseGait:
        return self.stand if t < self.config.stand_time else self.walk

    def contact(self, t: float) -> Array:
        return self.gait_at(t).contact(t)

    # ----------------------------------------------------------------------------- estimator
    def update_estimator(self, imu, joints) -> BaseEstimate:
        """One estimator step (call at ``config.estimator.rate_hz``).  The attitude is the IMU's
        orientation output when it has one, else the controller's own filter of gyro and
        accelerometer (``attitude_filter``), whose bias-corrected rate then replaces the gyro's."""
        t = imu.t
        gait = self.gait_at(t)
        self._joints = joints
        self.last_imu = imu
        quat, gyro = imu.quat, imu.gyro
        if quat is None:
            quat, gyro = self.attitude.update(t, imu.gyro, imu.accel)
        return self.estimator.update(t, quat, gyro, imu.accel, joints.q_legs, joints.dq_legs,
                                     gait.stance_trust(t, self.config.trust_window))

    @property
    def estimate(self) -> BaseEstimate | None:
        """The latest estimated base state (world position, velocity, attitude, rates)."""
        return self.estimator.estimate

    # ----------------------------------------------------------------------------- MPC
    def update_mpc(self, t: float) -> MpcOutput:
        """Plan ground reaction forces and footholds (call at the MPC rate)."""
        est = self.estimate
        require(est is not None and self._joints is not None, ConfigError,
                "update_estimator must run before update_mpc")
        if self._world_command is not None:
            yaw = float(est.rpy[2])
            c_yaw, s_yaw = math.cos(yaw), math.sin(yaw)
            wx, wy, wr = self._world_command.tolist()
            self._command = np.array([c_yaw * wx + s_yaw * wy, -s_yaw * wx + c_yaw * wy, wr])
        # slew-limit the command so a step command does not kick the body
        dt_cmd = 0.0 if self._t_command is None else max(0.0, t - self._t_command)
        self._t_command = t
        command = self._command * self._margin_scale(t, est)
        self._command_now, x0, schedule, self.footholds, feet_steps, valid_until = plan_inputs(
            self._plan_model, float(t), command, self._command_now, dt_cmd, est.position, est.velocity,
            est.R_I_B, est.rpy, est.omega_world, np.asarray(self._joints.q_legs, float))
        vx, vy, wz = self._command_now.tolist()
        height = self.desc.nominal_height + self._posture[0] + float(self.com_body[2])
        origin = self._integrate_reference(x0, dt_cmd, vx, vy, wz)
        out = self.mpc.update(t, x0, feet_steps, schedule, BodyCommand(vx, vy, wz, height, self._posture[1]), origin)
        self.grf = out.forces
        self.last_mpc = out
        self._mpc_stance = schedule[0].tolist()
        self._mpc_valid_until = valid_until
        return out

    def _margin_scale(self, t: float, est: BaseEstimate) -> float:
        """The margin governor's command scale (``locomotion.margin``) from the stance feet's slip, the
        tilt beyond the commanded pitch and the last leg torques."""
        j = self._joints
        trust = self.gait_at(t).stance_trust(t, self.config.trust_window)
        slip = 0.0
        if np.any(trust > 0.9):
            y, _ = self.estimator.measurement(est.R_I_B, est.omega_body, j.q_legs, j.dq_legs, np.ones(4))
            implied = y[12:24].reshape(4, 3)[:, :2]
            slip = float(np.max(np.linalg.norm(implied[trust > 0.9] - est.velocity[:2], axis=1)))
        tilt = max(abs(float(est.rpy[0])), abs(float(est.rpy[1]) - self._posture[1]))
        return self.margin.update(t, slip, tilt, self._torque_fraction)

    def _integrate_reference(self, x0: Array, dt: float, vx: float, vy: float, wz: float) -> Array:
        """The MPC reference's origin ``(x, y, yaw)`` advanced by the command over ``dt`` (s), as the
        reference itself is (``mpc_kernels.integrate_command``), then held within the lead limits."""
        hx, hy, hyaw = float(x0[3]), float(x0[4]), float(x0[2])
        if self._ref_origin is None:
            self._ref_origin = (hx, hy, hyaw)
        ox, oy, oyaw = integrate_command(*self._ref_origin, vx, vy, wz, dt)
        # the reference leads the robot by a bounded amount: integral action without wind-up
        lx, ly = ox - hx, oy - hy
        n = math.hypot(lx, ly)
        lead_max = self.config.max_position_lead
        if n > lead_max:
            ox, oy = hx + lx * lead_max / n, hy + ly * lead_max / n
        dyaw = (oyaw - hyaw + math.pi) % (2 * math.pi) - math.pi
        yaw_max = self.config.max_yaw_lead
        oyaw = hyaw + min(max(dyaw, -yaw_max), yaw_max)
        self._ref_origin = (ox, oy, oyaw)
        return np.array(self._ref_origin)

    def mpc_stale(self, t: float) -> bool:
        """True when the stance set changed since the last plan: its forces load the wrong feet, so the
        MPC should run now rather than at its next periodic tick (the gait switches between ticks)."""
        # this runs every physics step: between the plan and the gait's next phase boundary the stance
        # set cannot have changed, so the flags are compared only from there on
        if self._mpc_stance is None:
            return True
        if t + 1e-9 < self._mpc_valid_until:
            return False
        return self._mpc_stance != self.contact(t).tolist()

    # ----------------------------------------------------------------------------- leg torques
    def leg_torques(self, t: float, joints) -> Array:
        """Joint torques (12,) (N m) by eq:leg_control (call at the torque-loop rate)."""
        est = self.estimator.estimate
        if est is None:
            raise ConfigError("update_estimator must run before leg_torques")
        gait = self.gait_at(t)
        phase = gait.phase_view(t)
        # the kernel also records lift-offs: a foot that leaves the ground starts its swing where it is
        tau = leg_kernels.torque_tick_with_liftoff(
            self._tick_models[gait is self.walk], self._tick_work, np.asarray(joints.q_legs, float),
            np.asarray(joints.dq_legs, float), gait.contact_view(t), est.R_I_B, est.position, est.velocity,
            est.omega_body, self.grf, self.footholds, phase)
        self._torque_fraction = float(np.max(np.abs(tau) / self._torque_limits))
        return tau
