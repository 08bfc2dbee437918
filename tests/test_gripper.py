"""Any gripper (robot.gripper): one hinge (Z1-class), two slides with a negative range and an equality
(WX250s-class), a tendon-driven hand with an equality (Franka-class) — built as edits of the exported
built-in robot, so no third-party file is needed."""

import os
import re

import numpy as np
import pytest
import yaml

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.cli import main  # noqa: E402
from quadtrack.robot.catalog import default_robot  # noqa: E402
from quadtrack.robot.gripper import GripperLaw, range_rule  # noqa: E402
from quadtrack.robot.mapping import load_robot_file  # noqa: E402
from quadtrack.robot.mjcf_export import export_robot  # noqa: E402
from quadtrack.sim.mujoco_world import MujocoWorld  # noqa: E402
from quadtrack.sim.target_motion import SegmentMotion  # noqa: E402

LEFT = '<joint name="gripper_left" type="slide" range="0 0.045"'
RIGHT = '<joint name="gripper_right" type="slide" range="0 0.045" armature="0.001" damping="2" axis="0 -1 0"'
SERVOS = re.compile(r'\s*<general name="gripper_(left|right)_servo"[^>]*/>')


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    return export_robot(default_robot(), out)


def _robot(tmp_path, exported, edit_xml, gripper: dict):
    xml, mapping = exported
    text = xml.read_text()
    assert LEFT in text and RIGHT in text and len(SERVOS.findall(text)) == 2
    other = tmp_path / "robot.xml"
    other.write_text(edit_xml(SERVOS.sub("", text)))
    data = yaml.safe_load(mapping.read_text())
    data["mjcf"] = str(other)
    data["gripper"] = gripper
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _wx250s_like(text: str) -> str:
    text = text.replace(LEFT, '<joint name="gripper_left" type="slide" range="0.01 0.045"')
    text = text.replace(RIGHT, RIGHT.replace('range="0 0.045"', 'range="-0.045 -0.01"').replace('"0 -1 0"', '"0 1 0"'))
    extra = ('<equality><joint joint1="gripper_left" joint2="gripper_right" polycoef="0 -1 0 0 0" /></equality>'
             '<actuator><general name="wx_gripper" joint="gripper_left" ctrlrange="0.01 0.045" gainprm="200" '
             'biastype="affine" biasprm="0 -200 -9" forcelimited="true" forcerange="-15 15" /></actuator>')
    return text.replace("</mujoco>", extra + "</mujoco>")


def _franka_like(text: str) -> str:
    extra = ('<tendon><fixed name="split"><joint joint="gripper_left" coef="0.5" />'
             '<joint joint="gripper_right" coef="0.5" /></fixed></tendon>'
             '<equality><joint joint1="gripper_left" joint2="gripper_right" /></equality>'
             '<actuator><general name="hand_act" tendon="split" ctrlrange="0 255" gainprm="0.0156863" '
             'biastype="affine" biasprm="0 -100 -10" forcelimited="true" forcerange="-100 100" /></actuator>')
    return text.replace("</mujoco>", extra + "</mujoco>")


def _z1_like(text: str) -> str:
    # damping: the built-in finger's 2 N s/m at the fingertip, 0.0125 m from this hinge's axis
    text = re.sub(r'<joint name="gripper_left"[^>]*/>', '<joint name="gripper_left" type="hinge" range="-1.5 0" '
                  'axis="1 0 0" damping="0.0003" />', text)
    text = re.sub(r'\s*<joint name="gripper_right"[^>]*/>', "", text)
    return re.sub(r'\s*<joint(pos|vel) joint="gripper_right"[^>]*/>', "", text)


def _world(robot) -> MujocoWorld:
    world = MujocoWorld(SegmentMotion(np.array([3.0, 0.0, 0.5]), []), robot=robot)
    world.model.opt.gravity[:] = 0.0  # the fingers alone: the unpowered robot must not fold up around them
    return world


def _settle(world, opening, steps=400):
    world.set_gripper(opening)
    for _ in range(steps):
        world.set_gripper(opening)
        world.step()
    return world.read_joints().gripper_opening


def test_the_range_rule_and_the_law():
    assert range_rule(0.0, 0.04) == (0.0, 0.04)
    assert range_rule(-0.037, -0.015) == (-0.015, -0.037)
    assert range_rule(-1.52, 0.0) == (0.0, -1.52)
    law = GripperLaw((0.015, -0.015), (0.037, -0.037), 0.044)
    np.testing.assert_allclose(law.targets(0.022), [0.026, -0.026], atol=1e-15)
    np.testing.assert_allclose(law.targets(1.0), [0.037, -0.037])  # clipped to open
    np.testing.assert_allclose(law.targets(-1.0), [0.015, -0.015])  # and to closed
    for w in (0.0, 0.01, 0.044):
        assert law.opening(law.targets(w)) == pytest.approx(w, abs=1e-15)
    assert law.ranges() == [(0.015, 0.037), (-0.037, -0.015)]


def test_a_negative_finger_range_with_an_equality_starts_inside_and_closes(tmp_path, exported):
    robot = load_robot_file(_robot(tmp_path, exported, _wx250s_like, {"joints": ["gripper_left", "gripper_right"]}))
    g = robot.description.gripper
    assert g.closed == (0.01, -0.01) and g.open == (0.045, -0.045)
    assert g.max_opening == pytest.approx(0.07, abs=1e-12)
    assert g.kp == 200.0 and g.force_limit == 15.0  # the model's own position servo's gains
    world = _world(robot)
    assert "wx_gripper" not in [world.model.actuator(a).name for a in range(world.model.nu)]
    q0 = world.data.qpos[[world.model.joint(n).qposadr[0] for n in robot.names.gripper_joints]]
    np.testing.assert_allclose(q0, [0.01, -0.01])  # inside the ranges, not at 0
    assert _settle(world, 0.07) == pytest.approx(0.07, abs=2e-3)
    assert _settle(world, 0.0) == pytest.approx(0.0, abs=2e-3)


