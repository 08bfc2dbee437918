"""A user's MJCF through its mapping file (robot.mapping), export of the built-in robot
(robot.mjcf_export) and the round trip: exported robot == built-in robot, to the bit."""

import dataclasses
import os
import re

import numpy as np
import pytest
import yaml

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from quadtrack.cli import main  # noqa: E402
from quadtrack.errors import ConfigError, ModelError  # noqa: E402
from quadtrack.robot.catalog import default_robot, resolve_robot  # noqa: E402
from quadtrack.robot.mapping import load_robot_file  # noqa: E402
from quadtrack.robot.mjcf_export import exact_xml, export_robot  # noqa: E402
from quadtrack.robot.model_reading import controller_description  # noqa: E402
from robot_files import edited_mapping  # noqa: E402


def _arrays(model) -> dict[str, np.ndarray]:
    return {k: getattr(model, k) for k in dir(model) if not k.startswith("_")
            and isinstance(getattr(model, k), np.ndarray)}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    xml, mapping = export_robot(default_robot(), out)
    return xml, mapping


def test_exact_xml_compiles_to_the_same_model_bit_for_bit():
    spec = default_robot().spec()
    a, b = _arrays(spec.compile()), _arrays(mujoco.MjModel.from_xml_string(exact_xml(spec)))
    assert a.keys() == b.keys()
    differ = [k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k], equal_nan=True)]
    assert differ == []
    # MuJoCo's own writer rounds (what exact_xml is for)
    plain = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert not np.array_equal(plain.body_pos, a["body_pos"])


def test_export_writes_an_mjcf_and_a_mapping_that_load_back_to_the_same_robot(exported):
    xml, path = exported
    assert xml.name == "aliengo-kinova.xml" and path.name == "aliengo-kinova.yaml"
    data = yaml.safe_load(path.read_text())
    assert data["mjcf"] == "aliengo-kinova.xml" and data["legs"]["RL"]["foot"] == "RL_foot"
    robot = resolve_robot(str(path))
    builtin = default_robot()
    # the controller's description: equal, field by field and number by number (named by its file)
    assert robot.description.name == str(path)
    assert robot.description == dataclasses.replace(controller_description(builtin), name=str(path))
    assert controller_description(robot, robot.description) == robot.description
    # the simulated robot: same bodies, joints, geoms, masses; the world's motors on the same joints
    a, b = builtin.spec().compile(), robot.spec().compile()
    for field in ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia", "jnt_axis",
                  "jnt_pos", "jnt_range", "dof_damping", "dof_armature", "dof_frictionloss", "geom_size", "geom_pos",
                  "geom_quat", "geom_friction", "cam_pos", "cam_quat", "cam_intrinsic"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    for name, motor in zip(builtin.names.leg_joints, robot.names.leg_motors, strict=True):
        assert b.actuator_trnid[b.actuator(motor).id, 0] == b.joint(name).id
        np.testing.assert_array_equal(b.actuator_ctrlrange[b.actuator(motor).id],
                                      a.actuator_ctrlrange[a.actuator(name.removesuffix("_joint") + "_motor").id])


def test_round_trip_run_gives_the_builtin_metrics(exported):
    """``quadtrack robot export`` then ``--robot DIR/aliengo-kinova.yaml``: the same run (short)."""
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.config import resolve
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    _, path = exported
    metrics = []
    for layer in ({}, {"robot_model": str(path)}):
        config = resolve([{"duration": 1.5, "settle": 0.5, **layer}], "line-0.3")
        log, _, outcome = run_dynamic(config)
        assert not outcome.fell
        metrics.append(compute_metrics(log, config.settle))
    a, b = metrics
    for key in ("ee_target_distance_mean_m", "ee_target_distance_final_m", "velocity_error_mean_mps",
                "velocity_error_final_mps", "roll_pitch_rms_rad", "target_in_view_fraction"):
        assert b[key] == pytest.approx(a[key], rel=0, abs=1e-6), key


def _set(keys, value):
    def edit(data):
        d = data
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return edit


