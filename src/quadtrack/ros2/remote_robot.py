"""The robot as the controller node sees it over ROS 2: the ``Robot`` interface on topics.

``RemoteRobot`` is what ``experiments.run.dynamic_run.build_stack`` wires the controller stack to in
place of the in-process ``MujocoWorld``: readings come from ``/joint_states``, ``/imu`` and
``/camera/image_raw``, torques and the gripper go out as the three command arrays of
``ros2.topics``, and :meth:`step` is the lockstep of ``use_sim_time``: it publishes the commands of
this physics step and waits for the simulator's sensors of the next one (``/clock`` last).  Both
happen only on the steps where they are due (``sim.loop_clock.StepExchange``, which the simulator
node follows too): sensors where the estimator, the torque loop or the servo runs, commands on
torque and servo ticks, the gripper on servo ticks.

Time: the simulator's clock is MuJoCo's, ``t_{k+1} = t_k + dt`` in float64; this class advances
its own time the same way and checks it against each ``/clock`` stamp (to the ns), so the
controller computes with bit-for-bit the times it would have in process.

On the wall clock (``realtime``, a simulator node paced as a robot is) a controller that is behind
does what a robot's driver does: it takes the newest sensors and drops the stale ones.  A sensor
step is *stale* when the sensors of a later torque tick are already queued: its own torque
deadline (one torque period after it) has then passed, so its loops would only delay the tick
that can still be met.  The runner skips a stale step's loops (``Robot.stale``), its sensors are
dropped undecoded, and on a command step the held commands are sent, so that the simulator,
which matches commands to its command steps in order, stays in step.  A servo tick is never
stale: the servo integrates at its fixed period.  The estimator's next update integrates the
whole interval: its time step is the difference of the IMU stamps, which stay the simulator's.
Also on the wall clock, a torque tick's servo work runs once its commands are out
(``after_commands``): the torque loop uses the servo's output of the tick before.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.controller_topics import CommandEncoder
from quadtrack.experiments.recording.ros_messages import serializer, stamp_ns
from quadtrack.ros2 import topics as T
from quadtrack.ros2.inbox import Inbox
from quadtrack.ros2.sensor_decoder import SensorDecoder
from quadtrack.sim.loop_clock import StepExchange
from quadtrack.sim.robot_interface import Robot
from quadtrack.state import CameraFrame, FeatureFrame, ImuReading, JointReading

#: physics steps whose float time is kept for the images' exposure stamps (10 s at 1 kHz)
MAX_EXPOSURES = 10000


class RemoteRobot(Robot):
    """Sensors and actuators of a robot (or simulator) node.

    Args:
        transport: the controller node's ``Transport``.
        desc: the robot's description (the controller's own model of it).
        dt: the simulator's physics step (s).  servo_every: physics steps per camera tick.
        timeout_s: how long a step waits for the simulator (s).
        inbox: where the sensors come from (default: an ``Inbox`` on ``transport``; a replay's
            ``ros2.replay.BagInbox``).
        features: ``"image"`` (``/camera/image_raw``, :meth:`read_camera`) or ``"ground-truth"``
            (the points of ``/camera/features``, :meth:`read_features`).
        exchange: the steps sensors and commands cross on (the run's ``sim.loop_clock.step_exchange``);
            default every step.
        realtime: the robot runs on the wall clock: drop stale sensors, and run a torque tick's
            servo work after its commands (module docstring).  Off (the simulator's clock):
            every step's sensors are waited for and used, in order.
    """

    def __init__(self, transport, desc, dt: float, servo_every: int, timeout_s: float = 30.0, inbox=None,
                 features: str = "image", exchange: StepExchange | None = None, realtime: bool = False):
        self.desc, self._dt, self.servo_every = desc, float(dt), int(servo_every)
        self.exchange = exchange or StepExchange(1.0 / dt, 1.0 / dt, servo_every)
        self.realtime = bool(realtime)
        self.now = None  # this step's ``Exchange``
        self._ahead: deque = deque()  # (time, exchange) of the next steps, computed ahead (``_peek``)
        self._stale = False
        self.dropped_steps = 0  # sensor steps dropped as stale
        self.deferred: list = []  # what runs once this step's commands are out
        self.dof = desc.arm.dof
        inputs = T.control_inputs(features)
        self.camera_topic = inputs[-1]
        self.inbox = inbox if inbox is not None else Inbox(transport, {t: T.TYPES[t] for t in inputs}, timeout_s)
        self.publishers = {t: transport.publisher(t, T.TYPES[t]) for t in T.COMMAND_TOPICS}
        self.ser = serializer()
        self.commands = CommandEncoder(self.ser)
        self.decoder = SensorDecoder(self.ser, self.dof)
        self.k = 0
        self.t = 0.0
        self.tau_legs, self.tau_arm = np.zeros(12), np.zeros(self.dof)
        self.gripper: float | None = None  # None: no new gripper command
        self.imu: ImuReading | None = None
        self.joints: JointReading | None = None
        self.frame: CameraFrame | None = None
        self.features: FeatureFrame | None = None
        self.exposures: dict[int, float] = {}  # stamp (ns) -> the simulator's float time of that step

    @property
    def dt(self) -> float:
        return self._dt

    def start(self, timeout_s: float = 900.0) -> None:
        """Wait for the simulator's first sensors (t = 0), up to ``timeout_s`` (a simulator starting
        on a loaded machine builds its world first)."""
        self.now = self.exchange.next(self.t)
        self._receive(timeout_s)

    def _receive(self, first_timeout_s: float | None = None) -> None:
        ib, dec = self.inbox, self.decoder
        j, j_ns = dec.joints(ib.take_cdr(T.JOINTS, first_timeout_s))
        i, i_ns = dec.imu(ib.take_cdr(T.IMU))
        image = ib.take(self.camera_topic) if self.now.camera else None
        clock_ns = dec.clock(ib.take_cdr(T.CLOCK))
        t_ns = T.ns(self.t)
        self.exposures[t_ns] = self.t
        for topic, stamp in ((T.CLOCK, clock_ns), (T.JOINTS, j_ns), (T.IMU, i_ns)):
            if stamp != t_ns:
                raise ConfigError(f"{topic} stamped {stamp} ns at step {self.k}, expected {t_ns} ns: "
                                  "the simulator's physics step differs from this controller's dt")
        self.joints = j._replace(t=self.t)
        self.imu = i._replace(t=self.t)
        self.frame = None
        if image is not None and self.camera_topic == T.FEATURES:
            exposed = stamp_ns(image.header.stamp)
            self.features = FeatureFrame(self.exposures.get(exposed, exposed * 1e-9), T.feature_frame(image).pixels)
        elif image is not None:
            frame = T.camera_frame(image)
            if frame is not None:
                exposed = stamp_ns(image.header.stamp)
                self.frame = CameraFrame(self.exposures.get(exposed, exposed * 1e-9), frame.image)
        # exposures older than a few seconds are no longer delivered: drop the oldest, one per step
        # (a dict keeps insertion order, i.e. time order), so that no step pays for a pruning
        if len(self.exposures) > MAX_EXPOSURES:
            del self.exposures[next(iter(self.exposures))]

    # ------------------------------------------------------------------ Robot interface
    def time(self) -> float:
        return self.t

    def read_imu(self) -> ImuReading:
        return self.imu

    def read_joints(self) -> JointReading:
        return self.joints

    def read_camera(self) -> CameraFrame | None:
        return self.frame

    @property
    def stale(self) -> bool:
        return self._stale

    def after_commands(self, fn) -> bool:
        """On the wall clock, run ``fn()`` once a torque tick's commands are out (True); else False."""
        if not (self.realtime and self.now.torque):
            return False
        self.deferred.append(fn)
        return True

    def read_features(self) -> FeatureFrame | None:
        """The newest feature points received (``/camera/features``), or None before the first."""
        return self.features

    def set_leg_torques(self, tau: np.ndarray) -> None:
        self.tau_legs = np.array(tau, float)

    def set_arm_torques(self, tau: np.ndarray) -> None:
        self.tau_arm = np.array(tau, float)

    def set_gripper(self, opening: float) -> None:
        self.gripper = float(opening)

    def step(self) -> None:
        """Publish this step's commands (held torques are sent again), then wait for the next step's
        sensors (on the steps they cross, ``exchange``)."""
        self.send_commands()
        self.run_deferred()
        self.advance()

    def run_deferred(self) -> None:
        """What waited for this step's commands (``after_commands``), in order; what it defers
        in turn runs too."""
        while self.deferred:
            self.deferred.pop(0)()

    def send_commands(self) -> None:
        """Publish this step's command arrays: legs and arm on a command step, the gripper on a
        servo tick (empty: hold); nothing on the other steps (the held ones act)."""
        if not self.now.commands:
            return
        camera = self.now.camera
        for topic, cdr in self.commands.encode(self.tau_legs, self.tau_arm, self.gripper, camera).items():
            self.publishers[topic].publish(cdr)
        if camera:
            self.gripper = None

    def advance(self) -> None:
        """The next physics step: its time, and the simulator's sensors of it (waited for) if they cross."""
        self.k += 1
        self.t += self._dt  # as MuJoCo advances data.time
        self.now = self._ahead.popleft()[1] if self._ahead else self.exchange.next(self.t)
        self._stale = self.now.sensors and self.realtime and not self.now.camera and self._newer_tick_queued()
        if self._stale:
            for topic in (T.JOINTS, T.IMU, T.CLOCK):
                self.inbox.take_cdr(topic)
            self.dropped_steps += 1
        elif self.now.sensors:
            self._receive()

    def _newer_tick_queued(self) -> bool:
        """Whether the sensors of a later torque tick than this step are queued (this step's
        ``/clock`` heads the queue; each later one is a later sensor step's)."""
        later = self.inbox.queued(T.CLOCK) - 1
        i = 0
        while later > 0:
            ex = self._peek(i)
            i += 1
            if ex.sensors:
                later -= 1
                if ex.torque:
                    return True
        return False

    def _peek(self, i: int):
        """The exchange of the ``i``-th step after this one (0: the next), computed in order with
        the times this class will have then."""
        while len(self._ahead) <= i:
            t = (self._ahead[-1][0] if self._ahead else self.t) + self._dt
            self._ahead.append((t, self.exchange.next(t)))
        return self._ahead[i][1]
