"""``quadtrack robot check``: what it prints, the ready pose it solves, and its one-line refusals."""

import dataclasses
import json
import os
import re

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.cli import main  # noqa: E402
from quadtrack.geometry import camera_rotation_in_body  # noqa: E402
from quadtrack.robot.arm_kinematics import ArmKinematics  # noqa: E402
from quadtrack.robot.catalog import default_robot  # noqa: E402
from quadtrack.robot.mapping import load_robot_file  # noqa: E402
from quadtrack.robot.mjcf_export import export_robot  # noqa: E402
from quadtrack.robot.ready_pose import R_B_E_READY, arm_reach, layout_depth, ready_tool_goal, solve_ready_pose  # noqa: E402
from robot_files import edited_mapping  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return export_robot(default_robot(), tmp_path_factory.mktemp("export"))


def test_check_prints_what_it_read(capsys):
    assert main(["robot", "check", "aliengo-kinova", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["mass_kg"]["total"] == pytest.approx(29.036, abs=1e-3)
    assert r["legs"]["thigh_length"] == 0.25 and r["legs"]["standing_height"] == 0.4
    assert r["arm"]["reach_m"] == pytest.approx(1.2337, abs=1e-4) and r["arm"]["ready_tool_in_view"] is True
    assert r["arm"]["ready_pose_from"] == "built-in"
    assert r["gripper"]["travel_m"] == 0.09 and r["gripper"]["open"] == [0.045, 0.045]
    assert r["camera"]["fov_h_deg"] == pytest.approx(69.40, abs=0.01)  # the authors' 462.14 px at 640 px
    assert r["fall"] == {"base_below_m": 0.16, "tilt_above_rad": 0.75}
    assert main(["robot", "check", "b1-z1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("robot: b1-z1") and any(line.startswith("camera: ") for line in lines)


def test_without_a_ready_pose_ik_puts_the_tool_ahead_and_in_view(tmp_path, exported, capsys):
    def edit(data):
        del data["arm"]["ready_pose"], data["arm"]["folded_pose"]
    path = edited_mapping(tmp_path, exported, edit)
    robot = load_robot_file(path)
    arm, cam = robot.description.arm, robot.description.camera
    kin = ArmKinematics(arm)
    p_S, R_S_E = kin.forward(np.array(arm.ready_pose))
    np.testing.assert_allclose(kin.R_B_S @ p_S + kin.t_B_S, ready_tool_goal(arm, cam), atol=1e-6)
    np.testing.assert_allclose(kin.R_B_S @ R_S_E, R_B_E_READY, atol=1e-4)
    assert np.all(kin.lower <= arm.ready_pose) and np.all(np.array(arm.ready_pose) <= kin.upper)
    assert main(["robot", "check", path, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["arm"]
    assert r["ready_pose_from"] == "solved" and r["ready_tool_in_view"] is True
    u, v = r["ready_tool_pixel"]
    assert u == pytest.approx(cam.cx, abs=0.01) and v == pytest.approx(0.1 * cam.height, abs=0.01)
    # half the reach ahead of the arm base (the built-in's own pose: 0.70 m, this rule 0.717 m)
    assert r["ready_tool_body_m"][0] == pytest.approx(0.1 + 0.5 * 1.2337, abs=1e-3)



def _row(cam, p_B):
    """Image row (px) of the body-frame point ``p_B``."""
    p_C = camera_rotation_in_body(cam.pitch_down).T @ (np.asarray(p_B) - np.asarray(cam.mount_position))
    return cam.cy + cam.fy * p_C[1] / p_C[2]


def test_ready_pose_keeps_the_target_layout_in_view_of_a_camera_close_behind_the_tool():
    # a camera far forward on the trunk (as Menagerie ANYmal C's front with the Z1, 0.18 m behind
    # the tool): half the reach ahead of the arm base would put the layout's lowest feature point
    # below the image (the markers left the view while tracking and the run fell)
    desc = default_robot().description
    arm, cam = desc.arm, dataclasses.replace(desc.camera, mount_position=(0.60, 0.0, 0.06))
    drop = np.array([0.0, 0.0, -layout_depth()])
    half_reach = np.array([arm.mount_position[0] + 0.5 * arm_reach(arm), 0.0, 0.0])
    goal = ready_tool_goal(arm, cam)
    assert goal[0] > half_reach[0] + 0.1 and goal[1] == 0.0
    assert _row(cam, goal) == pytest.approx(0.1 * cam.height, abs=1e-9)          # the tool near the top
    assert _row(cam, goal + drop) == pytest.approx(0.9 * cam.height, abs=1e-9)   # the layout's bottom in view
    s = (half_reach[0] - cam.mount_position[0]) / (goal[0] - cam.mount_position[0])  # the same ray, nearer
    old = np.asarray(cam.mount_position) + s * (goal - np.asarray(cam.mount_position))
    assert _row(cam, old + drop) > cam.height  # what half the reach alone gave: out of the image
    q, residual = solve_ready_pose(arm, cam)
    kin = ArmKinematics(arm)
    assert residual < 1e-3
    np.testing.assert_allclose(kin.R_B_S @ kin.forward(np.array(q))[0] + kin.t_B_S, goal, atol=1e-3)
    # the default camera: half the reach is already far enough, the goal unchanged
    assert ready_tool_goal(arm, desc.camera)[0] == pytest.approx(half_reach[0], abs=1e-12)
    assert _row(desc.camera, ready_tool_goal(arm, desc.camera) + drop) < 0.9 * cam.height

def _set(keys, value):
    def edit(data):
        d = data
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return edit


@pytest.mark.parametrize("keys, value, match", [
    (("legs", "FL", "hip"), "FR_hip_joint", r"legs.FL.hip: joint 'FR_hip_joint' is already legs.FR.hip; allowed: "
                                            r"each joint in one role"),
    (("arm", "joints"), ["RL_calf_joint", "arm_joint2", "arm_joint3", "arm_joint4", "arm_joint5", "arm_joint6"],
     r"arm.joints\[0\]: joint 'RL_calf_joint' is already legs.RL.calf"),
    (("gripper", "joints"), ["FR_thigh_joint", "gripper_right"],
     r"gripper.joints\[0\]: joint 'FR_thigh_joint' is already legs.FR.thigh"),
    (("gripper", "actuators"), ["no_such_servo", "gripper_right_servo"],
     r"gripper.actuators\[0\]: 'no_such_servo' is not an actuator of the model; allowed: the model's actuators on "
     r"the gripper joints or their tendons \(gripper_left_servo, gripper_right_servo\)"),
    (("gripper", "actuators"), ["FR_hip_motor"],
     r"gripper.actuators\[0\]: 'FR_hip_motor' is an actuator that does not move the gripper joints alone"),
    (("gripper", "joints"), ["a", "b", "c"], r"gripper.joints: Tuple should have at most 2 items"),
    (("gripper", "open"), [0.04], r"gripper: open has 1 values; the gripper has 2 joints"),
    (("gripper", "closed"), None, r"gripper: give both open and closed \(one value per joint\), or neither"),
    (("gripper", "closed"), [0.0, 0.05], r"gripper.closed: 0.05 for joint 'gripper_right' lies outside its range "
                                         r"\[0, 0.045\]"),
])
def test_bad_mappings_are_refused_in_one_line(tmp_path, exported, capsys, keys, value, match):
    def edit(data):
        _set(keys, value)(data)
        if value is None:
            del data[keys[0]][keys[1]]
        elif keys == ("gripper", "closed"):
            data["gripper"]["open"] = [0.045, 0.045]
    path = edited_mapping(tmp_path, exported, edit)
    assert main(["robot", "check", path]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == "" and len(err.splitlines()) == 1, err
    assert re.search(match, err), err


def test_without_a_nominal_height_the_standing_height_is_derived(tmp_path, exported, capsys):
    """The reference robot's own model without ``nominal_height`` stands at its own 0.40 m (the rule's
    extension is its own); the same legs 20 % longer stand 20 % higher above the same thigh joints."""
    from quadtrack.robot.scaling import derived_standing_height, leg_extension
    from quadtrack.robot.standing_height import REFERENCE_EXTENSION

    path = edited_mapping(tmp_path, exported, lambda data: data.pop("nominal_height"))
    desc = load_robot_file(path).description
    assert desc.nominal_height == pytest.approx(0.40, abs=1e-12)
    assert leg_extension(desc.leg_chains, 0.40) == pytest.approx(REFERENCE_EXTENSION, abs=1e-12)
    assert main(["robot", "check", path, "--json"]) == 0
    legs = json.loads(capsys.readouterr().out)["legs"]
    assert legs["standing_height"] == 0.4 and legs["standing_height_from"] == "derived"
    longer = []
    for c in desc.leg_chains:  # knee and foot 20 % further from the thigh joint
        o1 = np.asarray(c.anchors[1])
        knee = o1 + 1.2 * (np.asarray(c.anchors[2]) - o1)
        foot = knee + 1.2 * (np.asarray(c.foot) - np.asarray(c.anchors[2]))
        longer.append(dataclasses.replace(c, anchors=(c.anchors[0], c.anchors[1], tuple(knee)), foot=tuple(foot)))
    z1, r = float(desc.leg_chains[0].anchors[1][2]), float(desc.leg_chains[0].foot_radius)
    assert derived_standing_height(longer) == pytest.approx(1.2 * (0.40 + z1 - r) - z1 + r, abs=1e-9)


def test_the_grasp_clearance_finds_fingers_that_stand_against_the_object(capsys):
    # the built-in hand open at its approach width takes the 4 x 4 x 5 cm object at the grasp site;
    # opened only 1 cm, each finger's inner face (at 5 mm from the site) stands 15 mm inside it
    from quadtrack.experiments.debug.grasp_clearance import clearance_warning, grasp_clearance

    robot = default_robot()
    open_hand = grasp_clearance(robot, robot.description, 0.08)
    assert open_hand["touches"] == [] and open_hand["penetration_m"] == 0.0
    assert clearance_warning(open_hand) is None
    shut = grasp_clearance(robot, robot.description, 0.01)
    assert shut["touches"] == ["finger_left", "finger_right"]
    assert shut["penetration_m"] == pytest.approx(0.015, abs=2e-4)
    line = clearance_warning(shut)
    assert line.startswith("warning: the open hand touches") and "finger_left, finger_right; 15.0 mm" in line
    assert main(["robot", "check", "aliengo-kinova", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["grasp_clearance"]["touches"] == []