def test_open_values_that_break_the_equality_are_refused(tmp_path, exported, capsys):
    path = _robot(tmp_path, exported, _wx250s_like, {"joints": ["gripper_left", "gripper_right"],
                                                      "open": [0.045, -0.03], "closed": [0.01, -0.01]})
    assert main(["robot", "check", path]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert re.search(r"gripper.open: 'gripper_left' = 0.045 but the model's equality couples it to 0.03 from "
                     r"'gripper_right' = -0.03", err), err


def test_a_tendon_hand_is_driven_by_servos_alone(tmp_path, exported):
    gripper = {"joints": ["gripper_left", "gripper_right"], "actuators": ["hand_act"]}
    robot = load_robot_file(_robot(tmp_path, exported, _franka_like, gripper))
    g = robot.description.gripper
    assert g.kp == 400.0 and g.max_opening == pytest.approx(0.09, abs=1e-12)  # not the tendon's 0.0157
    world = _world(robot)
    m = world.model
    import mujoco

    assert not any(m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON for a in range(m.nu))
    assert _settle(world, 0.06) == pytest.approx(0.06, abs=2e-3)
    assert _settle(world, 0.0) == pytest.approx(0.0, abs=2e-3)


def test_one_hinge_gripper(tmp_path, exported):
    gripper = {"joints": ["gripper_left"], "open": [-1.5], "closed": [0.0]}
    robot = load_robot_file(_robot(tmp_path, exported, _z1_like, gripper))
    g = robot.description.gripper
    # the end effector is 0.0125 m from the hinge's axis (the finger body's origin, axis x)
    assert g.closed == (0.0,) and g.open == (-1.5,)
    assert g.max_opening == pytest.approx(0.0125 * 1.5, abs=1e-9)
    # no servo of its own: the built-in's fingertip stiffness and force at the hinge's lever
    assert g.kp == pytest.approx(400.0 * 0.0125**2) and g.force_limit == pytest.approx(20.0 * 0.0125)
    world = _world(robot)
    servo = world.model.actuator(robot.names.gripper_servos[0])
    np.testing.assert_allclose(servo.ctrlrange, [-1.5, 0.0])
    assert _settle(world, 0.5 * g.max_opening) == pytest.approx(0.5 * g.max_opening, rel=0.05)  # -0.75 rad
    # the range rule gives the same ends without open/closed
    (tmp_path / "rule").mkdir()
    rule = load_robot_file(_robot(tmp_path / "rule", exported, _z1_like, {"joints": ["gripper_left"]}))
    assert (rule.description.gripper.closed, rule.description.gripper.open) == ((0.0,), (-1.5,))


def test_a_stronger_model_servo_grips_with_at_most_the_grip_force(tmp_path, exported):
    # Menagerie Z1's jaw servo: kp 1000 N m/rad, 30 N m, which is 2400 N at this hinge's 0.0125 m
    # lever; the world's servo keeps the model's stiffness and squeezes with at most 20 N there
    from quadtrack.robot.gripper import MAX_GRIP_FORCE

    def strong(text):
        servo = ('<actuator><general name="jaw" joint="gripper_left" ctrlrange="-1.5 0" gainprm="1000" '
                 'biastype="affine" biasprm="0 -1000 -100" forcelimited="true" forcerange="-30 30" /></actuator>')
        return _z1_like(text).replace("</mujoco>", servo + "</mujoco>")

    robot = load_robot_file(_robot(tmp_path, exported, strong, {"joints": ["gripper_left"]}))
    g = robot.description.gripper
    assert MAX_GRIP_FORCE == 20.0 and g.kp == 1000.0
    assert g.force_limit == pytest.approx(20.0 * 0.0125, rel=1e-9)
    servo = _world(robot).model.actuator(robot.names.gripper_servos[0])
    np.testing.assert_allclose(servo.forcerange, [-0.25, 0.25], rtol=1e-6)
    # a weaker one keeps its own limit (the WX250s-like servo's 15 N above)


def test_fingers_start_from_a_named_keyframe(tmp_path, exported, capsys):
    def with_key(text):
        model_text = _wx250s_like(text)
        import mujoco

        nq = mujoco.MjModel.from_xml_string(model_text).nq
        qpos = ["0"] * nq
        spec = mujoco.MjSpec.from_string(model_text)
        m = spec.compile()
        qpos[m.joint("gripper_left").qposadr[0]], qpos[m.joint("gripper_right").qposadr[0]] = "0.03", "-0.03"
        return model_text.replace("</mujoco>", f'<keyframe><key name="half_open" qpos="{" ".join(qpos)}" />'
                                                f"</keyframe></mujoco>")
    joints = ["gripper_left", "gripper_right"]
    robot = load_robot_file(_robot(tmp_path, exported, with_key, {"joints": joints, "keyframe": "half_open"}))
    assert robot.description.gripper.start == (0.03, -0.03)
    world = _world(robot)
    np.testing.assert_allclose(world.data.qpos[[world.model.joint(n).qposadr[0] for n in joints]], [0.03, -0.03])
    (tmp_path / "bad").mkdir()
    path = _robot(tmp_path / "bad", exported, with_key, {"joints": joints, "keyframe": "home"})
    assert main(["robot", "check", path]) == 2
    err = capsys.readouterr().err.strip()
    assert "gripper.keyframe: the model has no keyframe 'home'; allowed: half_open" in err
    assert len(err.splitlines()) == 1
