"""Scale to the robot (robot.scaling, experiments.controller_scaling): the reference robot keeps today's
values exactly, another robot's are dynamically similar, and the precedence derived < mapping < run."""

import math
import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.cli import main  # noqa: E402
from quadtrack.experiments.run.config import SCENARIO_FREE_TARGET, RunConfig, resolve, to_dict  # noqa: E402
from quadtrack.experiments.run.controller_scaling import SCALED, derived_layer  # noqa: E402
from quadtrack.robot.catalog import default_robot, resolve_robot  # noqa: E402
from quadtrack.robot.mjcf_export import export_robot  # noqa: E402
from quadtrack.robot.model_reading import controller_description  # noqa: E402
from quadtrack.robot.scaling import KINDS, Similarity, leg_length  # noqa: E402
from robot_files import edited_mapping  # noqa: E402

G = 9.81


def _get(data, path):
    for key in path.split("."):
        data = data[key]
    return data


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return export_robot(default_robot(), tmp_path_factory.mktemp("export"))


def test_the_reference_robot_gets_todays_values_exactly():
    defaults = to_dict(RunConfig(scenario="custom", target=SCENARIO_FREE_TARGET))
    layer = derived_layer(defaults, controller_description(default_robot()))
    for path, _ in SCALED:
        assert _get(layer, path) == _get(defaults, path), path
    for scenario in ("line-0.3", "grasp-static", "s-curve"):
        assert to_dict(resolve([{"robot_model": "aliengo-kinova"}], scenario)) == to_dict(resolve([{}], scenario))
    assert all(Similarity().factor(k) == 1.0 for k in KINDS)


def test_another_robot_is_dynamically_similar():
    b1 = controller_description(resolve_robot("b1-z1"))
    ref = controller_description(default_robot())
    s = Similarity.of(b1)
    assert s.length == pytest.approx((0.35 + 0.35) / 0.5, abs=1e-12)
    assert s.mass == pytest.approx(b1.mass_model.total_mass / ref.mass_model.total_mass, abs=1e-12)
    a, b = to_dict(resolve([{}], "line-0.3")), to_dict(resolve([{"robot_model": "b1-z1"}], "line-0.3"))
    # the same Froude number v^2 / (g L) for the speed caps, the same dimensionless gait frequency
    for path in ("locomotion.max_speed", "ibvs.law.max_body_speed", "behaviour.max_forward"):
        assert _get(b, path) ** 2 / (G * leg_length(b1)) == pytest.approx(_get(a, path) ** 2 / (G * leg_length(ref)))
    assert _get(b, "locomotion.gait.period") * math.sqrt(G / leg_length(b1)) == pytest.approx(
        _get(a, "locomotion.gait.period") * math.sqrt(G / leg_length(ref)))
    assert _get(b, "locomotion.swing_height") / leg_length(b1) == pytest.approx(0.08 / 0.5)
    assert _get(b, "locomotion.legs") == _get(a, "locomotion.legs")  # the feet's PD: tuned values (see module)
    assert _get(b, "locomotion.mpc.problem.f_max") == pytest.approx(400.0 * s.mass)
    assert _get(b, "locomotion.max_accel") == _get(a, "locomotion.max_accel")  # accelerations: g's scale


def test_precedence_derived_then_mapping_then_run(tmp_path, exported):
    def edit(data):
        data["controller"] = {"locomotion": {"swing_height": 0.05}, "behaviour": {"max_forward": 0.6}}
    path = edited_mapping(tmp_path, exported, edit)
    c = resolve([{"robot_model": path}], "line-0.3")
    assert c.locomotion.swing_height == 0.05 and c.behaviour.max_forward == 0.6
    assert c.locomotion.gait.period == 0.35  # derived (the reference robot's own)
    c = resolve([{"robot_model": path, "locomotion": {"swing_height": 0.07}}], "line-0.3")
    assert c.locomotion.swing_height == 0.07 and c.behaviour.max_forward == 0.6


def test_config_json_holds_the_resolved_values(tmp_path, exported, capsys):
    def edit(data):
        data["controller"] = {"locomotion": {"swing_height": 0.05}}
    path = edited_mapping(tmp_path, exported, edit)
    out = tmp_path / "run"
    assert main(["run", "line-0.3", "--robot", path, "--duration", "0.2", "--out", str(out), "--no-plots"]) == 0
    import json

    saved = json.loads((out / "config.json").read_text())
    assert saved["locomotion"]["swing_height"] == 0.05 and saved["robot_model"] == path
    assert resolve([saved]).locomotion.swing_height == 0.05  # and it reloads to the same run


def test_the_scenario_target_moves_with_the_ready_tool(tmp_path, exported):
    path = edited_mapping(tmp_path, exported, lambda d: d.update(nominal_height=0.45))
    c = resolve([{"robot_model": path}], "line-0.3")
    assert c.target["start"] == pytest.approx([1.3, 0.0, 0.62], abs=1e-9)  # 0.05 m higher, like the tool
    wp = {"waypoints": [[0.0, 1.0, 0.0, 0.5], [5.0, 2.0, 0.0, 0.5]]}
    assert resolve([{"robot_model": path, "target": wp}]).target == wp  # the user's own target is theirs


def test_a_controller_block_with_an_unknown_section_is_refused(tmp_path, exported, capsys):
    path = edited_mapping(tmp_path, exported, lambda d: d.update(controller={"gait": {"period": 0.3}}))
    assert main(["robot", "check", path]) == 2
    err = capsys.readouterr().err.strip()
    assert "controller.gait: unknown section; allowed: locomotion, ibvs, behaviour, arm, grasp_config" in err
    assert len(err.splitlines()) == 1


def test_a_config_layer_before_the_robot_still_wins(tmp_path, exported):
    """``--config FILE --robot X``: the file is the run's own configuration, over X's derived values."""
    def edit(data):
        data["controller"] = {"locomotion": {"swing_height": 0.05}}
    path = edited_mapping(tmp_path, exported, edit)
    c = resolve([{"locomotion": {"swing_height": 0.07}}, {"robot_model": path}], "line-0.3")
    assert c.locomotion.swing_height == 0.07
    c = resolve([{"locomotion": {"max_speed": 0.5}}, {"robot_model": "b1-z1"}], "line-0.3")
    assert c.locomotion.max_speed == 0.5 and c.locomotion.gait.period == pytest.approx(0.35 * math.sqrt(1.4))
