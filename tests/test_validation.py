"""Bad input never crashes: random malformed target files, configs and command-line values always give
exit status 2 and one line naming the field, no traceback and no output folder; valid configs round-trip."""

import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadtrack.cli import main
from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import (
    MAX_DURATION,
    RunConfig,
    load_config,
    resolve,
    save_config,
    scenario_defaults,
    to_dict,
)
from quadtrack.experiments.run.scenarios import SCENARIOS
from quadtrack.sim.target_motion import TargetMotion, load_motion, motion_from_dict
from quadtrack.validation import MAX_SEED, read_data_file

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_leaf = st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats() | st.text(max_size=8)
json_tree = st.recursive(json_leaf, lambda inner: st.lists(inner, max_size=4)
                         | st.dictionaries(st.sampled_from(["start", "segments", "waypoints", "duration", "velocity",
                                                            "acceleration", "max_speed", "x"]) | st.text(max_size=4),
                                           inner, max_size=4), max_leaves=20)


def run_cli(argv: list[str]) -> tuple[int, str]:
    """``quadtrack ARGV`` in this process: (exit status, stderr).  An exception escaping ``main`` (a
    traceback for the user) fails the calling test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue()


def assert_refused(argv: list[str], out: Path, *names: str) -> str:
    """Exit 2, one line on stderr naming one of ``names``, and nothing written at or beside ``out``."""
    rc, err = run_cli([*argv, "--out", str(out)])
    assert rc == 2, (argv, err)
    assert err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err, err
    assert not names or any(n in err for n in names), (names, err)
    assert not out.exists() and not list(out.parent.glob(f".{out.name}.*")), list(out.parent.iterdir())
    return err


# -- target files ------------------------------------------------------------------------------------

def _motion_or_one_line_error(path: Path) -> None:
    try:
        motion = load_motion(path)
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert isinstance(motion, TargetMotion)
    for t in (0.0, 1.0, 1e3):
        assert np.all(np.isfinite(motion.position(t))) and np.all(np.isfinite(motion.velocity(t)))


@SETTINGS
@given(data=json_tree, suffix=st.sampled_from([".json", ".yaml"]))
def test_any_parsed_tree_is_a_motion_or_a_one_line_error(data, suffix):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"t{suffix}"
        path.write_text(json.dumps(data) if suffix == ".json" else _yaml(data))
        _motion_or_one_line_error(path)


def _yaml(data) -> str:
    import yaml

    return yaml.safe_dump(data)


@SETTINGS
@given(raw=st.binary(max_size=200) | st.text(max_size=200).map(str.encode), suffix=st.sampled_from([".json", ".yml"]))
def test_any_bytes_are_a_motion_or_a_one_line_error(raw, suffix):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"t{suffix}"
        path.write_bytes(raw)
        _motion_or_one_line_error(path)


_VALID_SEGMENT = {"duration": 5, "velocity": [0.2, 0, 0]}
_BAD_VALUES = st.sampled_from(["0.2", None, True, [], {}, float("nan"), float("inf"), -1, 1e300, [1, 2]])


@SETTINGS
@given(field=st.sampled_from(["start", "duration", "velocity", "velocity[0]", "start[2]", "spin"]),
       value=_BAD_VALUES)
def test_a_malformed_target_file_is_refused_by_the_cli(field, value):
    spec = json.loads(json.dumps({"start": [1.3, 0.0, 0.57], "segments": [_VALID_SEGMENT]}))
    seg = spec["segments"][0]
    if field in ("duration", "velocity", "spin"):
        seg[field] = value
    elif field == "start":
        spec["start"] = value
    elif field == "velocity[0]":
        seg["velocity"][0] = value
    else:
        spec["start"][2] = value
    if field in ("start[2]", "velocity[0]") and value == -1:
        return  # a target below the ground plane, moving backwards: not malformed
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "t.json"
        target.write_text(json.dumps(spec, allow_nan=True))
        assert_refused(["run", "--target", str(target), "--world", "kinematic"], Path(tmp) / "out",
                       field.split("[")[0])


def test_hostile_files_are_refused(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    deep_yaml = tmp_path / "deep.yaml"
    deep_yaml.write_text("a: " + "{b: " * 100_000 + "1" + "}" * 100_000)
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text('a: &a ["x","x","x","x","x","x","x","x","x"]\n' + "".join(
        f"{n}: &{n} [{', '.join(['*' + p] * 9)}]\n" for p, n in zip("abcdefgh", "bcdefghi", strict=True)))
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(bytes(range(256)) * 8)
    date = tmp_path / "date.yaml"
    date.write_text("start: 2026-01-01\nsegments: []\n")
    for path, match in ((deep, "nested"), (deep_yaml, "nested"), (bomb, "alias bomb"), (binary, "binary"),
                        (date, "date"), (tmp_path / "missing.json", "cannot read"), (tmp_path, "cannot read")):
        with pytest.raises(ConfigError, match=match):
            read_data_file(path, "target file")
        assert_refused(["run", "--target", str(path)], tmp_path / "out", str(path))
        assert_refused(["run", "static", "--config", str(path)], tmp_path / "out", str(path))


# -- configs -----------------------------------------------------------------------------------------

def _leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _leaves(v, (*path, i))
    else:
        yield path, x


def _dotted(path) -> str:
    return "config" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


DEFAULT = to_dict(scenario_defaults("line-0.3"))
LEAVES = [(p, v) for p, v in _leaves(DEFAULT) if v is not None and not isinstance(v, str)]


def _wrong_type(value):
    """Values that are never of ``value``'s type in strict mode."""
    if isinstance(value, bool):
        return st.sampled_from([0, 1, "true", [True], {"x": 1}])
    if isinstance(value, int):
        return st.sampled_from([0.5, "3", True, [1], {}])
    return st.sampled_from(["1.0", True, [1.0], {"x": 1.0}, None, float("nan"), float("inf")])


