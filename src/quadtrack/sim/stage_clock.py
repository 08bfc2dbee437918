"""Where a closed loop's wall time goes: exclusive wall time per stage, timed in the loop itself.

A :class:`StageClock` charges every instant between :meth:`StageClock.start` and
:meth:`StageClock.stop` to exactly one stage: the innermost one open at that instant.  A stage is
opened by a call through a timed wrapper (:meth:`StageClock.wrap` puts one on an object's method,
:meth:`StageClock.timed` around a function); what runs outside every wrapped call is charged to
the root stage (``ROOT``: the loop's own Python, the glue between the stages).  So the stages' seconds
sum to the clock's wall time, and each stage's figure excludes the stages nested in it (the
``servo loop`` stage is the servo's tick less its camera, detection, behaviours, ...).

Timing uses ``time.perf_counter`` at each stage's entry and exit (two calls and a Python wrapper,
about a microsecond a stage; :meth:`StageClock.cost_per_call` measures it), not ``cProfile``,
whose per-function cost would swamp the microsecond stages of a 1 kHz loop.  The wrappers are put
on instances only for a profiled run; an unprofiled run calls the methods directly.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable

#: the stage charged with what runs outside every timed call
ROOT = "python overhead"


class StageClock:
    """Exclusive wall time (s) and call count per stage (module docstring); ``now``: the time source
    (s), ``time.perf_counter`` unless a test gives its own."""

    def __init__(self, now: Callable[[], float] = time.perf_counter) -> None:
        self.now = now
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack = [ROOT]
        self._mark = self._started = now()
        self.wall_s = 0.0

    def start(self) -> None:
        """Forget what was timed so far (model building, a warm-up) and start the clock."""
        self.seconds, self.calls, self._stack = {}, {}, [ROOT]
        self._mark = self._started = self.now()

    def stop(self) -> None:
        """Charge the time since the last mark to the open stage; ``wall_s``: since :meth:`start`."""
        now = self.now()
        self._charge(self._stack[-1], now)
        self.wall_s = now - self._started

    def _charge(self, stage: str, now: float) -> None:
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._mark
        self._mark = now

    def enter(self, stage: str) -> None:
        """Open ``stage`` (nested in the one open now)."""
        self._charge(self._stack[-1], self.now())
        self._stack.append(stage)
        self.calls[stage] = self.calls.get(stage, 0) + 1

    def leave(self) -> None:
        """Close the innermost stage."""
        self._charge(self._stack.pop(), self.now())

    def timed(self, fn: Callable, stage: str) -> Callable:
        """``fn`` with each call charged to ``stage``."""
        enter, leave = self.enter, self.leave

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            enter(stage)
            try:
                return fn(*args, **kwargs)
            finally:
                leave()

        return wrapper

    def wrap(self, obj, name: str, stage: str) -> None:
        """Time ``obj.name`` (a method or a function attribute) as ``stage``, on this instance only
        (an attribute that is ``None`` stays ``None``)."""
        fn = getattr(obj, name)
        if fn is not None:
            setattr(obj, name, self.timed(fn, stage))

    def cost_per_call(self, repeats: int = 20000) -> float:
        """The wrapper's own cost per timed call (s), measured on an empty function."""
        probe = StageClock(self.now)
        empty = probe.timed(lambda: None, "probe")
        t0 = time.perf_counter()
        for _ in range(repeats):
            empty()
        return (time.perf_counter() - t0) / repeats

    def table(self) -> list[dict]:
        """Rows ``{stage, seconds, share, calls, us_per_call}``, largest first."""
        total = sum(self.seconds.values()) or 1.0
        rows = []
        for stage, s in sorted(self.seconds.items(), key=lambda kv: -kv[1]):
            n = self.calls.get(stage, 0)
            rows.append({"stage": stage, "seconds": s, "share": s / total, "calls": n,
                         "us_per_call": 1e6 * s / n if n else None})
        return rows


#: (attribute path from the runner, method, stage): what a profiled closed loop times
RUNNER_STAGES = (
    ("world", "step", "physics"),
    ("world", "read_joints", "sensors"),
    ("world", "read_imu", "sensors"),
    ("world", "set_leg_torques", "actuators"),
    ("world", "set_arm_torques", "actuators"),
    ("world", "read_camera", "camera (noise, latency)"),
    ("world", "render_onboard", "render"),
    ("ctrl", "update_estimator", "estimator"),
    ("ctrl", "update_mpc", "MPC"),
    ("ctrl", "leg_torques", "leg torques"),
    ("", "arm_controller", "arm (model + computed torque)"),
    ("", "_log", "logging"),
    ("servo", "tick", "servo loop"),
    ("servo.detector", "detect", "detection"),
    ("servo.supervisor", "step", "behaviours"),
    ("servo.servo", "step", "servo law"),
    ("servo.servo", "_update_track", "observer"),
    ("servo.servo.observer", "update", "observer"),
    ("servo.grasp", "update", "gripper"),
)


def instrument_runner(clock: StageClock, runner) -> None:
    """Put ``clock``'s timed wrappers on a ``MultiRateRunner``'s world, controllers and servo loop
    (``RUNNER_STAGES``; the parts a run does not have are skipped)."""
    for path, name, stage in RUNNER_STAGES:
        obj = runner
        for part in filter(None, path.split(".")):
            obj = getattr(obj, part, None)
        if obj is not None and hasattr(obj, name):
            clock.wrap(obj, name, stage)
