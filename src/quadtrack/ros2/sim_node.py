"""The simulator as a ROS 2 node (``quadtrack node sim``): the run's MuJoCo world publishing its
sensors and ``/clock`` and applying the commands it receives (``ros2.topics``).

On the simulator's clock (ROS 2's ``use_sim_time``), each physics step k is a lockstep with the
controller node: publish ``/joint_states`` and ``/imu`` of t_k (and, on a camera tick,
``/camera/image_raw``, or with ground-truth features the true points on ``/camera/features``, and
``/camera/camera_info``), then ``/clock`` = t_k; wait for the
command arrays of step k; apply them; advance the physics.  Only on the steps where they are due
(``sim.loop_clock.StepExchange``, which the controller node follows too): the sensors where one of
the controller's loops reads them, the commands on torque and servo ticks (the gripper's on servo
ticks); on the other steps the held commands act, as in process.  A machine slower than real time
runs the same loop, only slower.

With ``realtime`` the loop is paced by the wall clock, as a robot is: step k starts at
``t0 + k dt`` of the wall clock, never before (``t0``: when the first commands came, after the
controller's warm-up), and its commands are waited for only until their deadline, one torque
period after the step's start (the controller's own deadline, ``ros2.control_node``); then the
step runs with the newest commands the node holds (older queued ones are dropped) and counts as
late, and the commands that come later act from the next command step on.  So the simulator never
falls behind the wall clock by more than a torque period and its own compute, whatever the
controller does.

As the harness of ``quadtrack run --via``, the node also keeps the ground truth of each camera tick
(end effector, target, its velocity, visibility: never published) and joins it with the
controller's internals (``/quadtrack/behaviour``) into the run's ``RunLog``, so the metrics are
those of an in-process run.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field

import numpy as np

from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.experiments.recording.ros_messages import serializer, stamp_ns
from quadtrack.experiments.run.config import RunConfig
from quadtrack.ros2 import topics as T
from quadtrack.ros2.inbox import Inbox
from quadtrack.ros2.sensor_encoder import SensorEncoder
from quadtrack.ros2.transport import wait_matched
from quadtrack.sim.fall import fallen_now
from quadtrack.sim.loop_clock import Exchange, step_exchange, steps_per_tick
from quadtrack.sim.servo_loop import true_pixels
from quadtrack.vision.camera import PinholeCamera

#: how long the simulator waits for the controller's first commands (s): a controller starting on a
#: machine where its kernels are not compiled yet takes minutes
STARTUP_TIMEOUT_S = 900.0


@dataclass
class SimOutcome:
    """What the simulator node measured: the joined log, the controller's final report (``/quadtrack/loop``
    values), the latency of the commands and internals it received, wall time, whether the
    robot fell, the steps that took commands, and (``realtime``) those of them whose commands had
    not come by their deadline."""

    log: RunLog
    controller: dict = field(default_factory=dict)
    latency: dict = field(default_factory=dict)
    wall_s: float = 0.0
    steps: int = 0
    fell: bool = False
    command_steps: int = 0
    late_command_steps: int = 0


class SimNode:
    """The world of ``config`` behind ROS 2 topics (see the module docstring).

    Args:
        config: the run (world, target, robot, duration, rates).
        transport: this node's ``Transport``.
        realtime: pace the loop by the wall clock.  timeout_s: how long to wait for a command (s).
    """

    def __init__(self, config: RunConfig, transport, realtime: bool = False, timeout_s: float = 60.0):
        from quadtrack.experiments.recording.from_log import world_of
        from quadtrack.sim.target_motion import motion_from_dict

        self.config, self.realtime = config, realtime
        self.world = world = world_of(config)
        self.motion = motion_from_dict(config.target)
        self.camera = PinholeCamera(world.desc.camera)
        self.ser = serializer()
        m, names = world.model, world.names
        self.dof = len(world.arm_joints)
        self.joint_names = [*world.leg_joints, *world.arm_joints, *names.gripper_joints]
        grip_sensors = names.position_sensors[12 + self.dof:]
        self.finger_adr = np.array([int(m.sensor(s).adr[0]) for s in grip_sensors])
        self.effort_adr = np.array([int(m.joint(j).dofadr[0]) for j in self.joint_names])
        self.publishers = {t: transport.publisher(t, T.TYPES[t]) for t in T.SENSOR_TOPICS}
        inputs = (*T.COMMAND_TOPICS, T.BEHAVIOUR, T.LOOP)
        self.ser.warm_up(T.TYPES[t] for t in (*T.SENSOR_TOPICS, *inputs))
        self.inbox = Inbox(transport, {t: T.TYPES[t] for t in inputs}, timeout_s)
        self.exchange = step_exchange(config.rates, world.dt)
        self.deadline_steps = steps_per_tick(config.rates.torque_hz, world.dt)  # a torque period, in steps
        self.encoder = SensorEncoder(self.ser, self.joint_names)
        self.truth: dict[int, dict] = {}
        self.commands_taken = self.grippers_taken = self.late = 0

    def _encode(self, topic: str, message: dict) -> bytes:
        return self.ser.serialize(T.TYPES[topic], message)

    def publish_sensors(self, tick: bool) -> None:
        """The sensors of now, then ``/clock``; on a camera tick the image and camera info too."""
        w = self.world
        t = w.time()
        joints = w.read_joints()
        fingers = w.data.sensordata[self.finger_adr]
        efforts = w.data.qfrc_actuator[self.effort_adr]
        enc = self.encoder
        # encoded first, then sent back to back: the controller's step starts with the first to arrive
        out = [(T.JOINTS, enc.joint_state(joints, fingers, efforts)), (T.IMU, enc.imu(w.read_imu()))]
        if tick:
            cam, frame = w.desc.camera, None
            if self.config.features == "image":
                frame = w.read_camera()
                out.append((T.IMAGE, self._encode(T.IMAGE, T.image_msg(frame, t))))
            else:  # the points a detector would find: the true ones, none while the target is hidden
                pixels = None if self.motion.hidden_at(t) else true_pixels(w, self.camera)
                out.append((T.FEATURES, self._encode(T.FEATURES, T.features_msg(t, pixels))))
            out.append((T.CAMERA_INFO, self._encode(T.CAMERA_INFO, T.camera_info_msg(
                t if frame is None else frame.t, self.camera.K, cam.width, cam.height))))
        out.append((T.CLOCK, enc.clock(t)))
        for topic, cdr in out:
            self.publishers[topic].publish(cdr)
        if tick:  # the log's truth, which the controller does not wait for
            self._record_truth(t, joints)

    def _record_truth(self, t: float, joints) -> None:
        gt = self.world.ground_truth
        visible = not self.motion.hidden_at(t) and true_pixels(self.world, self.camera) is not None
        self.truth[T.ns(t)] = {"ee": gt.end_effector_position(), "target": gt.target_position(),
                               "target_velocity": gt.target_velocity(), "target_visible": float(visible),
                               "q_arm": np.array(joints.q_arm, float)}

    def apply_commands(self, now: Exchange, first: bool = False, until: float | None = None) -> None:
        """Apply the commands of this step (legs and arm; on a servo tick the gripper too), waiting
        for them (the first ones: ``STARTUP_TIMEOUT_S``, the controller loads its kernels first);
        with ``until`` (``time.perf_counter``, s) only until then, and the newest held if they
        have not come (none: the held commands act)."""
        ib, w = self.inbox, self.world
        self.commands_taken += 1
        self.grippers_taken += now.camera
        if until is None or first:
            legs = ib.take(T.LEG_CMD, STARTUP_TIMEOUT_S if first else None)
            arm = ib.take(T.ARM_CMD)
            grip = ib.take(T.GRIPPER_CMD) if now.camera else None
        else:
            legs = ib.take_newest(T.LEG_CMD, self.commands_taken, until)
            arm = ib.take_newest(T.ARM_CMD, self.commands_taken, until)
            grip = ib.take_newest(T.GRIPPER_CMD, self.grippers_taken, until) if now.camera else None
            self.late += ib.counts[T.LEG_CMD] < self.commands_taken
        if legs is not None:
            w.set_leg_torques(np.asarray(legs.data, float))
        if arm is not None:
            w.set_arm_torques(np.asarray(arm.data, float))
        if grip is not None and len(grip.data):
            w.set_gripper(float(grip.data[0]))

    def run(self) -> SimOutcome:
        """Simulate ``config.duration`` s in lockstep with the controller node; returns the outcome."""
        w = self.world
        # the controller's subscriptions first: a sensor sent before it listens would be lost
        wait_matched([self.publishers[t] for t in T.control_inputs(self.config.features)], STARTUP_TIMEOUT_S,
                     self.inbox.alive)
        n = int(round(self.config.duration / w.dt))
        fell = False
        gc.collect()
        gc.freeze()  # the world and the type stores live to the end: keep full collections short
        t0 = time.perf_counter()
        for k in range(n):
            now = self.exchange.next(w.time())
            if self.realtime and k > 0:
                delay = t0 + k * w.dt - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            if now.sensors:
                self.publish_sensors(now.camera)
            if now.commands:
                until = t0 + (k + self.deadline_steps) * w.dt if self.realtime else None
                self.apply_commands(now, first=k == 0, until=until)
            if k == 0:
                t0 = time.perf_counter()  # the wall clock's origin: the controller has warmed up
            w.step()
            fell = fell or fallen_now(w.ground_truth, self.config.robot.nominal_height, self.config.fall)
        last = self.exchange.next(w.time())
        if last.sensors:
            self.publish_sensors(last.camera)  # the controller's last step waits for these
        wall = time.perf_counter() - t0  # from the first commands on: the stepping, not the warm-up
        report = T.diagnostic_values(self.inbox.take(T.LOOP))
        ticks = int(report.get("servo_ticks", "0"))
        rows = self._wait_for_rows(ticks)
        return SimOutcome(self._join(rows), report, self.inbox.latency_stats(), wall, n, bool(fell),
                          self.commands_taken, self.late)

    def _wait_for_rows(self, ticks: int) -> list:
        rows = []
        deadline = time.monotonic() + 10.0
        while len(rows) < ticks and time.monotonic() < deadline:
            rows += self.inbox.drain(T.BEHAVIOUR)
            if len(rows) < ticks:
                time.sleep(0.01)
        return rows

    def _join(self, rows: list) -> RunLog:
        """The run's log: the controller's rows (stamped) with the truth of the same ticks."""
        rows = sorted(rows, key=lambda m: stamp_ns(m.header.stamp))
        log = RunLog(len(rows), self.dof)
        for k, msg in enumerate(rows):
            values = T.diagnostic_values(msg)
            reason = values.pop("reason", "")
            channels = {name: T.floats(values[name]) for name in RunLog.SERVO_CHANNELS}
            channels = {name: (v[0] if v.size == 1 and log.data[name].ndim == 1 else v) for name, v in channels.items()}
            truth = self.truth.get(stamp_ns(msg.header.stamp))
            if truth is not None:
                channels.update(truth)
            log.record_row(k, channels, reason)
        return log

    def close(self) -> None:
        self.world.close()
