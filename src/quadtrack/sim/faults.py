"""Fault injection into the closed loop: a wrapper around the simulated ``Robot`` and small hooks.

Faults enter where they would on hardware — at the robot's interface (sensor reads, torque writes,
the camera, a push on the body) — or, for faults *inside* a controller (it raises, its QP is
infeasible or late, its commands are out of range), through a hook that wraps one method of one
controller object.  The controllers themselves carry no fault code: what they do about a fault is
their normal behaviour (the runner's safe stop, the MPC's fallback, the servo's dropout bridge).

A fault is a typed :class:`FaultSpec` — part of the run's configuration, so a fault run's
``config.json`` repeats it exactly — active from ``start`` for ``duration`` s (``None``: to the end).

The wrapper also *watches* the simulator (:attr:`FaultyRobot.violations`): a torque command that is
not finite or lies outside the actuator's range when it reaches MuJoCo, a non-finite ``qpos`` /
``qvel`` after a step, or a MuJoCo warning that the state went bad (``mjWARN_BADQPOS``,
``BADQVEL``, ``BADQACC``, ``BADCTRL``: MuJoCo then resets the simulation).  None of these may ever
happen, faults or not.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadtrack.errors import ConfigError, QuadtrackError
from quadtrack.geometry import gravity_direction
from quadtrack.sim.robot_interface import Robot
from quadtrack.state import CameraFrame, ImuReading, JointReading

#: sensor streams of the ``sensor`` fault: IMU (ImuReading fields) and encoder groups (JointReading)
SENSOR_CHANNELS = {"gyro": "gyro", "accel": "accel", "attitude": "quat",
                   "q_legs": "q_legs", "dq_legs": "dq_legs", "q_arm": "q_arm", "dq_arm": "dq_arm"}
#: controllers whose one method the ``exception`` fault makes raise
EXCEPTION_CHANNELS = ("estimator", "mpc", "leg_torques", "arm", "servo")
#: actuator groups of the ``torque`` fault
TORQUE_CHANNELS = ("legs", "arm")
BAD_VALUES = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
#: the faults that change or replace the camera's frames (``FaultyWorld.read_camera``)
FRAME_FAULTS = ("frozen_frames", "corrupt_frames", "drop_frames", "marker_outliers", "marker_duplicates",
                "spurious_boxes")

#: kind -> what it does (``quadtrack faults --list``)
FAULT_KINDS: dict[str, str] = {
    "sensor": "entries of one sensor stream (channel) read as nan/inf (value); index -1: all entries",
    "features": "the camera's feature pixels are nan/inf (value)",
    "hide_target": "the detector finds nothing (target out of sight)",
    "frozen_frames": "the camera re-delivers its last frame (same exposure time)",
    "corrupt_frames": "the camera delivers frames of nan/inf (value) float pixels",
    "drop_frames": "camera frames are lost with probability magnitude",
    "marker_outliers": "ArUco markers with ids not on the target appear in the image (magnitude: how many)",
    "marker_duplicates": "copies of the target's own markers (ids 0, 1, ...) appear elsewhere in the image",
    "spurious_boxes": "blobs of the target's colour appear in the image (magnitude: how many)",
    "exception": "one controller (channel) raises at its first call in the window",
    "qp_infeasible": "the MPC's QP gets two contradictory constraints (a x >= 1 and -a x >= 1)",
    "qp_slow": "each MPC solve takes magnitude ms longer (wall time)",
    "command": "the servo's body and arm commands are multiplied by magnitude",
    "arm_command": "the servo's arm joint-rate command is replaced by rates (rad/s, one per joint)",
    "torque": "the torque commands of one actuator group (channel) are multiplied by magnitude",
    "push": "a wrench (force N, torque N m; world axes) on the base",
}

#: MuJoCo warnings that say the simulation state went bad (it resets itself after them)
_BAD_STATE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_BADCTRL")


class InjectedFault(QuadtrackError, RuntimeError):
    """The exception an ``exception`` fault raises inside a controller."""


@dataclass(frozen=True)
class FaultSpec:
    """One fault.

    Attributes:
        kind: one of :data:`FAULT_KINDS`.
        start: when it begins (s).  duration: how long it lasts (s); ``None``: to the end of the run.
        channel: which stream or controller (``sensor``: :data:`SENSOR_CHANNELS`; ``exception``:
            :data:`EXCEPTION_CHANNELS`; ``torque``: :data:`TORQUE_CHANNELS`).
        value: the bad value of ``sensor`` / ``features``: ``"nan"``, ``"inf"`` or ``"-inf"``.
        index: which entry of a sensor stream goes bad (-1: every entry).
        magnitude: the kind's size (probability, ms, factor or count; see :data:`FAULT_KINDS`).
        wrench: the ``push``: force (N) and torque (N m) on the base, world axes, (6,).
        rates: the ``arm_command``: joint rates (rad/s), (dof,).
    """

    kind: str
    start: float = 1.0
    duration: float | None = None
    channel: str = ""
    value: str = "nan"
    index: int = -1
    magnitude: float = 0.0
    wrench: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rates: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "wrench", tuple(float(v) for v in self.wrench))
        object.__setattr__(self, "rates", tuple(float(v) for v in self.rates))
        _check(self.kind in FAULT_KINDS, f"faults.kind: unknown {self.kind!r}; allowed: {', '.join(FAULT_KINDS)}")
        _check(_real(self.start) and self.start >= 0, f"faults.start must be a finite time >= 0 s, got {self.start!r}")
        _check(self.duration is None or (_real(self.duration) and self.duration > 0),
               f"faults.duration must be > 0 s or null (to the end), got {self.duration!r}")
        allowed = {"sensor": tuple(SENSOR_CHANNELS), "exception": EXCEPTION_CHANNELS,
                   "torque": TORQUE_CHANNELS}.get(self.kind)
        if allowed is not None:
            _check(self.channel in allowed,
                   f"faults.channel of a {self.kind} fault: unknown {self.channel!r}; allowed: {', '.join(allowed)}")
        _check(self.value in BAD_VALUES, f"faults.value: unknown {self.value!r}; allowed: {', '.join(BAD_VALUES)}")
        _check(isinstance(self.index, int) and self.index >= -1, f"faults.index must be an integer >= -1, "
                                                                 f"got {self.index!r}")
        _check(_real(self.magnitude), f"faults.magnitude must be a finite number, got {self.magnitude!r}")
        if self.kind == "drop_frames":
            _check(0 < self.magnitude <= 1, f"faults.magnitude of drop_frames is a probability in (0, 1], "
                                            f"got {self.magnitude}")
        if self.kind in ("qp_slow", "command", "torque", "marker_outliers", "marker_duplicates", "spurious_boxes"):
            _check(self.magnitude > 0, f"faults.magnitude of {self.kind} must be > 0, got {self.magnitude}")
        _check(len(self.wrench) == 6 and all(math.isfinite(v) for v in self.wrench),
               f"faults.wrench must be 6 finite numbers (force N, torque N m), got {self.wrench!r}")
        _check(all(math.isfinite(v) for v in self.rates) and (self.kind != "arm_command" or self.rates),
               f"faults.rates must be finite joint rates (rad/s), one per arm joint, got {self.rates!r}")

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` (s)."""
        return t >= self.start and (self.duration is None or t < self.start + self.duration)


