"""Each constant and convention a run depends on has one source (issue 20): gravity, the feature
layout, the rates, the fall judge, the target's start, the MPC status values, the feature sources.

Two kinds of check: behaviour (change the one source and everything that depends on it follows)
and the source text, read with ``ast`` (no second literal of the constant anywhere in ``src/``).
"""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from quadtrack.experiments.run.config import RATE_FIELDS, RunConfig, runner_config, to_dict
from quadtrack.geometry import GRAVITY
from quadtrack.sim.rates import Rates

SRC = Path(__file__).resolve().parents[1] / "src" / "quadtrack"


def _trees() -> dict[str, ast.AST]:
    return {str(p.relative_to(SRC)): ast.parse(p.read_text(), filename=str(p)) for p in sorted(SRC.rglob("*.py"))}


TREES = _trees()


def _numbers(tree: ast.AST) -> list[tuple[int, float]]:
    return [(n.lineno, n.value) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, float)]


def _places(predicate) -> list[str]:
    return [f"{name}:{line}" for name, tree in TREES.items() for line, v in _numbers(tree) if predicate(v)]


# --- gravity ----------------------------------------------------------------------------------------
def test_gravity_is_written_once_and_the_simulated_world_takes_it():
    # sim/sensor_models.py's G is the datasheets' unit g (9.80665 m/s^2 by definition), not the world's
    assert _places(lambda v: v in (9.81, 9.8, 9.80665)) == ["geometry.py:29", "sim/sensor_models.py:46"]
    pytest.importorskip("mujoco")
    from quadtrack.sim.scene import build_model

    np.testing.assert_array_equal(build_model().opt.gravity, [0.0, 0.0, -GRAVITY])


# --- the feature layout --------------------------------------------------------------------------
@pytest.mark.parametrize("detector", ["markers", "bbox"])
@pytest.mark.parametrize("side, drop", [(0.2, 0.15), (0.3, 0.1), (0.16, 0.25)])
def test_the_servos_virtual_points_take_the_layout_the_board_is_drawn_from(detector, side, drop):
    from quadtrack.experiments.run.controller_stack import build_controller
    from quadtrack.sim.target_scene import board_side
    from quadtrack.state import feature_layout

    base = RunConfig(scenario="static", detector=detector)
    sim = dataclasses.replace(base.sim, feature_side=side, feature_drop=drop, marker_side=min(0.08, side / 3))
    config = dataclasses.replace(base, sim=sim)
    offsets = build_controller(config.robot, config).virtual.offsets
    # the board's marker centres, or the corners of the board's face the bounding box outlines
    expected = feature_layout(side, drop) if detector == "markers" else feature_layout(board_side(sim), drop)
    np.testing.assert_array_equal(offsets, expected)


def test_the_kinematic_target_carries_the_servos_layout():
    from quadtrack.experiments.run import kinematic_run
    from quadtrack.sim.kinematic_world import KinematicWorld
    from quadtrack.sim.target_motion import motion_from_dict

    seen = []

    class Recording(KinematicWorld):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen.append(self.feature_offsets.copy())

    base = RunConfig(scenario="static", world="kinematic", duration=0.1, settle=0.0,
                     target={"start": [1.3, 0.0, 0.57], "segments": [{"duration": 1.0, "velocity": [0, 0, 0]}]})
    config = dataclasses.replace(base, sim=dataclasses.replace(base.sim, feature_side=0.3, marker_side=0.05))
    mp = pytest.MonkeyPatch()
    mp.setattr(kinematic_run, "KinematicWorld", Recording)
    try:
        kinematic_run.run_kinematic(config)
    finally:
        mp.undo()
    servo_layout = kinematic_run.build_controller(config.robot, config).virtual.offsets
    assert motion_from_dict(config.target).yaw == 0.0
    np.testing.assert_array_equal(seen[0], servo_layout)


# --- the rates ---------------------------------------------------------------------------------------
def _leaves(data, prefix=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*prefix, k))
    else:
        yield prefix


def test_a_runs_file_holds_each_rate_once_in_its_rates_block():
    paths = list(_leaves(to_dict(RunConfig(scenario="static"))))
    rate_like = [p for p in paths if p[-1].endswith(("_hz", "timestep"))]
    assert sorted(rate_like) == sorted(("rates", f.name) for f in dataclasses.fields(Rates))
    assert not any(p in paths for p in RATE_FIELDS)


