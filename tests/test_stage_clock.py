"""The closed loop's profile (``sim.stage_clock``): each instant charged to one stage, nested stages
excluded from their parents, and a profiled run the same run as an unprofiled one."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.sim.stage_clock import ROOT, StageClock


class FakeTime:
    """A time source that moves only when told (exact stage times, whatever the machine's load)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def spend(self, seconds: float) -> None:
        self.t += seconds


def test_stages_are_exclusive_and_sum_to_the_wall_time():
    fake = FakeTime()
    clock = StageClock(now=fake)

    class Parts:
        def outer(self):
            fake.spend(0.02)
            self.inner()
            fake.spend(0.005)

        def inner(self):
            fake.spend(0.03)

    parts = Parts()
    clock.wrap(parts, "outer", "outer")
    clock.wrap(parts, "inner", "inner")
    fake.spend(1.0)  # before start: not counted
    clock.start()
    parts.outer()
    parts.inner()
    fake.spend(0.01)
    clock.stop()
    s = clock.seconds
    assert s["inner"] == pytest.approx(0.06)
    assert s["outer"] == pytest.approx(0.025)  # without the nested inner stage
    assert s[ROOT] == pytest.approx(0.01)
    assert clock.wall_s == pytest.approx(0.095) == pytest.approx(sum(s.values()))
    assert clock.calls == {"outer": 1, "inner": 2}
    assert [(r["stage"], r["calls"]) for r in clock.table()] == [("inner", 2), ("outer", 1), (ROOT, 0)]
    assert clock.table()[0]["us_per_call"] == pytest.approx(30000.0)


def test_a_stage_that_raises_is_closed():
    fake = FakeTime()
    clock = StageClock(now=fake)

    def fails():
        fake.spend(0.5)
        raise ZeroDivisionError

    timed = clock.timed(fails, "fails")
    clock.start()
    with pytest.raises(ZeroDivisionError):
        timed()
    fake.spend(0.01)
    clock.stop()
    assert clock.seconds == pytest.approx({"fails": 0.5, ROOT: 0.01})  # after it, the root again


def test_a_missing_attribute_stays_missing():
    class Parts:
        hook = None

    parts = Parts()
    StageClock().wrap(parts, "hook", "hook")
    assert parts.hook is None


def test_a_profiled_run_is_the_same_run_and_names_its_stages():
    pytest.importorskip("mujoco")
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario("line-0.3")
    config = RunConfig(scenario=scenario.name, duration=0.8, settle=0.4, target=scenario.motion.to_dict(),
                       features="ground-truth")
    clock = StageClock()
    log_p, wall, _ = run_dynamic(config, clock=clock)
    log, _, _ = run_dynamic(config)
    a, b = log_p.data, log.data
    assert a.keys() == b.keys()
    # every channel but the MPC's own timing
    assert [k for k in a if k != "mpc_ms" and not np.array_equal(a[k], b[k], equal_nan=True)] == []
    for stage in ("physics", "sensors", "estimator", "MPC", "leg torques", "arm (model + computed torque)",
                  "servo loop", "servo law", "behaviours", "observer", "logging", ROOT):
        assert clock.seconds.get(stage, 0.0) > 0.0, stage
    assert clock.calls["physics"] == 800
    assert clock.calls["leg torques"] == 400  # 500 Hz
    assert clock.calls["MPC"] >= 80  # 100 Hz, and out of turn at a stance change
    assert sum(clock.seconds.values()) == pytest.approx(wall, rel=0.02)


def test_the_benchs_profile_figures_account_for_the_wall_time():
    from quadtrack.bench.closed_loop import profile_figures

    fake = FakeTime()
    clock = StageClock(now=fake)
    step = clock.timed(lambda: fake.spend(0.002), "physics")
    clock.start()
    for _ in range(10):
        step()
        fake.spend(0.001)
    clock.stop()
    f = profile_figures(clock, wall=0.031, prefix="ground-truth")
    assert f["ground-truth.profile.physics_s"] == pytest.approx(0.02)
    assert f["ground-truth.profile.physics_us_per_call"] == pytest.approx(2000.0)
    assert f["ground-truth.profile.python_overhead_s"] == pytest.approx(0.01)
    assert f["ground-truth.unaccounted_s"] == pytest.approx(0.001)  # the wall measured outside the clock
    assert f["ground-truth.unaccounted_fraction"] == pytest.approx(0.001 / 0.031, abs=1e-4)


def test_the_loops_physics_is_replayed_step_for_step():
    """Every physics step of the loop is recorded and stepped again (the gait's own physics)."""
    pytest.importorskip("mujoco")
    from quadtrack.bench.closed_loop import replayed_physics_s
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario("line-0.3")
    config = RunConfig(scenario=scenario.name, duration=0.3, settle=0.1, target=scenario.motion.to_dict(),
                       features="ground-truth")
    seconds, steps = replayed_physics_s(config)
    assert steps == 300
    assert 0.0 < seconds < 10.0
