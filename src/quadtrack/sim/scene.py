"""Assemble the whole MuJoCo world (ground, lights, robot, target) as one ``mujoco.MjSpec`` and compile it.

The world is added to the robot's own spec (``RobotModel.spec``), so the robot's names stay as its
:class:`~quadtrack.robot.model.RobotNames` say; textures are in-memory assets, so the model loads
headless and offline from nothing but the robot and the world configuration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.errors import ModelError
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotModel
from quadtrack.sim.world_config import WorldConfig

#: The grasp point's default start in the world (m), (3,): 1.3 m ahead of the robot's start, at the
#: height of the arm's ready end-effector position, about 1 m in front of the camera.  The paper's
#: scenarios start here (``experiments.scenarios``); a robot of another size moves it with its ready
#: tool position (``experiments.controller_scaling.shifted_target``).
TARGET_START = (1.30, 0.0, 0.57)


def world_spec(robot: RobotModel, desc: RobotDescription, world: WorldConfig,
               target_start: np.ndarray = TARGET_START):
    """The world's ``mujoco.MjSpec``: the robot's spec from ``desc``, with the physics options, the
    ground, the light and the target added.

    Args:
        target_start: initial grasp point of the target in the world (m), (3,).
    """
    from quadtrack.mujoco_runtime import import_mujoco
    from quadtrack.sim.target_scene import add_target

    mj = import_mujoco()
    spec = robot.spec(desc)
    spec.modelname = "quadtrack"
    spec.option.timestep = world.timestep
    spec.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
    w, h = world.third_person_size
    spec.visual.global_.offwidth = max(w, desc.camera.width)
    spec.visual.global_.offheight = max(h, desc.camera.height)
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = (0.35, 0.35, 0.35)
    spec.visual.headlight.diffuse = (0.5, 0.5, 0.5)
    spec.visual.headlight.specular = (0.0, 0.0, 0.0)
    spec.visual.map.znear = 0.01
    spec.add_texture(name="grid", type=mj.mjtTexture.mjTEXTURE_2D, builtin=mj.mjtBuiltin.mjBUILTIN_CHECKER,
                     width=256, height=256, rgb1=(0.42, 0.45, 0.48), rgb2=(0.32, 0.35, 0.38))
    grid = spec.add_material(name="grid", texrepeat=(1, 1), texuniform=True)
    grid.textures[mj.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.add_texture(name="sky", type=mj.mjtTexture.mjTEXTURE_SKYBOX, builtin=mj.mjtBuiltin.mjBUILTIN_GRADIENT,
                     width=64, height=64, rgb1=(0.6, 0.75, 0.9), rgb2=(0.9, 0.92, 0.95))
    spec.worldbody.add_light(name="sun", type=mj.mjtLightType.mjLIGHT_DIRECTIONAL, pos=(0, 0, 5),
                             dir=(-0.3, 0.2, -1), diffuse=(0.5, 0.5, 0.5), castshadow=False)
    spec.worldbody.add_geom(name="ground", type=mj.mjtGeom.mjGEOM_PLANE, size=(0, 0, 1), material="grid",
                            priority=1, friction=(world.ground_friction, 0.005, 0.0001), contype=1, conaffinity=1)
    add_target(spec, world, np.asarray(target_start, dtype=float))
    return spec


def build_model(desc: RobotDescription | None = None, world: WorldConfig | None = None,
                target_start: np.ndarray = TARGET_START, robot: RobotModel | None = None):
    """Compiled ``mujoco.MjModel`` of the robot in its world (defaults: the default robot, its own
    description and the nominal world)."""
    from quadtrack.robot.catalog import default_robot

    robot = robot or default_robot()
    desc = desc or robot.description
    spec = world_spec(robot, desc, world or WorldConfig(), target_start)
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"MuJoCo rejected the generated model: {' '.join(str(exc).split())}") from None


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


def stand(qpos: np.ndarray, desc: RobotDescription, leg_qadr, arm_qadr, q_legs=None, q_arm=None) -> None:
    """Write the robot of time 0 into ``qpos``: base at ``desc.nominal_height``, level, legs at
    ``desc.standing_leg_pose`` and arm at ``desc.arm.ready_pose`` (or ``q_legs`` (12,), ``q_arm``
    (dof,), rad); ``leg_qadr``, ``arm_qadr``: the joints' qpos addresses."""
    qpos[0:3] = (0.0, 0.0, desc.nominal_height)
    qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    qpos[leg_qadr] = desc.standing_leg_pose if q_legs is None else q_legs
    qpos[arm_qadr] = desc.arm.ready_pose if q_arm is None else q_arm