def test_every_loop_takes_its_rate_from_the_rates_block():
    rates = Rates(physics_hz=2000.0, torque_hz=1000.0, estimator_hz=500.0, mpc_hz=50.0, servo_hz=20.0)
    config = RunConfig(scenario="static", rates=rates)
    assert config.sim.timestep == 1.0 / 2000.0
    assert config.locomotion.estimator.rate_hz == 500.0
    runner = runner_config(config)
    assert (runner.torque_rate_hz, runner.mpc_rate_hz, runner.servo_rate_hz) == (1000.0, 50.0, 20.0)
    assert runner.safe_stop is config.safe_stop and runner.fall is config.fall


def test_the_defaults_are_the_papers_rates_in_one_place():
    from quadtrack.locomotion.estimator import EstimatorConfig
    from quadtrack.sim.runner import RunnerConfig
    from quadtrack.sim.world_config import WorldConfig

    r, runner = Rates(), RunnerConfig()
    assert (r.physics_hz, r.torque_hz, r.estimator_hz, r.mpc_hz, r.servo_hz) == (1000.0, 500.0, 400.0, 100.0, 30.0)
    assert (runner.torque_rate_hz, runner.mpc_rate_hz, runner.servo_rate_hz) == (r.torque_hz, r.mpc_hz, r.servo_hz)
    assert WorldConfig().timestep == r.physics_dt and EstimatorConfig().rate_hz == r.estimator_hz
    # no loop's period written out anywhere else (1 / 30, 1.0 / 400.0 ...); sim/sensor_models.py's
    # one-frame camera latency and jitter are the camera's, a datasheet figure, not the servo's rate
    periods = []
    for name, tree in TREES.items():
        if name == "sim/sensor_models.py":
            continue
        for n in ast.walk(tree):
            if (isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div) and isinstance(n.right, ast.Constant)
                    and n.right.value in (30, 30.0, 400, 400.0, 100, 100.0, 500, 500.0)
                    and isinstance(n.left, ast.Constant) and n.left.value == 1):
                periods.append(f"{name}:{n.lineno}")
    assert periods == [], periods


@pytest.mark.parametrize("layer, field", [
    ({"sim": {"timestep": 0.002}}, "rates.physics_hz"),
    ({"locomotion": {"estimator": {"rate_hz": 200.0}}}, "rates.estimator_hz"),
    ({"control_rate": 60.0}, "rates.servo_hz"),
    ({"arm_rate": 1000.0}, "rates.torque_hz"),
])
def test_a_rate_given_outside_the_block_is_refused_naming_its_home(layer, field):
    from quadtrack.errors import ConfigError
    from quadtrack.experiments.run.config import resolve

    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        resolve([layer], "static")


def test_the_fault_campaigns_servo_period_is_the_rates():
    from quadtrack.experiments.campaigns.fault_campaign import SERVO_DT

    assert SERVO_DT == Rates().servo_dt


# --- the fall judge ----------------------------------------------------------------------------------
def test_a_fall_is_judged_only_by_sim_fall():
    """No base height compared with a number outside ``sim.fall`` (a fixed 0.15 m once sat in two
    modules beside the robot-relative rule)."""
    hits = []
    for name, tree in TREES.items():
        if name == "sim/fall.py":
            continue
        for n in ast.walk(tree):
            if isinstance(n, ast.Compare):
                sides = [n.left, *n.comparators]
                height = any(isinstance(x, ast.Subscript) and "base_position()" in ast.unparse(x) for x in sides)
                if height and any(isinstance(x, ast.Constant) for x in sides):
                    hits.append(f"{name}:{n.lineno}: {ast.unparse(n)}")
    assert hits == [], hits


def test_fallen_now_is_the_rule_on_the_ground_truth():
    from quadtrack.sim.fall import FallRule, fallen_now

    class Truth:
        def __init__(self, z, tilt):
            self.z, self.tilt = z, tilt

        def base_position(self):
            return np.array([0.0, 0.0, self.z])

        def base_rotation(self):
            c, s = math.cos(self.tilt), math.sin(self.tilt)
            return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])

    rule = FallRule()
    low = rule.min_height(0.4)
    assert not fallen_now(Truth(low + 1e-6, 0.0), 0.4, rule)
    assert fallen_now(Truth(low - 1e-6, 0.0), 0.4, rule)
    assert fallen_now(Truth(0.4, rule.max_tilt + 1e-6), 0.4, rule)
    assert not fallen_now(Truth(0.4, rule.max_tilt - 1e-6), 0.4, rule)