def _real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


class FaultInjector:
    """Applies ``specs`` to one run: ``wrap`` the world, ``attach`` to the controllers, and pass the
    feature pixels through ``features``.

    Args:
        specs: the faults.
        seed: seed of the random choices (dropped frames, where outliers appear).
    """

    def __init__(self, specs: tuple[FaultSpec, ...], seed: int = 0) -> None:
        self.specs = tuple(specs)
        self._rng = np.random.default_rng([int(seed), 0xFA17])
        self.robot: FaultyRobot | None = None
        self.injected: list[str] = []  # what was injected: each fault once, when it first acted
        self._noted: set[int] = set()

    def _of(self, *kinds: str) -> list[FaultSpec]:
        return [f for f in self.specs if f.kind in kinds]

    def _note(self, t: float, spec: FaultSpec) -> None:
        if id(spec) not in self._noted:
            self._noted.add(id(spec))
            self.injected.append(f"{spec.kind}{'/' + spec.channel if spec.channel else ''} from t={t:.3f} s")

    def report(self) -> dict:
        """What was injected, what reached the simulator (``violations``: must stay empty) and the
        base's true height and tilt (m, rad): at the end and the lowest / largest seen after a step."""
        r = self.robot
        q = r.data.qpos
        return {"injected": list(self.injected), "violations": list(r.violations),
                "final_base_height_m": float(q[2]), "final_tilt_rad": _tilt(q[3:7]),
                "min_base_height_m": r.min_height, "max_tilt_rad": r.max_tilt}

    def now(self) -> float:
        return self.robot.time() if self.robot is not None else 0.0

    def wrap(self, world) -> FaultyRobot:
        """The world behind the fault wrapper (it also watches for NaN reaching the simulator)."""
        self.robot = FaultyRobot(world, self)
        return self.robot

    def attach(self, loco, servo, arm) -> None:
        """Install the hooks on the controller objects of a run (the locomotion controller, the
        visual servo, the arm's computed-torque law)."""
        targets = {"estimator": (loco, "update_estimator"), "mpc": (loco, "update_mpc"),
                   "leg_torques": (loco, "leg_torques"), "arm": (arm, "torques"), "servo": (servo, "step")}
        for spec in self._of("exception"):
            obj, name = targets[spec.channel]
            setattr(obj, name, self._raising(spec, getattr(obj, name)))
        qp = self._of("qp_infeasible", "qp_slow")
        if qp:
            loco.mpc.solver = _FaultySolver(loco.mpc.solver, qp, self)
        commands = self._of("command", "arm_command")
        if commands:
            servo.step = self._scaled_commands(commands, servo.step)

    def _raising(self, spec: FaultSpec, method):
        fired = []

        def hooked(*args, **kwargs):
            t = self.now()
            if spec.active(t) and not fired:
                fired.append(t)
                self._note(t, spec)
                raise InjectedFault(f"injected fault in {spec.channel} at t={t:.3f} s")
            return method(*args, **kwargs)

        return hooked

    def _scaled_commands(self, specs: list[FaultSpec], step):
        def hooked(*args, **kwargs):
            out = step(*args, **kwargs)
            t = self.now()
            for spec in specs:
                if not spec.active(t):
                    continue
                if spec.kind == "arm_command":
                    self._note(t, spec)
                    cmd = dataclasses.replace(out.command, q_arm_dot=np.array(spec.rates))
                elif not out.lost:
                    self._note(t, spec)
                    k = spec.magnitude
                    cmd = dataclasses.replace(out.command, v_B=k * out.command.v_B, q_arm_dot=k * out.command.q_arm_dot)
                else:
                    continue
                out = dataclasses.replace(out, command=cmd)
            return out

        return hooked

    def features(self, t: float, pixels: np.ndarray | None) -> np.ndarray | None:
        """The feature pixels the servo receives at ``t`` (the camera's feature stream)."""
        for spec in self._of("features", "hide_target"):
            if spec.active(t):
                self._note(t, spec)
                if spec.kind == "hide_target":
                    return None
                if pixels is not None:
                    pixels = np.full_like(np.asarray(pixels, float), BAD_VALUES[spec.value])
        return pixels


