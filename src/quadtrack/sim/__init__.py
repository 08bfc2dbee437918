"""Worlds the controller runs in, and the target motions.

The MuJoCo world is ``quadtrack.sim.mujoco_world.MujocoWorld`` (imported on demand: it loads MuJoCo
and sets the headless GL default); the kinematic world and the target motions are light.
"""

from quadtrack.sim.kinematic_world import KinematicWorld, KinematicWorldConfig
from quadtrack.sim.target_motion import (
    Segment,
    SegmentMotion,
    TargetMotion,
    WaypointMotion,
    load_motion,
    motion_from_dict,
)

__all__ = ["KinematicWorld", "KinematicWorldConfig", "Segment", "SegmentMotion", "TargetMotion", "WaypointMotion",
           "load_motion", "motion_from_dict"]