# --- the target's start, the MPC status, the feature sources --------------------------------------
def test_the_target_start_is_written_once():
    from quadtrack.experiments.run import scenarios
    from quadtrack.sim import scene

    assert scenarios.TARGET_START is scene.TARGET_START
    tuples = [f"{name}:{n.lineno}" for name, tree in TREES.items() for n in ast.walk(tree)
              if isinstance(n, ast.Tuple) and len(n.elts) == 3
              and all(isinstance(e, ast.Constant) for e in n.elts)
              and [e.value for e in n.elts] == list(scene.TARGET_START)]
    assert tuples == ["sim/scene.py:23"], tuples


def test_the_mpc_status_is_never_compared_as_a_literal():
    from quadtrack.locomotion.mpc import STATUS_OK

    hits = [f"{name}:{n.lineno}" for name, tree in TREES.items() for n in ast.walk(tree)
            if isinstance(n, ast.Compare)
            and any(isinstance(c, ast.Constant) and c.value == STATUS_OK for c in [n.left, *n.comparators])]
    assert hits == [], hits


def test_the_feature_sources_are_one_tuple():
    from quadtrack.experiments.run.config import FEATURES
    from quadtrack.sim.servo_loop import FEATURE_SOURCES

    assert FEATURES is FEATURE_SOURCES


# --- one benchmark home ------------------------------------------------------------------------------
def test_every_benchmark_lives_in_quadtrack_bench_and_is_a_bench_subcommand():
    from quadtrack.cli.main import BENCH_CAMPAIGNS, BENCHES

    root = SRC.parents[1]
    assert not list(root.glob("benchmarks/*.py")), "benchmark code goes to src/quadtrack/bench, results to docs/bench"
    registered = {module for module, _ in (*BENCHES.values(), *BENCH_CAMPAIGNS.values())}
    modules = {f"quadtrack.bench.{p.stem}" for p in (SRC / "bench").glob("*.py") if p.stem != "__main__"}
    assert modules == registered


def test_a_bench_campaigns_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    import runpy

    # `python -m quadtrack.bench NAME` is `quadtrack bench NAME`: same parser, same one-line refusal
    monkeypatch.setattr("sys.argv", ["quadtrack.bench", "menagerie", "--menagerie", str(tmp_path / "none"),
                                     "--out", str(tmp_path)])
    with pytest.raises(SystemExit) as exit_:
        runpy.run_module("quadtrack.bench", run_name="__main__")
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"quadtrack: error: --menagerie: {tmp_path / 'none'} is not a folder"]


# --- formulas written once ---------------------------------------------------------------------------
def _code(tree: ast.AST) -> str:
    """A module's code, normalised by ``ast.unparse``, without its docstrings (which may restate a
    formula in words)."""
    tree = ast.parse(ast.unparse(tree))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            body[0] = ast.Pass()
    return ast.unparse(tree)


CODE = {name: _code(tree) for name, tree in TREES.items()}


def _written_in(pattern: str) -> list[str]:
    import re

    return sorted(name for name, code in CODE.items() if re.search(pattern, code))


@pytest.mark.parametrize("formula, pattern, home", [
    # eq:ho's L = (1/m) sum (I - s s^T) / r_i, summed with the 1/(r_i m) weight
    ("interaction matrix", r"/ \(r\[i\] \* m\)", "vision/spherical_features.py"),
    # a row of the Hamilton product
    ("quaternion product", r"w \* \w+(\[\d\])? - x \* \w+(\[\d\])? - y \* \w+(\[\d\])? - z \* \w+", "geometry.py"),
    # R(q)^T e_z, the third row of the rotation of a quaternion
    ("gravity direction", r"1(\.0)? - 2(\.0)? \* \(x \* x \+ y \* y\)", "geometry.py"),
    # Rodrigues' (1 - cos) term, matrix or vector form
    ("Rodrigues", r"1(\.0)? - (math\.|np\.)?cos\(|1(\.0)? - c(?![\w.])", "geometry.py"),
    # a DH link's fixed part Tz(d) Tx(a) Rx(alpha)
    ("DH fixed part", r"rot_x\(\w+\.alpha\)", "robot/arm_description.py"),
    # a front-right leg's vector for another leg: y mirrored, x where the link flips
    ("leg mirror", r"-sy \* \w+", "robot/leg_chain.py"),
    # the MPC's inputs checked finite
    ("MPC input finiteness", r"np\.isfinite\(feet\[", "locomotion/mpc_kernels.py"),
    # the MPC's free response: gravity's drop of p_z after k + 1 steps (the prediction adds the inputs' part)
    ("MPC free response", r"\(k \+ 1\) \* \(k \+ 1\) \* h|-= x\[12\]", "locomotion/mpc_kernels.py"),
])
def test_each_formula_is_written_in_one_module(formula, pattern, home):
    import re

    assert _written_in(pattern) == [home], formula
    assert len(re.findall(pattern, CODE[home])) == 1, f"{formula} twice in {home}"


