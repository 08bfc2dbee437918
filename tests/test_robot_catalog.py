"""The robot catalog, the resolver behind ``--robot`` and the names the world looks up."""

from __future__ import annotations

import dataclasses

import pytest

from quadtrack.cli import main
from quadtrack.errors import ConfigError, ModelError
from quadtrack.experiments.run.config import RunConfig, resolve, to_dict, with_robot
from quadtrack.robot.catalog import BUILTIN, DEFAULT_ROBOT, catalog_lines, check_robot, resolve_robot
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotModel, RobotNames


def test_quadtrack_robots_lists_every_builtin_robot_name_first(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(BUILTIN)
    assert lines == catalog_lines()
    for name, line in zip(BUILTIN, lines, strict=True):
        mass = resolve_robot(name).description.total_mass
        assert line.endswith(f"{mass:.1f} kg") and "quadruped" in line and "arm" in line


def test_the_default_robot_is_the_default_description():
    robot = resolve_robot(DEFAULT_ROBOT)
    assert robot.name == DEFAULT_ROBOT and robot.description == RobotDescription()
    assert RunConfig(scenario="line-0.3").robot_model == DEFAULT_ROBOT
    assert resolve_robot(DEFAULT_ROBOT) is robot  # one record per name


@pytest.mark.parametrize("value", ["nope", "", "aliengo", "robot.xml", 3])
def test_an_unknown_robot_is_one_line_naming_the_allowed_ones(value):
    with pytest.raises(ConfigError) as exc:
        check_robot(value)
    message = str(exc.value)
    assert "\n" not in message and DEFAULT_ROBOT in message and ".yaml" in message


def test_run_with_an_unknown_robot_exits_2_with_one_line(capsys):
    assert main(["run", "line-0.3", "--robot", "nope", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--robot" in err[0] and DEFAULT_ROBOT in err[0]


def test_a_config_file_with_an_unknown_robot_is_refused():
    with pytest.raises(ConfigError, match="robot_model"):
        resolve([{"robot_model": "nope"}], "line-0.3")


def test_resolve_takes_the_robots_description_then_the_layers_fields():
    other = next(n for n in BUILTIN if n != DEFAULT_ROBOT) if len(BUILTIN) > 1 else DEFAULT_ROBOT
    config = resolve([{"robot_model": other}, {"robot": {"nominal_height": 0.41}}], "line-0.3")
    expected = dataclasses.replace(resolve_robot(other).description, nominal_height=0.41)
    assert config.robot_model == other and config.robot == expected
    # the resolved config file replays to the same configuration
    assert resolve([to_dict(config)]) == config
    assert with_robot(RunConfig(scenario="line-0.3"), other).robot == resolve_robot(other).description


def test_names_are_checked_and_the_joint_sensors_follow_the_joints():
    names = RobotNames.builtin(6)
    assert len(names.position_sensors) == len(names.velocity_sensors) == 12 + 6 + 2
    assert names.position_sensors[0] == "FR_hip_joint_pos" and names.velocity_sensors[-1] == "gripper_right_vel"
    with pytest.raises(ModelError, match="leg_joints"):
        RobotNames(leg_joints=("a",) * 11)
    with pytest.raises(ModelError, match="arm_joints"):
        RobotModel(name="x", summary="", names=RobotNames.builtin(5))
    with pytest.raises(ModelError, match="description says"):
        RobotModel(name="x", summary="")


def test_the_world_finds_every_name_of_the_record():
    """Each name of the record is an element of its compiled spec, of the right kind."""
    robot = resolve_robot(DEFAULT_ROBOT)
    m = robot.spec().compile()
    n = robot.names
    for body in (n.base_body, n.arm_base_body):
        m.body(body)
    for joint in n.joints:
        m.joint(joint)
    for act in (*n.leg_motors, *n.arm_motors, *n.gripper_servos):
        m.actuator(act)
    for sensor in (n.gyro_sensor, n.accelerometer_sensor, n.orientation_sensor, *n.position_sensors,
                   *n.velocity_sensors):
        m.sensor(sensor)
    for geom in n.foot_geoms:
        m.geom(geom)
    m.site(n.imu_site), m.site(n.end_effector_site), m.camera(n.onboard_camera), m.camera(n.third_person_camera)
    assert m.jnt_type[0] == 0 and m.body(n.base_body).id == 1  # the free joint first, the base the root


def test_a_mapping_file_goes_to_the_mapping_loader(tmp_path, monkeypatch):
    import quadtrack.robot.mapping as mapping

    path = str(tmp_path / "mine.yml")
    seen = []
    monkeypatch.setattr(mapping, "load_robot_file", lambda value: seen.append(value) or "record")
    assert resolve_robot(path) == "record" and seen == [path]
    assert check_robot("ROBOT.YAML") == "ROBOT.YAML"
