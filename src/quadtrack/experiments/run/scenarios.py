"""The paper's experiments by name (section "Experiments").

The robot starts at the world origin facing +x; the target's grasp point starts ahead of it at the
height of the arm's ready end-effector position, so that the target's features are in view.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ConfigError
from quadtrack.sim.scene import TARGET_START
from quadtrack.sim.target_motion import Segment, SegmentMotion, TargetMotion


@dataclass(frozen=True)
class Scenario:
    """A named experiment: a target motion and how long to run it.

    Attributes:
        name: the name used on the command line.
        summary: one line for ``quadtrack scenarios``.
        motion: the target's prescribed motion.
        duration: default run length (s).
        grasp: whether the run ends in a grasp attempt (full-dynamics world only).
    """

    name: str
    summary: str
    motion: TargetMotion
    duration: float = 30.0
    grasp: bool = False


def _line(speed: float) -> SegmentMotion:
    return SegmentMotion(TARGET_START, [Segment(1e4, velocity=(speed, 0.0, 0.0))])


def _accel(a: float) -> SegmentMotion:
    return SegmentMotion(TARGET_START, [Segment(1e4, acceleration=(a, 0.0, 0.0), max_speed=0.3)])


def _s_curve() -> SegmentMotion:
    # A lane change: x at 0.1 m/s throughout; y accelerates at 0.02 m/s^2 to 0.1 m/s, holds, and
    # decelerates back to 0 — the target's path in the ground plane is an S.
    a = 0.02
    return SegmentMotion(
        TARGET_START,
        [
            Segment(5.0, velocity=(0.1, 0.0, 0.0)),
            Segment(5.0, acceleration=(0.0, a, 0.0), max_speed=0.1),
            Segment(5.0, velocity=(0.1, 0.1, 0.0)),
            Segment(5.0, acceleration=(0.0, -a, 0.0), max_speed=0.0),
            Segment(1e4, velocity=(0.1, 0.0, 0.0)),
        ],
    )


def _build() -> dict[str, Scenario]:
    static = SegmentMotion(TARGET_START, [Segment(1e4, velocity=(0.0, 0.0, 0.0))])
    grasp_start = (1.10, 0.0, 0.57)
    items = [
        Scenario("static", "static target 1 m ahead", static, 20.0),
        Scenario("line-0.3", "straight line at 0.3 m/s (paper Fig. 5a/b)", _line(0.3), 30.0),
        Scenario("line-0.5", "straight line at 0.5 m/s", _line(0.5), 30.0),
        Scenario("accel-0.015", "accelerating at 0.015 m/s^2 up to 0.3 m/s", _accel(0.015), 40.0),
        Scenario("accel-0.03", "accelerating at 0.03 m/s^2 up to 0.3 m/s (paper Fig. 5c)", _accel(0.03), 30.0),
        Scenario("s-curve", "S-shaped path: x 0.1 m/s, y +-0.1 m/s at 0.02 m/s^2 (paper Fig. 6)", _s_curve(), 40.0),
        Scenario("grasp-static", "grasp a static target", SegmentMotion(
            grasp_start, [Segment(1e4, velocity=(0.0, 0.0, 0.0))]), 25.0, grasp=True),
        Scenario("grasp-0.1", "grasp a target moving at 0.1 m/s", SegmentMotion(
            grasp_start, [Segment(1e4, velocity=(0.1, 0.0, 0.0))]), 30.0, grasp=True),
    ]
    return {s.name: s for s in items}


SCENARIOS: dict[str, Scenario] = _build()


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; a :class:`ConfigError` lists the known names otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ConfigError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None


def scenario_world(name: str, desc=None, world=None, **kwargs):
    """The MuJoCo world (``sim.mujoco_world.MujocoWorld``) of a named scenario: its target motion,
    the robot ``desc`` and the world config ``world`` (defaults when None); ``kwargs`` go to the world."""
    from quadtrack.sim.mujoco_world import MujocoWorld

    return MujocoWorld(get_scenario(name).motion, desc, world, **kwargs)