def test_the_servos_interaction_matrix_is_the_vision_layers():
    """The virtual camera's ``L_t`` is ``spherical_features.interaction_matrix`` of its points, to
    the last bit (one implementation, eq:ho), and so is its ``h_t``'s ray mean."""
    from quadtrack.geometry import euler_zyx_to_matrix
    from quadtrack.robot.arm_kinematics import ArmKinematics
    from quadtrack.robot.description import RobotDescription
    from quadtrack.servo.virtual_camera import VirtualCamera
    from quadtrack.vision.spherical_features import interaction_matrix, point_features

    desc = RobotDescription()
    camera = VirtualCamera(ArmKinematics(desc.arm), desc.camera)
    f = camera.features(np.asarray(desc.arm.ready_pose) + 0.1, euler_zyx_to_matrix(0.3, 0.08, -0.06))
    np.testing.assert_array_equal(f.L_t, interaction_matrix(f.Q_prime))
    np.testing.assert_array_equal(f.h_t, point_features(np.ascontiguousarray(f.Q_prime))[0])


def test_the_attitude_filter_turns_by_the_geometry_quaternion_product():
    from quadtrack.geometry import quat_multiply
    from quadtrack.locomotion.attitude_filter import mahony_step

    q = np.array([0.9, 0.1, -0.2, 0.3])
    q /= np.linalg.norm(q)
    gyro, dt = np.array([0.4, -0.3, 0.8]), 0.0025
    out, _, _ = mahony_step(q, np.zeros(3), gyro, np.zeros(3), dt, 0.0, 0.0, 0.3)  # no correction
    th = np.linalg.norm(gyro) * dt
    dq = np.array([math.cos(th / 2), *(math.sin(th / 2) * gyro / np.linalg.norm(gyro))])
    expected = quat_multiply(q, dq)
    np.testing.assert_allclose(out, expected / np.linalg.norm(expected), rtol=0, atol=1e-15)


def test_rodrigues_applied_to_a_vector_is_the_matrix_times_it():
    from quadtrack.geometry import axis_rotation_into, exp_so3, rotate_about_axis

    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        angle, v = rng.uniform(-3, 3), rng.normal(size=3)
        R = np.empty((3, 3))
        axis_rotation_into(a, math.cos(angle), math.sin(angle), R)
        np.testing.assert_allclose(np.array(rotate_about_axis(a, math.cos(angle), math.sin(angle), v)), R @ v,
                                   atol=1e-14)
        np.testing.assert_allclose(exp_so3(angle * a), R, atol=1e-14)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)


def test_the_fault_campaigns_standing_height_is_the_robots():
    from quadtrack.experiments.campaigns import fault_campaign as fc

    def result(height: float, nominal: float) -> fc.Result:
        return fc.Result({}, {}, {"final_base_height_m": height, "final_tilt_rad": 0.0}, nominal)

    for nominal in (0.27, 0.40, 0.55):  # a Go2-, Aliengo- and B1-class robot
        assert fc._standing(result(fc.STANDING_FRACTION * nominal * (1 + 1e-9), nominal))
        assert not fc._standing(result(fc.STANDING_FRACTION * nominal * (1 - 1e-9), nominal))
    assert not [n for n in ast.walk(TREES["experiments/campaigns/fault_campaign.py"])
                if isinstance(n, ast.Assign) and any("HEIGHT" in ast.unparse(t) for t in n.targets)]
