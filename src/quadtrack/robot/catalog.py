"""The built-in robots and the one resolver from ``--robot VALUE`` to a :class:`RobotModel`.

``VALUE`` is a catalog name (``quadtrack robots`` lists them) or the path of a mapping file
(``.yaml`` / ``.yml``) that maps a user's own MJCF onto the controller
(``quadtrack.robot.mapping.load_robot_file``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from quadtrack.errors import ConfigError
from quadtrack.robot.description import DEFAULT_ROBOT, RobotDescription
from quadtrack.robot.model import RobotModel, RobotNames

#: Suffixes of a mapping file.
MAPPING_SUFFIXES = (".yaml", ".yml")


def _aliengo_kinova() -> RobotModel:
    return RobotModel(
        name="aliengo-kinova",
        summary="Unitree Aliengo-class quadruped, Kinova Gen2 j2n6s300-class 6-DOF arm, 2-finger gripper",
        description=RobotDescription(), names=RobotNames.builtin(6),
        sources="robot.description (Unitree Aliengo model, Kinova j2n6s300 DH table)")


def _b1_z1() -> RobotModel:
    from quadtrack.robot.unitree_b1_z1 import b1_z1_description

    return RobotModel(
        name="b1-z1", summary="Unitree B1-class quadruped, Unitree Z1-class 6-DOF arm, 2-finger gripper",
        description=b1_z1_description(), names=RobotNames.builtin(6),
        sources="robot.unitree_b1_z1 (unitree_ros b1_description; Menagerie unitree_z1)")


def _go2_z1() -> RobotModel:
    from quadtrack.robot.unitree_go2_z1 import go2_z1_description

    return RobotModel(
        name="go2-z1",
        summary="Unitree Go2-class quadruped (general legs), Unitree Z1-class 6-DOF arm, 2-finger gripper",
        description=go2_z1_description(), names=RobotNames.builtin(6),
        sources="robot.unitree_go2_z1 (unitree_ros go2_description via Menagerie unitree_go2; Menagerie unitree_z1)")


def _anymal_c_kinova() -> RobotModel:
    from quadtrack.robot.anymal_c_kinova import anymal_c_kinova_description

    return RobotModel(
        name="anymal-c-kinova",
        summary="ANYmal-C-class quadruped (general legs, knees forward behind), Kinova Gen2-class 6-DOF arm, "
                "2-finger gripper",
        description=anymal_c_kinova_description(), names=RobotNames.builtin(6),
        sources="robot.anymal_c_kinova (ANYbotics anymal_c_simple_description via Menagerie anybotics_anymal_c; "
                "robot.description's Kinova j2n6s300)")


#: name -> factory of the built-in robot's record, in the order ``quadtrack robots`` lists them.
BUILTIN: dict[str, Callable[[], RobotModel]] = {
    "aliengo-kinova": _aliengo_kinova,
    "b1-z1": _b1_z1,
    "go2-z1": _go2_z1,
    "anymal-c-kinova": _anymal_c_kinova,
}


@cache
def builtin_robot(name: str) -> RobotModel:
    """The built-in robot ``name`` (one of :data:`BUILTIN`)."""
    if name not in BUILTIN:
        raise ConfigError(f"unknown robot {name!r}; allowed: {', '.join(BUILTIN)} or a mapping file "
                          f"(FILE{'/'.join(MAPPING_SUFFIXES)})")
    return BUILTIN[name]()


def default_robot() -> RobotModel:
    """The robot of :data:`DEFAULT_ROBOT`."""
    return builtin_robot(DEFAULT_ROBOT)


def is_mapping_file(value: str) -> bool:
    """Whether ``--robot value`` names a mapping file rather than a built-in robot."""
    return value.lower().endswith(MAPPING_SUFFIXES)


def check_robot(value: object, where: str = "robot") -> str:
    """``value`` if it is a built-in robot name or a mapping file's path, else a one-line ConfigError."""
    if not isinstance(value, str) or not (value in BUILTIN or is_mapping_file(value)):
        raise ConfigError(f"{where}: unknown robot {value!r}; allowed: {', '.join(BUILTIN)} or a mapping file "
                          f"(FILE{'/'.join(MAPPING_SUFFIXES)})")
    return value


def resolve_robot(value: str) -> RobotModel:
    """The robot ``--robot value`` selects: a built-in robot by name, or a user's MJCF through its
    mapping file (``.yaml`` / ``.yml``)."""
    check_robot(value)
    if value in BUILTIN:
        return builtin_robot(value)
    try:
        from quadtrack.robot.mapping import load_robot_file
    except ImportError:
        raise ConfigError(f"robot {value!r}: mapping files are not supported yet; allowed: "
                          f"{', '.join(BUILTIN)}") from None
    return load_robot_file(value)


def catalog_lines() -> list[str]:
    """One line per built-in robot, name first: ``NAME  summary, total mass``."""
    width = max(len(n) for n in BUILTIN)
    lines = []
    for name in BUILTIN:
        robot = builtin_robot(name)
        lines.append(f"{name:<{width}}  {robot.summary}; {robot.description.total_mass:.1f} kg")
    return lines