class _FaultySolver:
    """A QP backend behind the ``qp_infeasible`` / ``qp_slow`` faults (same ``solve`` interface)."""

    def __init__(self, inner, specs: list[FaultSpec], injector: FaultInjector) -> None:
        self.inner, self.specs, self.injector = inner, specs, injector
        self.name = f"faulty-{inner.name}"

    def solve(self, problem, warm_start=None):
        t = self.injector.now()
        t0 = time.perf_counter()
        delay_s = 0.0
        for spec in self.specs:
            if not spec.active(t):
                continue
            self.injector._note(t, spec)
            if spec.kind == "qp_infeasible":
                problem = infeasible_copy(problem)
            else:
                delay_s += spec.magnitude * 1e-3
        solution = self.inner.solve(problem, warm_start)
        if delay_s:
            time.sleep(delay_s)
            solution = dataclasses.replace(solution, solve_time_s=time.perf_counter() - t0)
        return solution


def infeasible_copy(problem):
    """``problem`` with two rows added that no ``x`` satisfies, ``x_0 >= 1`` and ``-x_0 >= 1`` (no
    bound is crossed: the backend itself has to find that the QP is infeasible)."""
    a = np.zeros((2, problem.n))
    a[0, 0], a[1, 0] = 1.0, -1.0
    return dataclasses.replace(problem, A=np.vstack([problem.A, a]), lbA=np.concatenate([problem.lbA, [1.0, 1.0]]),
                               ubA=np.concatenate([problem.ubA, [np.inf, np.inf]]))


