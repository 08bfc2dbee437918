"""The run's controller values scaled to the robot (``robot.scaling``'s rule), and their precedence.

:data:`SCALED` lists every tuned value that the rule scales, by its place in the run configuration
and its kind of quantity; :func:`derived_layer` gives them for a robot as a configuration layer (each
default times its factor), so that for the reference robot they are the defaults exactly.

The feet's PD gains (``locomotion.legs``) are left at their tuned values: the swing law's feed-forward
``J^T Lambda a + n`` already carries each leg's own inertia, read from the model, and on the B1-class
robot (``lam = 1.4``, ``mu = 2.23``) scaling the PD by similarity (``mu / lam`` N/m, ``mu lam^-1/2``
N s/m) raised ``line-0.3``'s velocity error mean from 0.0075 to 0.0184 m/s (20 s, seed 0).

Precedence, lowest first, all written resolved into the run's ``config.json``:

1. the defaults (tuned on the reference robot);
2. the derived values of this rule;
3. the mapping file's ``controller:`` block (``robot.mapping``), the robot's own overrides;
4. the run's own configuration (``--config`` file, command-line options).

The scenario's target is moved with the robot's ready tool position: it starts where it starts for
the reference robot relative to that robot's ready tool (``line-0.3`` starts 0.6 m ahead of the tool,
at its height), so a task means the same on a 0.3 m robot as on a 0.5 m one.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

#: (path in the run configuration, kind of quantity of ``robot.scaling``)
SCALED: tuple[tuple[str, str], ...] = (
    ("locomotion.swing_height", "length"),
    ("locomotion.touchdown_depth", "length"),
    ("locomotion.max_position_lead", "length"),
    ("locomotion.footholds.max_offset", "length"),
    ("locomotion.gait.period", "time"),
    ("locomotion.mpc.problem.dt", "time"),
    ("locomotion.max_speed", "speed"),
    ("locomotion.max_yaw_rate", "rate"),
    ("locomotion.mpc.problem.f_min", "force"),
    ("locomotion.mpc.problem.f_max", "force"),
    ("locomotion.mpc.problem.weights.position", "w_position"),
    ("locomotion.mpc.problem.weights.velocity", "w_velocity"),
    ("locomotion.mpc.problem.weights.omega", "w_omega"),
    ("locomotion.mpc.problem.weights.force", "w_force"),
    ("ibvs.law.max_body_speed", "speed"),
    ("behaviour.max_forward", "speed"),
    ("behaviour.max_backward", "speed"),
    ("behaviour.max_lateral", "speed"),
    ("behaviour.max_yaw_rate", "rate"),
    ("behaviour.search_yaw_rate", "rate"),
    ("behaviour.height_range", "length"),
    ("behaviour.approach_range", "reach"),
    ("behaviour.track_range", "reach"),
    ("behaviour.max_reach_shift", "reach"),
    ("ibvs.law.arm_reach", "reach"),
    ("ibvs.law.arm_engage_distance", "reach"),
    ("grasp_config.open_width", "gripper"),
)

def _get(data: dict[str, Any], path: str) -> Any:
    for key in path.split("."):
        data = data[key]
    return data


def _set(data: dict[str, Any], path: str, value: Any) -> None:
    *head, last = path.split(".")
    for key in head:
        data = data.setdefault(key, {})
    data[last] = value


def _times(value: Any, factor: float) -> Any:
    if isinstance(value, list):
        return [float(v) * factor for v in value]
    return float(value) * factor


def derived_layer(defaults: dict[str, Any], desc) -> dict[str, Any]:
    """The values of :data:`SCALED` for the robot of description ``desc``: each value of
    ``defaults`` (a run configuration as plain data) times its factor (``robot.scaling``)."""
    from quadtrack.robot.scaling import Similarity

    sim = Similarity.of(desc)
    layer: dict[str, Any] = {}
    for path, kind in SCALED:
        _set(layer, path, _times(_get(defaults, path), sim.factor(kind)))
    return layer


def ready_tool_world(desc) -> np.ndarray:
    """The ready pose's tool position (m) in the world, base at its standing height, level (3,)."""
    from quadtrack.robot.arm_kinematics import ArmKinematics

    kin = ArmKinematics(desc.arm)
    p_S, _ = kin.forward(np.array(desc.arm.ready_pose))
    return kin.R_B_S @ p_S + kin.t_B_S + np.array([0.0, 0.0, desc.nominal_height])


def target_shift(desc) -> np.ndarray:
    """How far (m) the scenario targets move for this robot: its ready tool position minus the
    reference robot's, along x and z (3,)."""
    from quadtrack.robot.scaling import reference_description

    d = ready_tool_world(desc) - ready_tool_world(reference_description())
    return np.array([d[0], 0.0, d[2]])


def robot_layers(defaults: dict[str, Any], robot) -> list[dict[str, Any]]:
    """The layers a robot (``robot.model.RobotModel``) puts over the run's defaults, in order: the
    derived values, then its own ``controller`` block."""
    from quadtrack.robot.model_reading import controller_description

    return [derived_layer(defaults, controller_description(robot)), copy.deepcopy(robot.controller)]


def shifted_target(target: dict[str, Any], robot) -> dict[str, Any]:
    """A scenario's target motion (``sim.target_motion`` plain data) moved by :func:`target_shift`
    for ``robot`` (``robot.model.RobotModel``, read from its compiled model)."""
    from quadtrack.robot.model_reading import controller_description
    from quadtrack.sim.target_motion import shifted_motion

    return shifted_motion(target, target_shift(controller_description(robot)))
