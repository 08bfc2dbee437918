"""The run configuration round-trips through JSON exactly, robot description included."""

import dataclasses
import json

import pytest

from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import RunConfig, from_dict, load_config, save_config, scenario_defaults, to_dict


def test_default_config_round_trips(tmp_path):
    config = scenario_defaults("line-0.3")
    save_config(config, tmp_path / "c.json")
    assert load_config(tmp_path / "c.json") == config


def test_a_robot_swap_is_a_config_change(tmp_path):
    base = scenario_defaults("static")
    arm = dataclasses.replace(base.robot.arm, mount_position=(0.12, 0.0, 0.1))
    config = dataclasses.replace(base, robot=dataclasses.replace(base.robot, arm=arm))
    again = from_dict(RunConfig, json.loads(json.dumps(to_dict(config))))
    assert again.robot.arm.mount_position == (0.12, 0.0, 0.1) and again == config


@pytest.mark.parametrize("data, match", [
    ({"scenario": "x", "wrld": "dynamic"}, "wrld"),
    ({"scenario": "x", "world": "moon"}, "world"),
    ({"scenario": "x", "ibvs": {"sto": {"p": 0.9}}}, "p must"),
    ({"scenario": "x", "features": "lidar"}, "features"),
])
def test_bad_config_is_a_typed_error(data, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(RunConfig, data)


def test_the_no_virtual_camera_ablation_round_trips(tmp_path):
    from quadtrack.cli import build_parser
    from quadtrack.cli.run import resolve_config

    config = resolve_config(build_parser().parse_args(["run", "line-0.3", "--no-virtual-camera"]))
    assert config.ibvs.virtual_camera is False
    assert resolve_config(build_parser().parse_args(["run", "line-0.3"])).ibvs.virtual_camera is True
    save_config(config, tmp_path / "c.json")
    assert json.loads((tmp_path / "c.json").read_text())["ibvs"]["virtual_camera"] is False
    assert load_config(tmp_path / "c.json") == config
    with pytest.raises(ConfigError, match="virtual_camera"):
        from_dict(RunConfig, {"scenario": "line-0.3", "ibvs": {"virtual_camera": "false"}})


def test_the_robot_description_is_the_named_robots_unless_given():
    from quadtrack.robot.catalog import resolve_robot

    go2 = dataclasses.replace(scenario_defaults("static"), robot_model="go2-z1", robot=None)
    assert go2.robot == resolve_robot("go2-z1").description != scenario_defaults("static").robot
    # a file without a description runs the named robot's (never the default robot's)
    data = to_dict(go2)
    del data["robot"]
    assert from_dict(RunConfig, data).robot == go2.robot


def test_a_description_of_another_robot_is_refused():
    from quadtrack.robot.catalog import resolve_robot

    base = scenario_defaults("static")  # the default robot's description, named so
    with pytest.raises(ConfigError, match=r"robot\.name 'aliengo-kinova' differs from robot_model 'go2-z1'"):
        dataclasses.replace(base, robot_model="go2-z1")
    # a refinement of the named robot is its description still
    go2 = resolve_robot("go2-z1").description
    refined = dataclasses.replace(base, robot_model="go2-z1", robot=dataclasses.replace(go2, nominal_height=0.34))
    assert refined.robot.nominal_height == 0.34


def test_a_config_file_whose_robot_and_robot_model_disagree_exits_2_with_one_line(tmp_path, capsys):
    from quadtrack.cli.main import main

    data = to_dict(scenario_defaults("static"))  # robot: the default robot's description
    data["robot_model"] = "b1-z1"
    path = tmp_path / "config.json"
    path.write_text(json.dumps(data))
    assert main(["run", "--config", str(path), "--world", "kinematic", "--duration", "0.1",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.name 'aliengo-kinova'" in err[0] and "robot_model 'b1-z1'" in err[0], err
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_a_runs_file_holds_its_rates_and_safe_stop_limits(tmp_path):
    from quadtrack.sim.rates import Rates
    from quadtrack.sim.safe_stop_limits import SafeStopLimits

    config = dataclasses.replace(scenario_defaults("static"), rates=Rates(mpc_hz=50.0, physics_hz=2000.0),
                                 safe_stop=SafeStopLimits(tilt_limit=0.5))
    save_config(config, tmp_path / "c.json")
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["rates"]["mpc_hz"] == 50.0 and data["safe_stop"]["tilt_limit"] == 0.5
    again = load_config(tmp_path / "c.json")
    assert again == config and again.sim.timestep == 0.0005