class FaultyRobot(Robot):
    """``world`` (a ``MujocoWorld``) with the injector's faults on its interface; every other
    attribute is the world's own.  Records what reached the simulator in :attr:`violations`."""

    def __init__(self, world, injector: FaultInjector) -> None:
        self.__dict__["_world"] = world
        self.__dict__["_inj"] = injector
        self.__dict__["violations"] = []
        self.__dict__["_last_frame"] = None
        self.__dict__["_outliers"] = {}
        self.__dict__["min_height"] = float("inf")
        self.__dict__["max_tilt"] = 0.0
        mj = world.mujoco
        self.__dict__["_warnings"] = [int(getattr(mj.mjtWarning, w)) for w in _BAD_STATE_WARNINGS]
        m = world.model
        limited = np.asarray(m.actuator_ctrllimited, bool)
        self.__dict__["_ctrl_lo"] = np.where(limited, m.actuator_ctrlrange[:, 0], -np.inf) - 1e-9
        self.__dict__["_ctrl_hi"] = np.where(limited, m.actuator_ctrlrange[:, 1], np.inf) + 1e-9

    def __getattr__(self, name: str):
        return getattr(self._world, name)

    def __setattr__(self, name: str, value) -> None:
        # the world's own settable state (noise_state, ...) stays the world's
        setattr(self._world, name, value)

    def _violation(self, what: str) -> None:
        if len(self.violations) < 20:
            self.violations.append(f"t={self._world.time():.3f} s: {what}")

    # ------------------------------------------------------------------ Robot interface
    def time(self) -> float:
        return self._world.time()

    def read_imu(self) -> ImuReading:
        imu = self._world.read_imu()
        return self._corrupt(imu, ("gyro", "accel", "attitude"))

    def read_joints(self) -> JointReading:
        joints = self._world.read_joints()
        return self._corrupt(joints, ("q_legs", "dq_legs", "q_arm", "dq_arm"))

    def _corrupt(self, reading, channels: tuple[str, ...]):
        t = reading.t
        for spec in self._inj._of("sensor"):
            field = SENSOR_CHANNELS.get(spec.channel)
            # (a stream this IMU may not have: no orientation from a 6-axis IMU)
            if spec.channel in channels and spec.active(t) and getattr(reading, field) is not None:
                self._inj._note(t, spec)
                x = np.array(getattr(reading, field), dtype=float)
                if spec.index < 0:
                    x[:] = BAD_VALUES[spec.value]
                else:
                    x[spec.index % x.size] = BAD_VALUES[spec.value]
                reading = reading._replace(**{field: x})
        return reading

    def detect_frames_with(self, detector) -> bool:
        """The world's camera worker detects only where no frame fault is injected: a replaced frame
        is detected by the servo on the loop's thread, and a detector never runs on two threads."""
        if self._inj._of(*FRAME_FAULTS):
            return False
        return self._world.detect_frames_with(detector)

    def read_camera(self) -> CameraFrame | None:
        t = self._world.time()
        frame = self._world.read_camera()
        for spec in self._inj._of(*FRAME_FAULTS):
            if not spec.active(t):
                continue
            self._inj._note(t, spec)
            if spec.kind == "frozen_frames" and self._last_frame is not None:
                return self._last_frame
            if spec.kind == "drop_frames" and self._inj._rng.random() < spec.magnitude:
                frame = None
            elif spec.kind == "corrupt_frames" and frame is not None:
                frame = CameraFrame(frame.t, np.full(frame.image.shape, BAD_VALUES[spec.value], np.float32))
            elif frame is not None and spec.kind in ("marker_outliers", "marker_duplicates", "spurious_boxes"):
                frame = CameraFrame(frame.t, self._draw_outliers(spec, frame.image))
        if frame is not None:
            self.__dict__["_last_frame"] = frame
        return frame

    def _draw_outliers(self, spec: FaultSpec, image: np.ndarray) -> np.ndarray:
        """``image`` with ``magnitude`` outliers pasted near its border, away from the target at the
        image centre: ArUco markers whose ids are not on the target (10, 11, ...) or are (0, 1, ...),
        or small red blobs."""
        import cv2

        from quadtrack.sim.target_scene import ARUCO_DICTIONARY

        image = image.copy()
        h, w = image.shape[:2]
        n = int(spec.magnitude)
        key = (spec.kind, n)
        if key not in self._outliers:  # where they appear: drawn once per fault
            side = 24 if spec.kind == "spurious_boxes" else 64  # a marker of 6 x 8 px cells, 8 px margin
            slots = [(8, 8), (8, w - side - 8), (h - side - 8, 8), (h - side - 8, w - side - 8),
                     (8, w // 2 - side // 2 - 200), (h - side - 8, w // 2 + 200)]
            chosen = self._inj._rng.permutation(len(slots))[:n]
            patches = []
            for i, s in enumerate(chosen):
                if spec.kind != "spurious_boxes":
                    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))
                    marker_id = (10 + i) if spec.kind == "marker_outliers" else i % 4
                    marker = cv2.aruco.generateImageMarker(dictionary, marker_id, side - 16, borderBits=1)
                    patch = np.full((side, side, 3), 255, np.uint8)
                    patch[8:-8, 8:-8] = marker[:, :, None]
                else:
                    patch = np.empty((side, side, 3), np.uint8)
                    patch[:] = (210, 25, 25)
                patches.append((slots[s], patch))
            self._outliers[key] = patches
        for (r, c), patch in self._outliers[key]:
            image[r:r + patch.shape[0], c:c + patch.shape[1]] = patch
        return image

    def set_leg_torques(self, tau: np.ndarray) -> None:
        self._world.set_leg_torques(self._scaled("legs", tau))

    def set_arm_torques(self, tau: np.ndarray) -> None:
        self._world.set_arm_torques(self._scaled("arm", tau))

    def set_gripper(self, opening: float) -> None:
        self._world.set_gripper(opening)

    def _scaled(self, group: str, tau: np.ndarray) -> np.ndarray:
        t = self._world.time()
        for spec in self._inj._of("torque"):
            if spec.channel == group and spec.active(t):
                self._inj._note(t, spec)
                tau = spec.magnitude * np.asarray(tau, float)
        return tau

    def _watch_ctrl(self) -> None:
        """Every actuator command MuJoCo is about to apply: finite and within its range."""
        ctrl = self._world.data.ctrl
        if not np.isfinite(ctrl).all():
            bad = np.flatnonzero(~np.isfinite(ctrl))
            self._violation(f"non-finite actuator command reached the simulator (actuators {bad.tolist()})")
        elif np.any(ctrl < self._ctrl_lo) or np.any(ctrl > self._ctrl_hi):
            bad = np.flatnonzero((ctrl < self._ctrl_lo) | (ctrl > self._ctrl_hi))
            self._violation(f"actuator command outside its range reached the simulator (actuators {bad.tolist()})")

    # ------------------------------------------------------------------ simulation
    def step(self, n: int = 1) -> None:
        w = self._world
        d = w.data
        for _ in range(n):
            t = w.time()
            wrench = np.zeros(6)
            for spec in self._inj._of("push"):
                if spec.active(t):
                    self._inj._note(t, spec)
                    wrench += spec.wrench
            pushing = bool(self._inj._of("push"))
            if pushing:
                d.xfrc_applied[w.base_body] = wrench
            self._watch_ctrl()
            w.step()
            if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
                self._violation("non-finite qpos/qvel in the simulator")
            self.__dict__["min_height"] = min(self.min_height, float(d.qpos[2]))
            self.__dict__["max_tilt"] = max(self.max_tilt, _tilt(d.qpos[3:7]))
            for i, name in zip(self._warnings, _BAD_STATE_WARNINGS, strict=True):
                if d.warning[i].number > 0:
                    self._violation(f"MuJoCo warning {name} ({d.warning[i].number}x)")
                    d.warning[i].number = 0


def _tilt(quat: np.ndarray) -> float:
    """Angle (rad) between the body's z axis and the world's, from the base quaternion (w, x, y, z)."""
    q = np.asarray(quat, dtype=float)
    n = math.sqrt(float(q @ q))
    cos_tilt = float(gravity_direction(q / n)[2]) if n > 0 else float("nan")
    return float(math.acos(min(1.0, max(-1.0, cos_tilt))))
