"""The multi-rate runner's schedule: the servo loop ticks every round(1 / (rate dt)) physics steps from
the first, before that step's physics, the caller's hook sees each tick and ``done`` ends the run."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.errors import ConfigError

pytest.importorskip("mujoco")


class CountingServo:
    """A servo loop that records when it ran (and on which physics step)."""

    def __init__(self, world, ready_after: int = 0) -> None:
        self.world, self.ready_after = world, ready_after
        self.ticks: list[tuple[float, float, int]] = []
        self.calls = 0

    def tick(self, t, dt, runner) -> bool:
        self.calls += 1
        if self.calls <= self.ready_after:
            return False  # no estimate yet: nothing done, no hook
        self.ticks.append((t, dt, runner.steps))
        return True


@pytest.fixture(scope="module")
def parts():
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import SegmentMotion

    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    return world, LocomotionController(world.desc)


def _runner(parts, servo, rate=30.0):
    from quadtrack.sim.runner import MultiRateRunner, RunnerConfig

    world, ctrl = parts
    world.reset()
    return MultiRateRunner(world, ctrl, RunnerConfig(servo_rate_hz=rate, log=False), servo=servo)


def test_the_servo_ticks_at_its_rate_before_the_physics_step(parts):
    world = parts[0]
    servo = CountingServo(world)
    runner = _runner(parts, servo)
    seen = []
    t_start = world.time()
    runner.run(0.2, on_servo_tick=lambda t: seen.append((t, runner.steps)))
    every = int(round(1.0 / (30.0 * world.dt)))
    assert runner.servo_every == every and runner.servo_dt == pytest.approx(every * world.dt, abs=1e-15)
    n = int(round(0.2 / world.dt))
    assert runner.steps == n
    assert [s for _, _, s in servo.ticks] == list(range(0, n, every))  # from the first step on
    assert [t for t, _, _ in servo.ticks] == pytest.approx(t_start + np.arange(0, n, every) * world.dt, abs=1e-9)
    assert all(dt == runner.servo_dt for _, dt, _ in servo.ticks)
    # the hook runs after the servo, before the physics step of the same instant
    assert seen == [(t, s) for t, _, s in servo.ticks]


def test_no_hook_while_the_servo_has_nothing_and_done_ends_the_run(parts):
    servo = CountingServo(parts[0], ready_after=2)
    runner = _runner(parts, servo)
    hooks = []
    runner.run(1.0, on_servo_tick=hooks.append, done=lambda: len(hooks) >= 3)
    assert servo.calls == 5 and len(hooks) == 3  # two ticks without an estimate, then three
    # done() is asked after the physics step of the tick that satisfied it
    assert runner.steps == 4 * runner.servo_every + 1


def test_the_servo_rate_is_checked():
    from quadtrack.sim.runner import RunnerConfig

    with pytest.raises(ConfigError, match="servo_rate_hz"):
        RunnerConfig(servo_rate_hz=0.0)


class _BehindWorld:
    """The fixture's world as a robot on the wall clock: its readings of ``stale_steps`` were
    dropped (``Robot.stale``), and it runs what waits for a step's commands (``after_commands``)
    once they are set, before the physics step."""

    def __init__(self, world, stale_steps) -> None:
        self.world, self.stale_steps = world, set(stale_steps)
        self.k, self.deferred, self.events = 0, [], []

    def __getattr__(self, name):
        return getattr(self.world, name)

    @property
    def stale(self) -> bool:
        return self.k in self.stale_steps

    def after_commands(self, fn) -> bool:
        self.deferred.append(fn)
        return True

    def set_leg_torques(self, tau) -> None:
        self.events.append(("torques", self.k))
        self.world.set_leg_torques(tau)

    def step(self) -> None:
        while self.deferred:
            self.deferred.pop(0)()
        self.world.step()
        self.k += 1


def test_a_robot_behind_the_wall_clock_skips_the_loops_of_its_stale_steps(parts):
    from quadtrack.sim.runner import MultiRateRunner, RunnerConfig

    world, ctrl = parts
    world.reset()
    behind = _BehindWorld(world, stale_steps=(4, 5, 6))

    class Servo:
        def tick(self, t, dt, runner) -> bool:
            behind.events.append(("servo", behind.k))
            return True

    runner = MultiRateRunner(behind, ctrl, RunnerConfig(servo_rate_hz=100.0, log=False), servo=Servo())
    runner.run(0.012)
    assert world.dt == 0.001 and runner.steps == 12 and behind.k == 12  # every physics step is taken
    # the torque loop (500 Hz) runs on its ticks but the stale ones (4 and 6): its clock kept the
    # robot's schedule, so it resumes at 8, not at the first step after; the servo (every 10
    # steps, here deferred by the robot) runs after its step's torques
    assert behind.events == [("torques", 0), ("servo", 0), ("torques", 2), ("torques", 8), ("torques", 10),
                             ("servo", 10)]
