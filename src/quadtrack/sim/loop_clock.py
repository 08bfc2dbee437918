"""When each loop of the multi-rate runner is due, and which physics steps a split run exchanges
messages on.

``LoopClock`` is one loop's tick rule, the one the runner (``sim.runner.MultiRateRunner``) uses for
the estimator, the MPC and the torques: a loop of period ``T`` is due at the step's time ``t``
when ``t + 1e-9 >= next`` (``1e-9`` s absorbs the float sum ``t_k = t_{k-1} + dt``); its next tick
is then one period on, never behind ``t`` by more than a period.  At 400 Hz on 1 kHz physics it
ticks alternately every 2 and 3 steps.

``StepExchange`` is what the simulator node and the controller node of a split run (``ros2``)
agree on, step by step, from the same rates and the same float times: the controller reads the
sensors only on steps where its estimator, its torque loop or its servo runs (the runner reads the
encoders and the IMU only then), and its commands change only on torque ticks (legs, arm) and
servo ticks (gripper).  So the simulator publishes the sensors only on the first kind of step and
takes commands only on the second; on the other steps the held commands act, as in process.  At
the default rates that is 700 sensor steps and about 515 command steps a second instead of 1000
of each.
"""

from __future__ import annotations

from typing import NamedTuple

#: s: the float tolerance on a tick's due time
TICK_TOLERANCE = 1e-9


class LoopClock:
    """One loop's ticks on the physics steps (see the module docstring).

    Args:
        rate_hz: the loop's rate (Hz); its period is ``1 / rate_hz`` s.
    """

    def __init__(self, rate_hz: float):
        self.period = 1.0 / rate_hz
        self.next = 0.0  # the next tick (s)

    def due(self, t: float) -> bool:
        """Whether the loop runs at the step of time ``t`` (s); if so, its clock moves on.  Call it
        once per physics step, in time order."""
        if t + TICK_TOLERANCE < self.next:
            return False
        self.next += self.period
        if self.next <= t:
            self.next = t + self.period
        return True


class Exchange(NamedTuple):
    """What crosses between the nodes at one physics step.

    Attributes:
        sensors: the simulator publishes the sensors (and ``/clock``), the controller reads them.
        torque: a torque tick (500 Hz): its commands have a deadline (``ros2.control_node``).
        camera: a servo tick: the camera (or features) too, and the gripper command.
    """

    sensors: bool
    torque: bool
    camera: bool

    @property
    def commands(self) -> bool:
        """The controller sends its leg and arm torques (and on a servo tick the gripper), the
        simulator waits for and applies them."""
        return self.torque or self.camera


class StepExchange:
    """The exchange of each physics step of a split run, from the run's rates.

    Args:
        torque_hz, estimator_hz: the torque loop's and the estimator's rates (Hz).
        servo_every: physics steps per servo tick (``sim.runner.steps_per_tick``).
    """

    def __init__(self, torque_hz: float, estimator_hz: float, servo_every: int):
        self.torque, self.estimator = LoopClock(torque_hz), LoopClock(estimator_hz)
        self.servo_every = int(servo_every)
        self.k = 0  # the next step's index

    def next(self, t: float) -> Exchange:
        """The exchange of the next step, of time ``t`` (s): call once per step, in order."""
        camera = self.k % self.servo_every == 0
        self.k += 1
        tau, est = self.torque.due(t), self.estimator.due(t)
        return Exchange(tau or est or camera, tau, camera)


def steps_per_tick(rate_hz: float, dt: float) -> int:
    """Physics steps of ``dt`` (s) between two ticks of a loop at ``rate_hz`` (at least 1): how the
    servo's ticks fall on physics steps (the simulator of a split run uses the same rule)."""
    return max(1, int(round(1.0 / (rate_hz * dt))))


def step_exchange(rates, dt: float) -> StepExchange:
    """The ``StepExchange`` of a run's ``rates`` block (``sim.rates.Rates``) at physics step ``dt`` (s)."""
    return StepExchange(rates.torque_hz, rates.estimator_hz, steps_per_tick(rates.servo_hz, dt))
