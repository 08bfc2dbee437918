"""The one multi-rate loop: the controllers of the quadruped manipulator against a simulated ``Robot``.

Every rate lives here.  Per physics step ``dt`` (1 kHz default) the loops due at that instant run
in the order servo (30 Hz, ``sim.servo_loop``: camera -> features -> visual servo -> commands) ->
estimator (400 Hz) -> MPC (100 Hz) -> leg and arm torques (500 Hz), their outputs are held until
the next run (zero-order hold), then the world advances one step.  The MPC also runs out of turn when the
gait's stance set changes between its ticks, so the forces never load a foot that has lifted.
Rates are rounded to whole physics steps (400 Hz at 1 kHz physics: on the steps where the 400 Hz
clock has ticked, alternately every 2 and 3 steps); the servo ticks every
``round(1 / (servo_rate_hz dt))`` steps, from the first.

Safety: the runner latches a safe stop (``SafeStop``: when, which cause, which action) on

* ``tilt``: the estimated |roll| or |pitch| exceeds ``tilt_limit`` — the robot is falling over, so
  the legs go limp: joint damping ``tau = -k_d qd``;
* ``non_finite``: a sensor reading, the estimate or a torque command is not finite;
* ``exception``: a controller (estimator, MPC, leg torques, arm, or the caller's servo) raised;
* ``qp_failures``: ``max_mpc_failures`` MPC updates in a row fell back (infeasible or late QPs).

For the last three the body is still upright, so the legs stand: a joint PD ``tau = k_p (q_ref - q)
- k_d qd`` whose reference moves from the pose at the latch to the standing pose over
``safe_stand_time`` (the encoders alone, no estimate needed).  A stand taken at a trot's speed
throws the body over its planted feet (from 1 m/s on a 0.5-friction floor it falls); so when the
locomotion loops themselves still work (the fault was the servo's or the arm's), the action is
``brake``: the locomotion controller keeps trotting with a zero command, decelerating at its
``max_accel``, and the PD stand starts once the estimated planar speed is below ``brake_speed``
(or after ``brake_timeout``, or at once if a locomotion loop fails or the body tilts meanwhile).
Either way a joint whose reading is not finite gets no torque, the arm holds the pose it had at the
latch, the MPC no longer runs once the robot stands, and the latch is final.  ``on_safe_stop`` (if
set) is called once, at the latch.

Without an arm controller the arm is held at a fixed pose by a joint PD.  External pushes (``Push``)
are a disturbance of the simulated world, applied on the base body (``xfrc_applied``).  Ground truth
is read only for the log (``RunnerLog``, walking metrics), never handed to a controller.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.jit import all_finite
from quadtrack.locomotion.controller import LocomotionController
from quadtrack.locomotion.mpc import STATUS_OK
from quadtrack.sim.fall import FallRule
from quadtrack.sim.loop_clock import LoopClock, steps_per_tick
from quadtrack.sim.rates import Rates
from quadtrack.sim.safe_stop_limits import SafeStopLimits

Array = np.ndarray


@dataclass(frozen=True)
class Push:
    """A force on the base (world frame, N), (3,), from ``start`` (s) for ``duration`` (s)."""

    force: tuple[float, float, float] = (0.0, 50.0, 0.0)
    start: float = 5.0
    duration: float = 0.1


@dataclass(frozen=True)
class RunnerConfig:
    """Attributes:
        torque_rate_hz, mpc_rate_hz, servo_rate_hz: loop rates (Hz), by default ``sim.rates.Rates``'
            (a run takes them from its ``rates`` block); the estimator's is in the controller
            config; the servo's is used when the runner has a servo loop.
        safe_stop: what latches the safe stop and how the robot then stands, and the arm's hold
            gains (``sim.safe_stop_limits``).
        fall: when the run counts as a fall (``sim.fall``: relative to the robot's standing height and
            its tilt, on the ground truth); judged by the experiment, apart from the safe stop.
        pushes: disturbances applied to the base.
        log: keep the per-torque-tick time series (``MultiRateRunner.log``: ground truth and
            estimate, for walking metrics); a caller that logs on its own turns it off.
    """

    torque_rate_hz: float = Rates.torque_hz
    mpc_rate_hz: float = Rates.mpc_hz
    servo_rate_hz: float = Rates.servo_hz
    safe_stop: SafeStopLimits = field(default_factory=SafeStopLimits)
    fall: FallRule = field(default_factory=FallRule)
    pushes: tuple[Push, ...] = ()
    log: bool = True

    def __post_init__(self) -> None:
        for name in ("torque_rate_hz", "mpc_rate_hz", "servo_rate_hz"):
            v = getattr(self, name)
            require(1 <= v <= 10000, ConfigError, f"{name} must be in [1, 10000] Hz, got {v}")


#: The controllers without which the robot cannot walk: a fault in one of them stands at once.
LOCOMOTION_LOOPS = ("estimator", "MPC", "leg torques")

#: What a guarded controller call returns once its exception has latched the safe stop.
FAILED = object()

#: What latched a safe stop (``SafeStop.cause``).
SAFE_STOP_CAUSES = ("tilt", "non_finite", "exception", "qp_failures")


@dataclass(frozen=True)
class SafeStop:
    """A latched safe stop.

    Attributes:
        t: time of the latch (s).  cause: one of ``SAFE_STOP_CAUSES``.
        action: ``"damp"`` (joint damping), ``"stand"`` (PD to the standing pose) or ``"brake"``
            (decelerate with the locomotion controller, then stand; module docstring).
        detail: what was seen, in words.
    """

    t: float
    cause: str
    action: str
    detail: str

    @property
    def message(self) -> str:
        return f"t={self.t:.3f} s: {self.detail}; {self.action} safe stop latched ({self.cause})"

    def to_dict(self) -> dict:
        return {"t_s": self.t, **{k: v for k, v in asdict(self).items() if k != "t"}}


@dataclass
class RunnerLog:
    """Time series of a run (one row per torque-loop tick), each column packed as float64 (8 bytes
    a value, not a NumPy object per row: an hour's walk at 500 Hz stays in the tens of MB)."""

    columns: dict[str, array] = field(default_factory=dict)
    shapes: dict[str, tuple[int, ...]] = field(default_factory=dict)

    def add(self, **values) -> None:
        for k, v in values.items():
            v = np.asarray(v, dtype=float)
            if k not in self.columns:
                self.columns[k], self.shapes[k] = array("d"), v.shape
            elif v.shape != self.shapes[k]:
                raise ValueError(f"log column {k}: a row of shape {v.shape}, the column's is {self.shapes[k]}")
            self.columns[k].frombytes(v.tobytes())

    def arrays(self) -> dict[str, Array]:
        """Each column as an array ``(rows, *shape of a row)``."""
        return {k: np.frombuffer(v, dtype=float).reshape(-1, *self.shapes[k]).copy() for k, v in self.columns.items()}


class MultiRateRunner:
    """Drive ``controller`` (locomotion), the arm and the servo against ``world`` (a ``MujocoWorld``:
    the ``Robot`` interface plus ``step``).

    Args:
        q_arm_hold: arm pose the default PD holds (rad), (dof,); default the ready pose.
        arm_controller: optional ``f(t, joints, estimate) -> tau_arm (dof,)`` run at the torque rate
            in place of the PD hold (e.g. the arm's computed-torque law).
        servo: optional ``ServoLoop`` (``sim.servo_loop``) that :meth:`run` ticks at ``servo_rate_hz``;
            without one, the caller changes the command (``controller.set_command``) between steps.
    """

    def __init__(self, world, controller: LocomotionController, config: RunnerConfig | None = None,
                 q_arm_hold: Array | None = None, arm_controller=None, servo=None) -> None:
        self.world = world
        self.ctrl = controller
        self.config = config or RunnerConfig()
        self.dt = world.dt
        c = self.config
        self.clocks = (LoopClock(controller.config.estimator.rate_hz), LoopClock(c.mpc_rate_hz),
                       LoopClock(c.torque_rate_hz))  # estimator, MPC, torques (``sim.loop_clock``)
        self.q_arm_hold = np.asarray(world.desc.arm.ready_pose if q_arm_hold is None else q_arm_hold, float)
        self.arm_controller = arm_controller
        self.servo = servo
        self.servo_every = steps_per_tick(c.servo_rate_hz, self.dt)  # physics steps per servo tick
        self.servo_dt = self.servo_every * self.dt
        self.safe_state: SafeStop | None = None
        self.on_safe_stop: Callable[[SafeStop], None] | None = None
        self._q_stand = np.asarray(world.desc.standing_leg_pose, float)
        self._q_latch = self._q_stand.copy()   # leg pose where the safe stand starts
        self.braking = False                   # a braking safe stop has not stood yet
        self.stand_t: float | None = None      # when the safe stand started (s)
        self._mpc_fallbacks = 0                # consecutive MPC fallbacks
        self._last_joints = None
        self.log = RunnerLog()
        self.mpc_ms = array("d")  # per MPC update (ms); packed floats: a long run's memory stays small
        self.mpc_status: list[str] = []
        self._tau = np.zeros(12)
        self._arm_kp, self._arm_kd = np.asarray(c.safe_stop.arm_kp, float), np.asarray(c.safe_stop.arm_kd, float)
        self.steps = 0  # physics steps taken

    @property
    def safe_stop(self) -> str | None:
        """The latched safe stop in words (``None`` while running normally)."""
        return None if self.safe_state is None else self.safe_state.message

    def latch(self, t: float, cause: str, detail: str, joints=None, brake: bool = False) -> None:
        """Latch the safe stop; ``joints``: the reading at the latch, if any.  ``brake``: the
        locomotion loops still work, so the robot decelerates before it stands (module docstring).
        Once latched, a further fault only ends a brake early (a tilt then damps)."""
        if self.safe_state is not None:
            if self.braking and not brake:
                if cause == "tilt":
                    self.safe_state = SafeStop(self.safe_state.t, self.safe_state.cause, "damp",
                                               f"{self.safe_state.detail}; then {detail}")
                self._stand(t, joints)
            return
        action = "damp" if cause == "tilt" else "brake" if brake else "stand"
        self.safe_state = SafeStop(float(t), cause, action, detail)
        joints = joints if joints is not None else self._last_joints
        if joints is not None:
            q_arm = np.asarray(joints.q_arm, float)
            self.q_arm_hold = np.where(np.isfinite(q_arm), q_arm, self.q_arm_hold)
        if action == "brake":
            self.braking = True
            self.ctrl.set_command(0.0, 0.0, 0.0)
            self.ctrl.set_posture(0.0, 0.0)
        else:
            self._stand(t, joints)
        if self.on_safe_stop is not None:
            self.on_safe_stop(self.safe_state)

    def _stand(self, t: float, joints) -> None:
        """Start the PD stand (or the damping) from the legs' present pose."""
        self.braking = False
        self.stand_t = float(t)
        joints = joints if joints is not None else self._last_joints
        if joints is not None:
            q = np.asarray(joints.q_legs, float)
            self._q_latch = np.where(np.isfinite(q), q, self._q_stand)

    def latch_exception(self, t: float, where: str, exc: BaseException, joints=None) -> None:
        """Latch the safe stop for an exception raised by the controller ``where``; a fault outside
        the locomotion loops (the servo's, the arm's) brakes before it stands."""
        self.latch(t, "exception", f"{where} raised {type(exc).__name__}: {exc}", joints,
                   brake=where not in LOCOMOTION_LOOPS)

    def _brake_done(self, t: float) -> bool:
        """The braking robot is slow enough (or has braked long enough) to stand."""
        est = self.ctrl.estimate
        limits = self.config.safe_stop
        slow = est is not None and float(np.hypot(est.velocity[0], est.velocity[1])) < limits.brake_speed
        return (slow and not np.any(self.ctrl.command)) or t - self.safe_state.t >= limits.brake_timeout

    def step(self) -> None:
        """One physics step with every loop that is due, in the order estimator, MPC, torques."""
        w = self.world
        t = w.time()
        est_due, mpc_due, tau_due = self._due(t)
        if w.stale:
            # a robot on the wall clock dropped this step's readings for newer ones (its controller
            # is behind): the loops would only delay the tick that can still be met; the held
            # commands act (the clocks above have moved on, as the robot's schedule has)
            w.step()
            self.steps += 1
            return
        # the encoders are read only on the steps where a loop uses them
        joints = self._read_joints(t) if (est_due or tau_due) else None
        if est_due:
            self._estimator_tick(t, joints)
        if (self.safe_state is None or self.braking) and (mpc_due or self.ctrl.mpc_stale(t)):
            self._mpc_tick(t, joints)
        if tau_due:
            self._torque_tick(t, joints)
        if self.config.pushes:
            self._apply_pushes(t)
        w.step()
        self.steps += 1

    def _due(self, t: float) -> tuple[bool, bool, bool]:
        """Which of the estimator, MPC and torque loops are due at ``t``; advances their clocks."""
        est, mpc, tau = self.clocks
        return est.due(t), mpc.due(t), tau.due(t)

    def _read_joints(self, t: float):
        """The encoders, checked: a non-finite reading latches the safe stop."""
        joints = self.world.read_joints()
        if self.safe_state is None and not _joints_finite(joints):
            self.latch(t, "non_finite", "non-finite joint encoder reading", joints)
        self._last_joints = joints
        return joints

    def _guarded(self, t: float, where: str, joints, fn: Callable, *args):
        """``fn(*args)``, or ``FAILED`` once the exception it raised has latched the safe stop: a
        controller that raises never ends the loop (the actuators must keep receiving safe torques)."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - any controller fault latches the stop
            self.latch_exception(t, where, exc, joints)
            return FAILED

    def _estimator_tick(self, t: float, joints) -> None:
        imu = self.world.read_imu()
        if self.safe_state is None and not _imu_finite(imu):
            self.latch(t, "non_finite", "non-finite IMU reading", joints)
        est = self._guarded(t, "estimator", joints, self.ctrl.update_estimator, imu, joints)
        if est is not FAILED and (self.safe_state is None or self.braking):
            self._check_estimate(t, est, joints)

    def _mpc_tick(self, t: float, joints) -> None:
        out = self._guarded(t, "MPC", joints, self.ctrl.update_mpc, t)
        if out is FAILED:
            return
        self.mpc_ms.append(out.build_ms + out.solve_ms)
        self.mpc_status.append(out.status)
        self._mpc_fallbacks = 0 if out.status == STATUS_OK else self._mpc_fallbacks + 1
        if self._mpc_fallbacks >= self.config.safe_stop.max_mpc_failures:
            self.latch(t, "qp_failures", f"{self._mpc_fallbacks} MPC updates in a row fell back "
                                         f"({out.message})", joints)

    def _torque_tick(self, t: float, joints) -> None:
        """The legs' and the arm's torques (the safe stop's once latched), then the log row."""
        if self.braking and self._brake_done(t):
            self._stand(t, joints)
        if self.safe_state is None or self.braking:
            tau = self._guarded(t, "leg torques", joints, self.ctrl.leg_torques, t, joints)
            if tau is not FAILED:
                self._tau = tau
                if not all_finite(tau):
                    self.latch(t, "non_finite", "non-finite leg torques", joints)
        if self.safe_state is not None and not self.braking:
            self._tau = self._safe_leg_torques(t, joints)
        self.world.set_leg_torques(self._tau)
        self.world.set_arm_torques(self._arm_torques(t, joints))
        if self.config.log:
            self._log(t, joints)

    def _arm_torques(self, t: float, joints) -> Array:
        """The arm controller's torques, or the PD hold (no controller, a safe stop, or a fault)."""
        tau_arm = None
        if self.arm_controller is not None and self.safe_state is None:
            tau_arm = self._guarded(t, "arm controller", joints, self.arm_controller, t, joints, self.ctrl.estimate)
            if tau_arm is FAILED:
                tau_arm = None
            elif not all_finite(tau_arm):
                self.latch(t, "non_finite", "non-finite arm torques", joints, brake=True)
                tau_arm = None
        if tau_arm is None:
            q_arm, dq_arm = np.asarray(joints.q_arm, float), np.asarray(joints.dq_arm, float)
            tau_arm = _finite(self._arm_kp * (self.q_arm_hold - q_arm) - self._arm_kd * dq_arm)
        return tau_arm

    def _check_estimate(self, t: float, est, joints) -> None:
        if not (all_finite(est.position) and all_finite(est.velocity) and all_finite(est.rpy)
                and all_finite(est.omega_body)):
            self.latch(t, "non_finite", "non-finite state estimate (a faulty IMU or encoder reading)", joints)
            return
        roll, pitch = est.rpy[0], est.rpy[1]
        if max(abs(roll), abs(pitch)) > self.config.safe_stop.tilt_limit:
            self.latch(t, "tilt", f"|roll|={abs(roll):.2f} or |pitch|={abs(pitch):.2f} rad exceeds "
                                  f"{self.config.safe_stop.tilt_limit} rad", joints)

    def _safe_leg_torques(self, t: float, joints) -> Array:
        """The latched stop's leg torques (12,): damping, or the PD stand; zero where a reading is not
        finite, so a faulty encoder cannot turn them into NaN."""
        c, stop = self.config.safe_stop, self.safe_state
        dq = np.asarray(joints.dq_legs, float)
        if stop.action == "damp":
            return _finite(-c.safe_damping * dq)
        s = min(1.0, (t - self.stand_t) / c.safe_stand_time)
        q_ref = self._q_latch + s * (self._q_stand - self._q_latch)
        return _finite(c.safe_stand_kp * (q_ref - np.asarray(joints.q_legs, float)) - c.safe_stand_kd * dq)

    def _apply_pushes(self, t: float) -> None:
        d, body = self.world.data, self.world.base_body
        force = np.zeros(3)
        for p in self.config.pushes:
            if p.start <= t < p.start + p.duration:
                force += np.asarray(p.force, float)
        d.xfrc_applied[body, :3] = force

    def _log(self, t: float, joints) -> None:
        gt, est, ctrl = self.world.ground_truth, self.ctrl.estimate, self.ctrl
        R = gt.base_rotation()
        self.log.add(
            t=t,
            command=ctrl.command,
            est_position=est.position, est_velocity=est.velocity, est_rpy=est.rpy,
            true_position=gt.base_position(), true_velocity=gt.base_linear_velocity(),
            true_velocity_body=R.T @ gt.base_linear_velocity(),
            true_omega_body=gt.base_angular_velocity(),
            true_rpy=_rpy(R),
            contact=ctrl.contact(t), grf=ctrl.grf.reshape(-1), tau=self._tau,
            q_legs=joints.q_legs, dq_legs=joints.dq_legs,
            safe_stop=self.safe_stop is not None,
        )

    def run(self, duration: float, on_servo_tick: Callable[[float], None] | None = None,
            done: Callable[[], bool] | None = None) -> None:
        """Advance ``duration`` s of simulated time (less if a Ctrl-C asks to stop).

        With a servo loop: at each of its ticks the servo runs, then ``on_servo_tick(t)`` (the
        caller's log), then the physics step; after that step ``done()`` may end the run early."""
        from quadtrack.interrupt import requested

        n = int(round(duration / self.dt))
        if self.servo is None:
            for _ in range(n):
                if requested():
                    break  # Ctrl-C: the caller writes what has been run (quadtrack.interrupt)
                self.step()
            return
        for k in range(n):
            tick = k % self.servo_every == 0
            if tick and requested():
                break
            if tick:
                servo_tick = partial(self._servo_tick, on_servo_tick)
                if not self.world.after_commands(servo_tick):
                    servo_tick()
            self.step()
            if tick and done is not None and done():
                break

    def _servo_tick(self, on_servo_tick: Callable[[float], None] | None) -> None:
        """The servo's tick at this step, then ``on_servo_tick(t)``; before the step's loops, or on a
        robot on the wall clock once a torque tick's commands are out (``Robot.after_commands``:
        that tick then uses the servo's output of the tick before)."""
        t = self.world.time()
        if self.servo.tick(t, self.servo_dt, self) and on_servo_tick is not None:
            on_servo_tick(t)


def _imu_finite(imu) -> bool:
    # a 6-axis IMU reports no orientation (quat None): the controller estimates it
    return all_finite(imu.gyro) and all_finite(imu.accel) and (imu.quat is None or all_finite(imu.quat))


def _joints_finite(j) -> bool:
    return all_finite(j.q_legs) and all_finite(j.dq_legs) and all_finite(j.q_arm) and all_finite(j.dq_arm)


def _finite(tau: Array) -> Array:
    """``tau`` with non-finite entries set to zero (the safe stop's torques from faulty readings)."""
    return np.where(np.isfinite(tau), tau, 0.0)


def _rpy(R: Array) -> Array:
    from quadtrack.geometry import matrix_to_euler_zyx

    return matrix_to_euler_zyx(R)[::-1]
