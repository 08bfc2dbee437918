"""The generated MuJoCo model agrees with the robot description and the controller's models."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadtrack.errors import ModelError
from quadtrack.geometry import camera_rotation_in_body
from quadtrack.mujoco_runtime import import_mujoco
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.camera_frames import R_OPENCV_MUJOCO, mujoco_from_opencv, opencv_from_mujoco
from quadtrack.robot.catalog import default_robot
from quadtrack.robot.description import LEG_NAMES, RobotDescription
from quadtrack.sim.scene import build_model, load_model_file, world_spec
from quadtrack.sim.world_config import WorldConfig

mujoco = import_mujoco()


@pytest.fixture(scope="module")
def desc() -> RobotDescription:
    return RobotDescription()


@pytest.fixture(scope="module")
def model(desc):
    return build_model(desc, WorldConfig())


def test_model_is_self_contained(desc):
    spec = world_spec(default_robot(), desc, WorldConfig())
    # The only file the model names is the texture generated in memory: nothing is read from disk.
    files = [t.file for t in spec.textures if t.file]
    assert files == list(spec.assets) and len(files) == 1
    assert all(isinstance(v, bytes) and v[:4] == b"\x89PNG" for v in spec.assets.values())
    assert spec.to_xml().count('file="') == 1


def test_total_and_link_masses_match_the_description(model, desc):
    robot_mass = model.body_subtreemass[model.body("base").id]
    assert robot_mass == pytest.approx(desc.total_mass, rel=0.01)
    mass = {model.body(i).name: model.body_mass[i] for i in range(model.nbody)}
    assert mass["base"] == pytest.approx(desc.base.mass, rel=0.01)
    for leg in LEG_NAMES:
        assert mass[f"{leg}_hip"] == pytest.approx(desc.leg.hip.mass, rel=0.01)
        assert mass[f"{leg}_thigh"] == pytest.approx(desc.leg.thigh.mass, rel=0.01)
        assert mass[f"{leg}_calf"] == pytest.approx(desc.leg.calf.mass, rel=0.01)
    assert mass["arm_base"] == pytest.approx(desc.arm_inertial.base_mass, rel=0.01)
    for i, m in enumerate(desc.arm_inertial.link_masses):
        assert mass[f"arm_link{i + 1}"] == pytest.approx(m, rel=0.01)
    gripper = mass["gripper"] + mass["finger_left"] + mass["finger_right"]
    assert gripper == pytest.approx(desc.gripper.mass, rel=0.01)
    arm_subtree = model.body_subtreemass[model.body("arm_base").id]
    assert arm_subtree == pytest.approx(4.4, rel=0.01)


def test_actuator_limits_match_the_description(model, desc):
    lim = {model.actuator(i).name: model.actuator_ctrlrange[i, 1] for i in range(model.nu)}
    assert lim["FR_hip_motor"] == pytest.approx(desc.leg.hip_joint.torque_limit)
    assert lim["RL_calf_motor"] == pytest.approx(desc.leg.calf_joint.torque_limit)
    for i, t in enumerate(desc.arm_inertial.torque_limits):
        assert lim[f"arm_joint{i + 1}_motor"] == pytest.approx(t)
    assert model.jnt_range[model.joint("FL_calf_joint").id] == pytest.approx([-2.775, -0.646])


def test_arm_forward_kinematics_matches_the_controller(model, desc):
    kin = ArmKinematics(desc.arm)
    data = mujoco.MjData(model)
    qadr = [model.joint(f"arm_joint{i + 1}").qposadr[0] for i in range(6)]
    site, base = model.site("end_effector").id, model.body("arm_base").id
    rng = np.random.default_rng(7)
    for _ in range(6):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        R_I_S = data.xmat[base].reshape(3, 3)
        p_S = R_I_S.T @ (data.site_xpos[site] - data.xpos[base])
        R_S_E = R_I_S.T @ data.site_xmat[site].reshape(3, 3)
        p_ref, R_ref = kin.forward(q)
        np.testing.assert_allclose(p_S, p_ref, atol=1e-6)
        np.testing.assert_allclose(R_S_E, R_ref, atol=1e-6)


def test_arm_joint_axes_carry_the_dh_sign(model, desc):
    for i, link in enumerate(desc.arm.links):
        np.testing.assert_allclose(model.jnt_axis[model.joint(f"arm_joint{i + 1}").id], [0, 0, link.sign])


def test_camera_frame_conversion_is_an_involution_and_flips_y_and_z():
    np.testing.assert_allclose(R_OPENCV_MUJOCO @ R_OPENCV_MUJOCO, np.eye(3))
    R = camera_rotation_in_body(0.3)
    np.testing.assert_allclose(opencv_from_mujoco(mujoco_from_opencv(R)), R)
    R_M = mujoco_from_opencv(R)
    # MuJoCo looks along its -z, which must be our optical axis; its y is up where ours is down.
    np.testing.assert_allclose(-R_M[:, 2], R[:, 2])
    np.testing.assert_allclose(-R_M[:, 1], R[:, 1])
    np.testing.assert_allclose(R_M[:, 0], R[:, 0])


def test_onboard_camera_pose_and_intrinsics(model, desc):
    data = mujoco.MjData(model)
    data.qpos[3:7] = (1, 0, 0, 0)
    mujoco.mj_forward(model, data)  # cameras are placed by mj_camlight, part of the forward pass
    cam = model.camera("onboard").id
    R_B_C = opencv_from_mujoco(data.cam_xmat[cam].reshape(3, 3))  # base has identity orientation
    np.testing.assert_allclose(R_B_C, camera_rotation_in_body(desc.camera.pitch_down), atol=1e-9)
    offset = data.cam_xpos[cam] - data.xpos[model.body("base").id]
    np.testing.assert_allclose(offset, desc.camera.mount_position, atol=1e-9)
    np.testing.assert_array_equal(model.cam_resolution[cam], [desc.camera.width, desc.camera.height])
    fx_px = model.cam_intrinsic[cam, 0] / (model.cam_sensorsize[cam, 0] / desc.camera.width)
    assert fx_px == pytest.approx(desc.camera.fx, rel=1e-6)


def test_missing_model_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_model_file(tmp_path / "no_such_robot.xml")


def test_malformed_model_file_is_a_model_error(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body name='x'><geom type='sphere'/></worldbod></mujoco>")
    with pytest.raises(ModelError, match="cannot load model file"):
        load_model_file(bad)


def test_other_model_file_loads(tmp_path):
    ok = tmp_path / "ball.xml"
    ok.write_text("<mujoco><worldbody><body><freejoint/><geom type='sphere' size='0.1'/></body>"
                  "</worldbody></mujoco>")
    assert load_model_file(ok).nbody == 2


def test_a_changed_description_changes_the_model(desc):
    heavier = dataclasses.replace(desc, base=dataclasses.replace(desc.base, mass=20.0))
    m = build_model(heavier, WorldConfig())
    assert m.body_mass[m.body("base").id] == pytest.approx(20.0)