@pytest.mark.parametrize("keys, value, match", [
    (("legs", "RR", "thigh"), "RR_thigh", "robot file .*: leg RR thigh joint: the model has no joint 'RR_thigh'"),
    (("legs", "FL", "foot"), "FL_toe", "robot file .*: legs.FL.foot: the model has no geom, site or body 'FL_toe'"),
    (("legs", "FL", "foot"), "FR_foot", "robot file .*: legs.FL.foot: 'FR_foot' is not on the knee joint's link"),
    (("legs", "RL", "foot"), "RL_calf_geom", "robot file .*: legs.RL.foot: geom 'RL_calf_geom' is a capsule"),
    (("base", "body"), "trunk", "robot file .*: base.body: the model has no body 'trunk'"),
    (("arm", "base_body"), "shoulder", "robot file .*: arm base body: the model has no body 'shoulder'"),
    (("camera", "name"), "head", "robot file .*: camera.name: the model has no camera 'head'"),
    (("arm", "ready_pose"), [0.0, 1.0], "robot file .*: arm: ready_pose has 2 values; the arm has 6 joints$"),
    (("legs", "RL", "knee"), "x", r"robot file .*: legs.RL.knee: Input should be 'forward' or 'backward', got 'x'"),
    (("legs", "RL", "kne"), "x", r"robot file .*: legs.RL.kne: unknown field; allowed: hip, thigh, calf, foot, knee"),
    (("nominal_height",), "0.4", "robot file .*: nominal_height: Input should be a valid number"),
])
def test_bad_mapping_exits_2_with_one_line_naming_it(tmp_path, exported, capsys, keys, value, match):
    path = edited_mapping(tmp_path, exported, _set(keys, value))
    assert main(["run", "line-0.3", "--robot", path, "--duration", "0.5", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    import re
    assert re.search(match, err), err


def test_mapping_errors_are_typed(tmp_path, exported):
    with pytest.raises(ConfigError, match="does not exist"):
        load_robot_file(tmp_path / "none.yaml")
    with pytest.raises(ModelError, match="leg RR calf joint: the model has no joint 'x'"):
        load_robot_file(edited_mapping(tmp_path, exported, _set(("legs", "RR", "calf"), "x")))


def test_an_end_effector_body_and_missing_imu_get_sites(tmp_path, exported):
    def edit(data):
        data["arm"].pop("end_effector_site")
        data["arm"]["end_effector_body"] = "gripper"
        data["base"].pop("imu_site")
        data["camera"].pop("third_person")
    robot = load_robot_file(edited_mapping(tmp_path, exported, edit))
    model = robot.spec().compile()
    assert model.site("quadtrack_end_effector").bodyid == model.body("gripper").id
    assert model.site("quadtrack_imu").bodyid == model.body("base").id
    assert model.camera("quadtrack_third_person").id >= 0
    # the built-in's end-effector site sits at the gripper body's origin: the same chain
    assert robot.description.arm == controller_description(default_robot()).arm


def test_export_command_writes_both_files(tmp_path, capsys):
    assert main(["robot", "export", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "aliengo-kinova.xml").is_file() and (tmp_path / "aliengo-kinova.yaml").is_file()
    assert "aliengo-kinova.yaml" in capsys.readouterr().out


def test_a_non_dh_arm_is_read_as_its_chain(tmp_path, exported):
    """Hinges off their body's origin and oblique axes (no DH table writes them), angles in degrees
    (the legs' ranges then mean other angles: only the arm is checked): the controller's chain
    equals MuJoCo's own kinematics of the file at any pose."""
    xml, path = exported
    text = xml.read_text()
    text = text.replace('<compiler angle="radian" />', '<compiler angle="degree" />')
    text = text.replace('<joint name="arm_joint3" range="0.33161255787892263 5.951572749300664"',
                        '<joint name="arm_joint3" pos="0.01 -0.02 0.03" range="19 341"')
    text = text.replace('<joint name="arm_joint4" ', '<joint name="arm_joint4" axis="0.6 0 0.8" pos="0 0.015 0" ')
    text = text.replace('axis="0 0 -1"', 'axis="0 0.6 -0.8"')  # arm_joint1's
    # the legs' ranges in degrees too (the standing pose must lie within them)
    text = re.sub(r'(<joint name="\w\w_\w+_joint" range=")([-\d.e]+) ([-\d.e]+)"',
                  lambda g: f'{g[1]}{np.degrees(float(g[2]))} {np.degrees(float(g[3]))}"', text)
    other = tmp_path / "other.xml"
    other.write_text(text)
    data = yaml.safe_load(path.read_text())
    data["mjcf"] = str(other)
    data["legs"]["torque_limits"] = [35.278, 35.278, 44.4]
    mapping = tmp_path / "other.yaml"
    mapping.write_text(yaml.safe_dump(data))
    robot = load_robot_file(mapping)
    from quadtrack.robot.arm_kinematics import ArmKinematics

    kin = ArmKinematics(robot.description.arm)
    assert kin.lower[2] == pytest.approx(np.radians(19), abs=1e-12)
    model = robot.spec().compile()
    d = mujoco.MjData(model)
    qadr = [model.joint(n).qposadr[0] for n in robot.names.arm_joints]
    site, base = model.site(robot.names.end_effector_site).id, model.body(robot.names.arm_base_body).id
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[qadr] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)  # the Jacobian's motion axes
        R_I_S = d.xmat[base].reshape(3, 3)
        p, R, J = kin.forward_jacobian(q)
        np.testing.assert_allclose(p, R_I_S.T @ (d.site_xpos[site] - d.xpos[base]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(R, R_I_S.T @ d.site_xmat[site].reshape(3, 3), rtol=0, atol=1e-12)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, d, jacp, jacr, site)
        dofs = [model.joint(n).dofadr[0] for n in robot.names.arm_joints]
        np.testing.assert_allclose(J[:3], R_I_S.T @ jacp[:, dofs], rtol=0, atol=1e-12)
        np.testing.assert_allclose(J[3:], R_I_S.T @ jacr[:, dofs], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["aliengo-kinova", "b1-z1", "go2-z1", "anymal-c-kinova"])
def test_every_builtin_robot_exports_to_itself(tmp_path, name):
    """Each catalog robot: the exported MJCF compiles to its model array for array, and the mapping
    gives the controller the same models (the template-only builder sizes aside)."""
    builtin = resolve_robot(name)
    xml, path = export_robot(builtin, tmp_path)
    a, b = _arrays(builtin.spec().compile()), _arrays(mujoco.MjModel.from_xml_path(str(xml)))
    assert [k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k], equal_nan=True)] == []
    mine, theirs = load_robot_file(path).description, controller_description(builtin)
    for field in ("arm", "legs", "camera", "mass_model", "nominal_height", "gripper", "total_mass"):
        assert getattr(mine, field) == getattr(theirs, field), field
    assert mine.arm_inertial.torque_limits == theirs.arm_inertial.torque_limits
