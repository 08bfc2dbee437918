"""The controller as a ROS 2 node (``quadtrack node control``): the project's controller stack,
built in its one place (``experiments.run.dynamic_run.build_stack``) and driven by the one multi-rate
runner (``sim.runner.MultiRateRunner``), against a robot reached over ROS 2 (``RemoteRobot``).

It subscribes to ``/joint_states``, ``/imu``, ``/camera/image_raw`` (with ground-truth features:
the points of ``/camera/features``, the simulator's projection of the true ones) and ``/clock``; publishes the
leg and arm command arrays on each torque and servo tick, the gripper's on servo ticks
(``sim.loop_clock.StepExchange``), and at each camera tick its internals (target estimate,
body command, base estimate, behaviour, ``ros2.topics``).  At the end it publishes
``/quadtrack/loop``: servo ticks, MPC update times, the compute time of each command step, the
deadline misses of the torque loop (a torque tick whose commands left later than one torque
period after its sensors arrived: from the arrival of its ``/joint_states``, so that the time
its sensors waited while the node was busy counts) and the latency of each topic it received.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import time
from collections import deque

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.experiments.recording.controller_topics import internal_messages
from quadtrack.experiments.recording.ros_messages import serializer
from quadtrack.experiments.run.config import RunConfig
from quadtrack.locomotion.mpc import STATUS_OK
from quadtrack.ros2 import topics as T
from quadtrack.ros2.remote_robot import RemoteRobot
from quadtrack.ros2.transport import wait_matched
from quadtrack.sim.loop_clock import step_exchange
from quadtrack.sim.runner import steps_per_tick
from quadtrack.state import BaseState


def check_node_config(config: RunConfig) -> None:
    """What a run over ROS 2 cannot do yet, as a ``ConfigError`` naming the field."""
    if config.world != "dynamic":
        raise ConfigError(f"world {config.world!r}: the ROS 2 nodes run the dynamic world only")
    if config.faults:
        raise ConfigError("faults: fault injection is not available over ROS 2 (run it in process)")
    if config.grasp:
        raise ConfigError("grasp: the grasp is judged from the simulator's truth in process; not over ROS 2 yet")


class _TimedRobot(RemoteRobot):
    """A ``RemoteRobot`` that times each command step: from its sensors' arrival to its commands."""

    def __init__(self, *args, torque_period: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.torque_period = torque_period
        self.compute_s: list[float] = []  # per command step (s)
        self.torque_ticks = 0
        self.misses = 0
        self.servo_tick_misses = 0  # of ``misses``: on a step that also ran the servo (30 Hz)
        self.dropped_torque_ticks = 0  # of ``misses``: stale torque ticks, dropped (realtime)
        self.servo_after_commands = 0  # servo ticks run after their torque tick's commands (realtime)
        self.received_at = time.perf_counter()
        #: publications that are not what the robot waits for (the internals): one runs per step,
        #: once the step's commands and deferred work are done
        self.backlog: deque = deque()

    def _receive(self, first_timeout_s: float | None = None) -> None:
        super()._receive(first_timeout_s)
        self.received_at = self.inbox.last_arrival.get(T.JOINTS, time.perf_counter())

    def after_commands(self, fn) -> bool:
        deferred = super().after_commands(fn)
        self.servo_after_commands += deferred
        return deferred

    def step(self) -> None:
        self.send_commands()
        if self.now.torque and self.stale:  # its sensors were dropped: no commands of its own
            self.torque_ticks += 1
            self.misses += 1
            self.dropped_torque_ticks += 1
        elif self.now.commands:
            busy = time.perf_counter() - self.received_at
            self.compute_s.append(busy)
            if self.now.torque:
                self.torque_ticks += 1
                if busy > self.torque_period:
                    self.misses += 1
                    self.servo_tick_misses += self.now.camera
        self.run_deferred()
        if self.backlog:
            self.backlog.popleft()()
        self.advance()


def run_control(config: RunConfig, transport, timeout_s: float = 60.0, harness: bool = False, inbox=None,
                realtime: bool = False) -> dict:
    """Run the controller of ``config`` against the robot node on ``transport``; returns its report.

    It starts once a subscriber of each command topic is there (the robot's driver), and with
    ``harness`` also of ``/quadtrack/behaviour`` and ``/quadtrack/loop`` (the simulator node of
    ``quadtrack run --via``, which builds the run's log from them).  ``inbox``: where the sensors
    come from (default: ``transport``'s subscriptions; a replay's bag, ``ros2.replay``).
    ``realtime``: the robot runs on the wall clock (``RemoteRobot``: stale sensors are dropped when
    the controller is behind, and a torque tick's servo work waits until its commands are out)."""
    from quadtrack.experiments.run.dynamic_run import build_stack, warm_up_controllers
    from quadtrack.locomotion.blas_threads import limit_blas_threads
    from quadtrack.robot.catalog import resolve_robot

    check_node_config(config)
    limit_blas_threads(1)
    robot, model = config.robot, resolve_robot(config.robot_model)
    sim_cfg = config.sim
    if config.detector == "bbox" and sim_cfg.target_kind == "markers":
        sim_cfg = dataclasses.replace(sim_cfg, target_kind="object")
    dt = config.sim.timestep
    torque_every = steps_per_tick(config.rates.torque_hz, dt)
    remote = _TimedRobot(transport, robot, dt, steps_per_tick(config.rates.servo_hz, dt), timeout_s=timeout_s,
                         torque_period=torque_every * dt, inbox=inbox, features=config.features,
                         exchange=step_exchange(config.rates, dt), realtime=realtime)
    stack = build_stack(config, robot, remote, sim_cfg, model)
    est_clock, _, tau_clock = stack.runner.clocks
    if (est_clock.period, tau_clock.period) != (remote.exchange.estimator.period, remote.exchange.torque.period):
        raise ConfigError("the controller's estimator and torque rates differ from the run's rates block, "
                          "which the simulator node follows")
    if config.features == "ground-truth":
        # the truth is the simulator's: here the points arrive on /camera/features (ros2.topics)
        stack.servo_loop.features = "points"
    loop, runner = stack.servo_loop, stack.runner
    ser = serializer()
    pubs = {t: transport.publisher(t, T.TYPES[t]) for t in (*T.INTERNAL_TOPICS, T.LOOP)}
    ser.warm_up(T.TYPES[t] for t in (*pubs, *T.COMMAND_TOPICS, *T.control_inputs(config.features)))
    n_steps = int(round(config.duration / dt))
    log = RunLog(n_steps // runner.servo_every + 2, robot.arm.dof)
    nan3 = np.full(3, np.nan)
    ticks = 0

    def publish(topic: str, message: dict) -> None:
        pubs[topic].publish(ser.serialize(T.TYPES[topic], message))

    def publish_internals(row: dict, reason: str, grf, mpc_ms: float, pose: tuple, t: float) -> None:
        position, R_I_B, velocity, omega_body = pose
        internals = internal_messages(row, reason, grf, mpc_ms)
        internals[T.BASE_ESTIMATE] = {"header": {"stamp": T.time_msg(T.ns(t)), "frame_id": T.WORLD_FRAME},
                                      "child_frame_id": T.BASE_FRAME,
                                      "pose": {"pose": {"position": T.vec(position),
                                                        "orientation": T.xyzw_dict(_xyzw(R_I_B))}},
                                      "twist": {"twist": {"linear": T.vec(velocity), "angular": T.vec(omega_body)}}}
        # one message a step (``_TimedRobot.backlog``): serializing all six at once (about 1 ms)
        # would hold up the next steps' deadlines
        remote.backlog.extend(functools.partial(publish, topic, message) for topic, message in internals.items())

    def record_and_publish(k: int, t: float, out, base: BaseState, q_arm, pose: tuple, grf, mpc_ms: float) -> None:
        log.record(k, t=t, out=out, base=base, q_arm=q_arm, ee=None, target=nan3, target_velocity=nan3,
                   p_B=pose[0], state=out.state)
        row = {name: log.data[name][k] for name in RunLog.SERVO_CHANNELS}
        publish_internals(row, out.reason or "", grf, mpc_ms, pose, t)

    def on_servo_tick(t: float) -> None:
        nonlocal ticks
        out, base, est = loop.out, loop.base, stack.loco.estimate
        mpc_ms = runner.mpc_ms[-1] if runner.mpc_ms else np.nan
        pose = (est.position.copy(), est.R_I_B.copy(), est.velocity.copy(), est.omega_body.copy())
        base = BaseState(base.R_I_B.copy(), base.omega_B.copy(), base.v_B.copy())
        # logged, built, serialized and sent once this step's commands are out, one piece a step
        # (``_TimedRobot.backlog``): the torque loop does not wait on them (what this step's loops
        # change is copied now)
        remote.backlog.append(functools.partial(record_and_publish, ticks, t, out, base, np.array(loop.joints.q_arm),
                                                 pose, stack.loco.grf.copy(), mpc_ms))
        ticks += 1

    needed = [*remote.publishers.values(), *([pubs[T.BEHAVIOUR], pubs[T.LOOP]] if harness else [])]
    wait_matched(needed, 900.0)
    remote.start()
    # load (or compile) the kernels on throwaway copies with the first readings, as in process,
    # while the simulator waits for the first commands
    first_points = remote.features.pixels if remote.features is not None else None
    warm_up_controllers(config, robot, remote.imu, remote.joints, first_points)
    # what was built so far lives to the end: out of the collector's way, so that a full collection
    # in the loop does not walk it (a pause of milliseconds with the kernels and type stores loaded)
    gc.collect()
    gc.freeze()
    wall0 = time.perf_counter()
    runner.run(config.duration, on_servo_tick)
    wall = time.perf_counter() - wall0
    while remote.backlog:
        remote.backlog.popleft()()
    compute = np.asarray(remote.compute_s) * 1e3
    ms = np.asarray(runner.mpc_ms) if runner.mpc_ms else np.array([np.nan])
    n_torque = remote.torque_ticks
    report = {"servo_ticks": ticks, "steps": remote.k, "wall_s": wall,
              "torque_ticks": n_torque, "deadline_misses": remote.misses,
              "deadline_misses_on_servo_ticks": remote.servo_tick_misses,
              "realtime": realtime, "dropped_sensor_steps": remote.dropped_steps,
              "dropped_torque_ticks": remote.dropped_torque_ticks,
              "servo_ticks_after_commands": remote.servo_after_commands,
              "deadline_miss_fraction": remote.misses / max(1, n_torque),
              "step_compute_ms_p50": float(np.percentile(compute, 50)) if compute.size else float("nan"),
              "step_compute_ms_p99": float(np.percentile(compute, 99)) if compute.size else float("nan"),
              "mpc_solve_ms_median": float(np.median(ms)), "mpc_solve_ms_p99": float(np.percentile(ms, 99)),
              "mpc_failures": sum(s != STATUS_OK for s in runner.mpc_status),
              "safe_stop": "" if runner.safe_stop is None else runner.safe_stop}
    for topic, stats in remote.inbox.latency_stats().items():
        report[f"latency {topic}"] = f"{stats['p50_ms']:.4f} {stats['p99_ms']:.4f} {stats['messages']}"
    publish(T.LOOP, T.diagnostic_msg(time.time(), "loop", "done", report))
    time.sleep(0.2)  # let the last messages leave before the transport closes
    return report


def _xyzw(R: np.ndarray) -> np.ndarray:
    from quadtrack.experiments.recording.scene import matrix_to_xyzw

    return matrix_to_xyzw(R)
