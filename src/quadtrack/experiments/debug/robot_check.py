"""What quadtrack reads from a robot (``quadtrack robot check``): masses, legs, arm, gripper, camera, limits.

:func:`robot_report` loads a robot (a built-in name or a mapping file: every refusal is the loader's
one-line error) and returns plain data, every figure read from the compiled model the world runs:

* ``mass_kg``: total, trunk (every body fixed to the base), each leg link, the arm's links;
* ``legs``: the front-right leg's hip position, thigh and calf lengths and foot radius (m), each
  leg's knee direction and the standing height (m);
* ``arm``: joints, reach (the sum of its link lengths, m), mount on the trunk, the ready pose (given
  or solved, ``robot.ready_pose``) and where it puts the tool: in the body frame (m) and in the image
  (px, and whether inside it);
* ``gripper``: joints, closed and open values, travel (m), servo gain and force limit;
* ``camera``: resolution, focal lengths, horizontal and vertical field of view (deg), mount, tilt;
* ``fall``: the base height and tilt that count as a fall (``sim.fall``);
* ``controller``: the similarity ratios of ``robot.scaling``, the standing height they suggest and
  the main controller values a run of this robot starts from (``experiments.controller_scaling``);
* ``grasp_clearance``: the robot bodies that the target's object, put at the ready pose's grasp site
  with the gripper open, touches (``experiments.debug.grasp_clearance``); a warning line when any.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _round(x: Any, digits: int = 4) -> Any:
    if isinstance(x, float):
        return round(x, digits)
    if isinstance(x, (list, tuple)):
        return [_round(v, digits) for v in x]
    if isinstance(x, dict):
        return {k: _round(v, digits) for k, v in x.items()}
    return x


def robot_report(robot_name: str) -> dict[str, Any]:
    """The report of ``--robot robot_name`` (see the module docstring)."""
    from quadtrack.experiments.debug.grasp_clearance import grasp_clearance
    from quadtrack.geometry import camera_rotation_in_body
    from quadtrack.robot.arm_kinematics import ArmKinematics
    from quadtrack.robot.catalog import resolve_robot
    from quadtrack.robot.model_reading import controller_description
    from quadtrack.robot.ready_pose import arm_reach
    from quadtrack.sim.fall import FallRule

    model = resolve_robot(robot_name)
    d = controller_description(model)
    names = model.names
    # the legs as the controller reads them (general chains): the front-right leg's links and lengths,
    # every leg's knee direction
    from quadtrack.robot.leg_reading import knee_direction

    chains = d.leg_chains
    fr = chains[0]
    o0, o1, o2, foot = (np.asarray(v, float) for v in (*fr.anchors, fr.foot))
    links = dict(zip(("hip", "thigh", "calf"), fr.masses, strict=True))
    lengths = {"hip_x": round(abs(float(o0[0])), 6), "hip_y": round(abs(float(o0[1])), 6),
               "thigh_length": round(float(np.linalg.norm(o2 - o1)), 6),
               "calf_length": round(float(np.linalg.norm(foot - o2)), 6), "foot_radius": fr.foot_radius,
               "knees": [knee_direction(c, d.nominal_height) for c in chains]}
    kin = ArmKinematics(d.arm)
    p_S, _ = kin.forward(np.array(d.arm.ready_pose))
    p_B = kin.R_B_S @ p_S + kin.t_B_S
    cam = d.camera
    p_C = camera_rotation_in_body(cam.pitch_down).T @ (p_B - np.asarray(cam.mount_position))
    pixel = [float(cam.fx * p_C[0] / p_C[2] + cam.cx), float(cam.fy * p_C[1] / p_C[2] + cam.cy)] if p_C[2] > 0 else None
    in_view = pixel is not None and 0 <= pixel[0] < cam.width and 0 <= pixel[1] < cam.height
    g = d.gripper
    fall = FallRule()
    report = {
        "robot": model.name, "summary": model.summary,
        "mass_kg": {"total": d.mass_model.total_mass, "trunk": d.mass_model.trunk.mass, "leg_links": links,
                    "arm_links": sum(li.mass for li in d.mass_model.arm_links)},
        "legs": {**lengths, "standing_height": d.nominal_height, "standing_height_from": _height_source(robot_name)},
        "arm": {"joints": list(names.arm_joints), "reach_m": arm_reach(d.arm),
                "mount_position_m": list(d.arm.mount_position), "mount_rpy_rad": list(d.arm.mount_rpy),
                "ready_pose_rad": list(d.arm.ready_pose), "ready_pose_from": _ready_source(robot_name),
                "ready_tool_body_m": p_B.tolist(),
                "ready_tool_pixel": pixel, "ready_tool_in_view": bool(in_view)},
        "gripper": {"joints": list(names.gripper_joints), "closed": list(g.closed), "open": list(g.open),
                    "travel_m": g.max_opening, "servo_kp": g.kp, "force_limit": g.force_limit},
        "camera": {"name": names.onboard_camera, "resolution_px": [cam.width, cam.height], "fx_px": cam.fx,
                   "fy_px": cam.fy, "fov_h_deg": math.degrees(2 * math.atan(0.5 * cam.width / cam.fx)),
                   "fov_v_deg": math.degrees(2 * math.atan(0.5 * cam.height / cam.fy)),
                   "mount_position_m": list(cam.mount_position), "pitch_down_rad": cam.pitch_down},
        "fall": {"base_below_m": fall.min_height(d.nominal_height), "tilt_above_rad": fall.max_tilt},
        "controller": _controller(robot_name, d),
    }
    report["grasp_clearance"] = grasp_clearance(model, model.description,
                                                report["controller"]["grasp_config.open_width"])
    return _round(report)


#: The derived controller values the report shows (``experiments.controller_scaling.SCALED`` has all).
SHOWN = ("locomotion.max_speed", "locomotion.max_yaw_rate", "locomotion.gait.period", "locomotion.swing_height",
         "locomotion.mpc.problem.f_max", "locomotion.mpc.problem.weights.position", "behaviour.max_forward",
         "behaviour.track_range", "grasp_config.open_width")


def _controller(robot_name: str, desc) -> dict[str, Any]:
    """The similarity ratios (``robot.scaling``), the standing height they suggest, and the
    controller values a run of this robot starts from (derived, then the mapping's own)."""
    from quadtrack.experiments.run.config import robot_defaults, to_dict
    from quadtrack.robot.scaling import Similarity, standing_height

    sim = Similarity.of(desc)
    data = to_dict(robot_defaults(robot_name))
    values = {}
    for path in SHOWN:
        v = data
        for key in path.split("."):
            v = v[key]
        values[path] = v
    return {"length_ratio": sim.length, "mass_ratio": sim.mass, "reach_ratio": sim.reach,
            "gripper_ratio": sim.gripper, "derived_standing_height_m": standing_height(desc), **values}


def _ready_source(robot_name: str) -> str:
    """Where the ready pose comes from: ``built-in``, ``mapping`` or ``solved`` (``robot.ready_pose``)."""
    from quadtrack.robot.catalog import is_mapping_file

    if not is_mapping_file(robot_name):
        return "built-in"
    from quadtrack.robot.mapping import read_mapping

    return "mapping" if read_mapping(robot_name).arm.ready_pose is not None else "solved"


def _height_source(robot_name: str) -> str:
    """Where the standing height comes from: ``built-in``, ``mapping`` or ``derived`` (``robot.scaling``)."""
    from quadtrack.robot.catalog import is_mapping_file

    if not is_mapping_file(robot_name):
        return "built-in"
    from quadtrack.robot.mapping import read_mapping

    return "mapping" if read_mapping(robot_name).nominal_height is not None else "derived"


def report_lines(report: dict[str, Any]) -> list[str]:
    """The report as ``section: key value, ...`` lines (and the grasp clearance's warning, if any)."""
    from quadtrack.experiments.debug.grasp_clearance import clearance_warning

    lines = [f"robot: {report['robot']} ({report['summary']})"]
    for section, values in report.items():
        if isinstance(values, dict):
            parts = [f"{k} {v}" for k, v in values.items()]
            lines.append(f"{section}: " + ", ".join(parts))
    warning = clearance_warning(report["grasp_clearance"])
    return lines if warning is None else [*lines, warning]