@SETTINGS
@given(data=st.data())
def test_a_wrong_type_anywhere_in_a_config_names_its_field(data):
    path, value = data.draw(st.sampled_from(LEAVES))
    bad = data.draw(_wrong_type(value))
    if bad is None and path[-1] in ("lower", "upper", "max_speed", "k_capture"):
        return  # optional fields
    config = json.loads(json.dumps(DEFAULT))
    node = config
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = bad
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "c.json"
        cfg.write_text(json.dumps(config, allow_nan=True))
        err = assert_refused(["run", "--config", str(cfg)], Path(tmp) / "out")
    # the field itself, or (a domain check of its dataclass) the field's parent
    assert _dotted(path) in err or _dotted(path[:-1]) + ":" in err, (path, bad, err)


@pytest.mark.parametrize("partial, names", [
    ({"seed": "3"}, "config.seed"),
    ({"seed": -5}, "seed"),
    ({"sim": {"noise": {"pixel": "a"}}}, "config.sim.noise.pixel"),
    ({"sim": {"noise": {"pixel": -1}}}, "noise pixel"),
    ({"sim": {"nose": {}}}, "config.sim.nose: unknown field; allowed: timestep"),
    ({"duration": 1e999}, "config.duration"),
    ({"duration": 0.001}, "duration"),
    ({"ibvs": {"sto": {"k1": True}}}, "config.ibvs.sto.k1"),
    ({"robot": {"arm": {"ready_pose": [1, 2]}}}, "ready_pose"),
    ({"target": {"start": [1, 2], "segments": [_VALID_SEGMENT]}}, "config.target.start"),
    ({"world": "kinematic", "video": True}, "--video"),
    ({"world": "kinematic", "sim": {"camera_timing": {"latency": 0.05}}}, "--latency"),
    ({"scenario": 3}, "scenario"),
    ({"sim": {"timestep": 1e-9}}, "timestep"),
    ({"sim": {"marker_texture_px": 10**9}}, "marker_texture_px"),
    ({"sim": {"third_person_size": [10**6, 480]}}, "third_person_size"),
    ({"robot": {"camera": {"width": 10**6}}}, "image size"),
    ({"arm_rate": 1e12}, "arm_rate"),
    ({"rates": {"physics_hz": 1e6}}, "rates.physics_hz"),
    ({"rates": {"servo_hz": 0.0}}, "rates.servo_hz"),
    ({"safe_stop": {"tilt_limit": 2.0}}, "safe_stop.tilt_limit"),
    ({"seed": 10**30}, "seed"),
    ({"duration": 10**400}, "duration"),
    ({"robot": {"arm_inertial": {"link_radii": [0.045, 1e300, 0.035, 0.035, 0.03, 0.022]}}},
     "config.robot.arm_inertial.link_radii[1]: 1e+300 is too large"),
    ({"ibvs": {"sto": {"k1": 10**400}}}, "ibvs.sto.k1 is an integer of 401 digits"),
])
def test_partial_configs_with_a_bad_field(partial, names, tmp_path):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps(partial))
    assert_refused(["run", "line-0.3", "--config", str(cfg)], tmp_path / "out", names)


