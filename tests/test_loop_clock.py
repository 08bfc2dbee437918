"""The loops' tick rule (``sim.loop_clock``) and the steps a split run exchanges messages on."""

from __future__ import annotations

import numpy as np

from quadtrack.sim.loop_clock import LoopClock, StepExchange, step_exchange
from quadtrack.sim.rates import Rates


def _times(n: int, dt: float = 0.001) -> list[float]:
    t, out = 0.0, []
    for _ in range(n):
        out.append(t)
        t += dt  # as MuJoCo advances data.time
    return out


def test_a_400_hz_loop_on_1_khz_physics_ticks_every_2_and_3_steps():
    clock = LoopClock(400.0)
    steps = [k for k, t in enumerate(_times(1000)) if clock.due(t)]
    assert len(steps) == 400 and steps[:6] == [0, 3, 5, 8, 10, 13]
    assert set(np.diff(steps)) == {2, 3}


def test_a_loop_behind_by_more_than_a_period_restarts_from_now():
    clock = LoopClock(100.0)
    assert clock.due(0.0) and not clock.due(0.005)
    assert clock.due(0.035)  # a gap of 3.5 periods: it runs, and its next tick is one period on
    assert clock.next == 0.035 + 0.01 and not clock.due(0.044) and clock.due(0.045)


def test_the_split_run_exchanges_on_the_steps_a_loop_reads_or_commands():
    exchange = step_exchange(Rates(), 0.001)  # 500 Hz torques, 400 Hz estimator, a servo tick every 33 steps
    ticks = [exchange.next(t) for t in _times(3300)]
    sensors = {k for k, x in enumerate(ticks) if x.sensors}
    commands = {k for k, x in enumerate(ticks) if x.commands}
    camera = {k for k, x in enumerate(ticks) if x.camera}
    torque = set(range(0, 3300, 2))
    assert camera == set(range(0, 3300, 33)) and {k for k, x in enumerate(ticks) if x.torque} == torque
    assert sensors == torque | _est_steps(3300) | camera and commands == torque | camera
    assert len(sensors) == 2340 and len(commands) == 1700  # of 3300 steps: 71 % and 52 %
    assert not ticks[1].sensors and not ticks[1].commands


def _est_steps(n: int) -> set[int]:
    clock = LoopClock(400.0)
    return {k for k, t in enumerate(_times(n)) if clock.due(t)}


def test_every_step_exchanges_when_the_loops_run_at_the_physics_rate():
    exchange = StepExchange(1000.0, 1000.0, servo_every=2)
    ticks = [exchange.next(t) for t in _times(10)]
    assert all(x.sensors and x.torque for x in ticks) and [x.camera for x in ticks] == [True, False] * 5
