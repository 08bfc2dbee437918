"""Assemble the whole MuJoCo world (ground, lights, robot, target) and compile it.

The model is generated as an MJCF string with in-memory texture assets, so it loads headless and
offline from nothing but the robot description and the world configuration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.errors import ModelError
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.world_config import WorldConfig

DEFAULT_TARGET_START = (1.30, 0.0, 0.57)


def world_xml(desc: RobotDescription, world: WorldConfig,
              target_start: np.ndarray = DEFAULT_TARGET_START) -> tuple[str, dict[str, bytes]]:
    """The MJCF document (str) and its assets (file name -> bytes).

    Args:
        target_start: initial grasp point of the target in the world (m), (3,).
    """
    from quadtrack.robot.mjcf import fmt, robot_parts
    from quadtrack.sim.target_scene import target_parts

    parts = robot_parts(desc)
    parts.extend(target_parts(world, np.asarray(target_start, dtype=float)))
    w, h = world.third_person_size
    off_w, off_h = max(w, desc.camera.width), max(h, desc.camera.height)
    mu = world.ground_friction
    xml = f"""<mujoco model="quadtrack">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{world.timestep:.9g}" integrator="implicitfast"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.42 0.45 0.48"
             rgb2="0.32 0.35 0.38"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.75 0.9" rgb2="0.9 0.92 0.95"
             width="64" height="64"/>
    {"".join(parts.asset)}
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1" diffuse="0.5 0.5 0.5"
           castshadow="false"/>
    <geom name="ground" type="plane" size="0 0 1" material="grid" priority="1"
          friction="{fmt((mu, 0.005, 0.0001))}" contype="1" conaffinity="1"/>
    {"".join(parts.worldbody)}
  </worldbody>
  <equality>{"".join(parts.equality)}</equality>
  <actuator>{"".join(parts.actuator)}</actuator>
  <sensor>{"".join(parts.sensor)}</sensor>
</mujoco>"""
    return xml, parts.assets


def build_model(desc: RobotDescription | None = None, world: WorldConfig | None = None,
                target_start: np.ndarray = DEFAULT_TARGET_START):
    """Compiled ``mujoco.MjModel`` of the robot in its world (defaults: the nominal robot and world)."""
    from quadtrack.mujoco_runtime import import_mujoco

    mujoco = import_mujoco()

    desc = desc or RobotDescription()
    world = world or WorldConfig()
    xml, assets = world_xml(desc, world, target_start)
    try:
        return mujoco.MjModel.from_xml_string(xml, assets=assets)
    except ValueError as exc:
        raise ModelError(f"MuJoCo rejected the generated model: {exc}") from None


def load_model_file(path: str | Path):
    """Compile an MJCF/URDF file given by path (e.g. another quadruped's model).

    Raises:
        ModelError: the file cannot be read or MuJoCo cannot compile it.
    """
    from quadtrack.mujoco_runtime import import_mujoco

    mujoco = import_mujoco()

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file {path} does not exist or is not a file; "
                         "give a readable MJCF (.xml) file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ModelError(f"MuJoCo cannot load model file {path}: {exc}") from None