def test_a_custom_run_needs_a_target(tmp_path):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"scenario": "custom", "seed": 2}))
    assert_refused(["run", "--config", str(cfg)], tmp_path / "out", "needs a target motion")
    cfg.write_text(json.dumps({"scenario": "mine", "seed": 2}))
    assert_refused(["run", "--config", str(cfg)], tmp_path / "out", "unknown scenario 'mine'")


def test_a_partial_config_overrides_the_scenarios_defaults(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("scenario: s-curve\nseed: 7\nsim: {noise: {pixel: 2.0}}\nibvs: {sto: {k1: 12}}\n")
    config = load_config(cfg)
    expected = scenario_defaults("s-curve")
    assert config.seed == 7 and config.sim.noise.pixel == 2.0 and config.ibvs.sto.k1 == 12.0
    assert config.target == expected.target and config.duration == expected.duration
    assert config.ibvs.sto.k2 == expected.ibvs.sto.k2 and config.robot == expected.robot
    # a duration without a settle time brings the default settle down to half the duration
    assert resolve([{"duration": 5.0}], "static").settle == 2.5
    assert resolve([{"duration": 5.0, "settle": 1.0}], "static").settle == 1.0


segment = st.fixed_dictionaries({"duration": st.floats(0.1, 100)}, optional={}).flatmap(
    lambda d: st.one_of(
        st.fixed_dictionaries({"duration": st.just(d["duration"]),
                               "velocity": st.lists(st.floats(-1, 1), min_size=3, max_size=3)}),
        st.fixed_dictionaries({"duration": st.just(d["duration"]),
                               "acceleration": st.lists(st.floats(-1, 1), min_size=3, max_size=3)},
                              optional={"max_speed": st.floats(0, 2)})))
target = st.fixed_dictionaries({"start": st.lists(st.floats(-5, 5), min_size=3, max_size=3),
                                "segments": st.lists(segment, min_size=1, max_size=4)})


@SETTINGS
@given(scenario=st.sampled_from([s for s in SCENARIOS if not SCENARIOS[s].grasp]),
       world=st.sampled_from(["dynamic", "kinematic"]), seed=st.integers(0, MAX_SEED),
       duration=st.floats(1.0, MAX_DURATION), settle_fraction=st.floats(0, 0.99),
       pixel=st.floats(0, 20), k1=st.floats(0.1, 100), motion=st.none() | target)
def test_valid_configs_round_trip_through_json(scenario, world, seed, duration, settle_fraction, pixel, k1, motion):
    layer = {"world": world, "seed": seed, "duration": duration, "settle": settle_fraction * duration,
             "sim": {"noise": {"pixel": pixel}}, "kinematic": {"pixel_noise": pixel}, "ibvs": {"sto": {"k1": k1}}}
    if motion is not None:
        layer["target"] = motion
    config = resolve([layer], scenario)
    assert config.seed == seed and config.duration == duration and config.ibvs.sto.k1 == k1
    with tempfile.TemporaryDirectory() as tmp:
        save_config(config, Path(tmp) / "config.json")
        assert load_config(Path(tmp) / "config.json") == config
    again = motion_from_dict(config.target).to_dict()
    assert motion_from_dict(again).to_dict() == again


def test_the_default_configs_are_unchanged_by_validation():
    """Validation is I/O only: what it builds equals the dataclasses' own defaults."""
    for name, sc in SCENARIOS.items():
        assert resolve([], name) == RunConfig(scenario=name, duration=sc.duration, target=sc.motion.to_dict(),
                                              grasp=sc.grasp)


# -- command-line values -----------------------------------------------------------------------------

def _bad_float(allowed_low: float, allowed_high: float):
    return st.sampled_from(["nan", "inf", "-inf", "x", "", "1e999"]) | st.floats(allow_nan=False).filter(
        lambda v: not allowed_low <= v <= allowed_high).map(repr)


@SETTINGS
@given(option=st.sampled_from(["--duration", "--settle", "--latency", "--drop", "--pixel-noise", "--seed"]),
       data=st.data())
def test_bad_run_options_are_one_line_errors(option, data):
    limits = {"--duration": (1 / 30, MAX_DURATION), "--settle": (0, 19.99), "--latency": (0, math.inf),
              "--drop": (0, 0.999), "--pixel-noise": (0, math.inf)}
    if option == "--seed":
        value = data.draw(st.integers().filter(lambda s: not 0 <= s <= MAX_SEED).map(str)
                          | st.sampled_from(["1.5", "x", "nan"]))
    else:
        value = data.draw(_bad_float(*limits[option]))
    with tempfile.TemporaryDirectory() as tmp:
        assert_refused(["run", "static", f"{option}={value}"], Path(tmp) / "out", option.lstrip("-").split("-")[0])


@SETTINGS
@given(option=st.sampled_from(["--trials", "--workers", "--seed", "--offset", "--duration", "--settle"]),
       value=st.sampled_from(["-1", "0", "nan", "inf", "1e9", "x", "-0.5", "99999999999"]))
def test_bad_sweep_options_are_one_line_errors(option, value):
    if (option, value) in (("--seed", "0"), ("--offset", "0"), ("--settle", "0")):
        return  # allowed
    with tempfile.TemporaryDirectory() as tmp:
        assert_refused(["sweep", "static", "--world", "kinematic", f"{option}={value}"], Path(tmp) / "out",
                       option.lstrip("-"))


@pytest.mark.parametrize("argv, names", [
    (["run", "static", "--duration", "0.001"], "duration"),
    (["run", "zigzag"], "zigzag"),
    (["run", "static", "--world", "moon"], "--world"),
    (["run", "static", "--bogus"], "--bogus"),
    (["run", "grasp-static", "--world", "kinematic"], "grasp"),
    (["run", "static", "--world", "kinematic", "--latency", "0.05"], "--latency"),
    (["run", "static", "--world", "kinematic", "--drop", "0.1"], "--drop"),
    (["run", "static", "--world", "kinematic", "--video"], "--video"),
    (["run", "static", "--world", "kinematic", "--detector", "bbox"], "--detector"),
    (["sweep", "grasp-0.1", "--world", "kinematic"], "grasp"),
    (["sweep", "static", "--seed", str(MAX_SEED), "--trials", "2"], "--seed"),
    (["bogus"], "bogus"),
    (["run", "static", "--observer", "none", "--compare-baseline"], "--compare-baseline"),
    (["run", "static", "--no-plots", "--compare-baseline"], "--compare-baseline"),
    (["walk", "--duration", "inf"], "--duration"),
    (["walk", "--vx", "10"], "--vx"),
    (["walk", "--push-time", "-1"], "--push-time"),
    (["view", "static", "--time", "nan"], "--time"),
    (["bench", "observer", "--rate", "nan"], "--rate"),
    (["bench", "sim", "--steps", "0"], "--steps"),
])
def test_bad_commands_are_one_line_errors(argv, names, tmp_path):
    assert_refused(argv, tmp_path / "out", names)


@pytest.mark.parametrize("option, name, match", [
    ("--out", "x.jpg", "ending in .png"), ("--out", "/proc/x/y.png", "cannot create"),
    ("--video", "afile/v.mp4", "not a folder"), ("--video", "v.avi", "ending in .mp4"),
])
def test_view_output_files_are_checked_before_rendering(option, name, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    rc, err = run_cli(["view", "static", option, name])
    assert rc == 2 and match in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_out_must_be_a_writable_new_or_empty_folder(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    for command in (["run", "static", "--world", "kinematic"], ["sweep", "static", "--world", "kinematic"],
                    ["walk"], ["faults"]):
        rc, err = run_cli([*command, "--out", str(afile)])
        assert rc == 2 and "not a folder" in err and err.count("\n") == 1
        rc, err = run_cli([*command, "--out", "/proc/x"])
        assert rc == 2 and "/proc/x" in err and err.count("\n") == 1
    assert afile.read_text() == "keep"
    full = tmp_path / "full"
    full.mkdir()
    (full / "old.txt").write_text("old")
    rc, err = run_cli(["run", "static", "--world", "kinematic", "--out", str(full)])
    assert rc == 2 and "--overwrite" in err and (full / "old.txt").exists()
    assert run_cli(["run", "static", "--world", "kinematic", "--duration", "1", "--no-plots", "--out", str(full),
                    "--overwrite"])[0] == 0
    assert not (full / "old.txt").exists()
    assert json.loads((full / "metrics.json").read_text())["status"] == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "full"]  # no temporary folder left
