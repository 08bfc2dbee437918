"""The controller's description read from a compiled model (robot.model_reading): the built-in
robot's model gives back its description; mass properties against MuJoCo's own; one-line refusals."""

import dataclasses

import mujoco
import numpy as np
import pytest

from quadtrack.errors import ModelError
from quadtrack.locomotion.srb_model import SrbParams
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotNames
from quadtrack.robot.model_reading import read_description
from quadtrack.sim.scene import build_model

NAMES = RobotNames.builtin(6)
INTRINSICS = {k: getattr(RobotDescription().camera, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def read(model):
    return read_description(model, NAMES, RobotDescription(), camera_intrinsics=INTRINSICS)


def _close(a, b, atol):
    """Two dataclasses' numbers agree to atol (recursively)."""
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _close(getattr(a, f.name), getattr(b, f.name), atol)
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _close(x, y, atol)
    else:
        assert a == pytest.approx(b, rel=0, abs=atol), (a, b)


def test_legs_camera_and_limits_come_back_from_the_model(read):
    desc = RobotDescription()
    _close(read.leg, desc.leg, 1e-12)
    _close(read.camera, desc.camera, 1e-12)
    assert read.arm_inertial.torque_limits == desc.arm_inertial.torque_limits
    assert read.arm.mount_position == pytest.approx(desc.arm.mount_position, abs=1e-12)
    assert read.gripper.max_opening == pytest.approx(desc.gripper.max_opening, abs=1e-12)
    assert read.total_mass == pytest.approx(desc.total_mass, abs=1e-9)
    assert read.arm.ready_pose == desc.arm.ready_pose and read.nominal_height == desc.nominal_height


def test_arm_chain_from_the_model_is_the_dh_arm(read):
    dh, chain = ArmKinematics(RobotDescription().arm), ArmKinematics(read.arm)
    np.testing.assert_allclose(chain.lower, dh.lower, rtol=0, atol=1e-12)
    np.testing.assert_allclose(chain.upper, dh.upper, rtol=0, atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        for a, b in zip(chain.forward_jacobian(q), dh.forward_jacobian(q), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_mass_model_matches_mujoco_at_any_arm_pose(model, read):
    """Whole-robot CoM (the SRB's) and the trunk-plus-arm inertia about its CoM against MuJoCo's
    bodies at the same pose (the fingers at their reference)."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    legs = [model.joint(n).qposadr[0] for n in NAMES.leg_joints]
    arm = [model.joint(n).qposadr[0] for n in NAMES.arm_joints]
    base = model.body("base").id
    leg_bodies = {model.jnt_bodyid[model.joint(n).id] for n in NAMES.leg_joints}
    for _ in range(3):
        q_arm = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[:] = model.qpos0
        adr = model.jnt_qposadr[model.body_jntadr[base]]
        data.qpos[adr:adr + 7] = (0, 0, 0, 1, 0, 0, 0)
        data.qpos[legs] = RobotDescription().standing_leg_pose
        data.qpos[arm] = q_arm
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        srb, com = SrbParams.from_description(read, q_arm)
        np.testing.assert_allclose(com, data.subtree_com[base], rtol=0, atol=1e-12)
        assert srb.mass == pytest.approx(model.body_subtreemass[base], abs=1e-12)
        # trunk + arm: every robot body outside the legs' subtrees
        upper = []
        for b in range(model.nbody):
            a = b
            while a not in (0, base) and a not in leg_bodies:
                a = model.body_parentid[a]
            if a == base:
                upper.append(b)
        m = model.body_mass[upper]
        c = (m[:, None] * data.xipos[upper]).sum(0) / m.sum()
        inertia = np.zeros((3, 3))
        for b in upper:
            R, r = data.ximat[b].reshape(3, 3), data.xipos[b] - c
            inertia += R @ np.diag(model.body_inertia[b]) @ R.T
            inertia += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        np.testing.assert_allclose(np.asarray(srb.inertia), 0.5 * (inertia + inertia.T), rtol=0, atol=1e-12)


def test_srb_of_the_read_model_is_close_to_the_description(read):
    # the description lumps the fingers into the palm; the model has them where they are
    a, com_a = SrbParams.from_description(read)
    b, com_b = SrbParams.from_description(RobotDescription())
    assert a.mass == pytest.approx(b.mass, abs=1e-9)
    np.testing.assert_allclose(com_a, com_b, atol=5e-4)
    np.testing.assert_allclose(np.asarray(a.inertia), np.asarray(b.inertia), atol=1e-2)


def _refusal(model, match, **names):
    with pytest.raises(ModelError, match=match) as info:
        read_description(model, dataclasses.replace(NAMES, **names), RobotDescription())
    assert "\n" not in str(info.value)


def test_missing_parts_are_one_line_errors(model):
    _refusal(model, r"^leg FR thigh joint: the model has no joint 'nope'$",
             leg_joints=("FR_hip_joint", "nope", *NAMES.leg_joints[2:]))
    _refusal(model, r"^base body: the model has no body 'trunk'$", base_body="trunk")
    _refusal(model, r"^legs.RL.foot: the model has no geom, site or body 'RL_toe'$",
             foot_geoms=(*NAMES.foot_geoms[:3], "RL_toe"))
    _refusal(model, r"^legs.FL.foot: 'FR_foot' is not on the knee joint's link \(it is on body 'FR_calf'\)$",
             foot_geoms=("FR_foot", "FR_foot", "RR_foot", "RL_foot"))
    _refusal(model, r"^end effector site: the model has no site 'tool'$", end_effector_site="tool")


def test_robots_the_controller_cannot_model_are_refused(model):
    # legs in the wrong order: FL's joints for FR
    _refusal(model, r"^legs.FR: the hip joint at \[0.2399, 0.051, 0.0\] m in the body frame is not on the front right "
             r"\(x > 0, y < 0\); allowed: legs in the order FR, FL, RR, RL$",
             leg_joints=(*NAMES.leg_joints[3:6], *NAMES.leg_joints[0:3], *NAMES.leg_joints[6:]),
             foot_geoms=("FL_foot", "FR_foot", *NAMES.foot_geoms[2:]))
    _refusal(model, r"^legs.FR.foot: geom 'FR_calf_geom' is a capsule; allowed: a sphere",
             foot_geoms=("FR_calf_geom", *NAMES.foot_geoms[1:]))
    _refusal(model, r"^legs: joint 'FR_hip_joint' is given to more than one leg joint; allowed: 12 different joints$",
             leg_joints=("FR_hip_joint", *NAMES.leg_joints[:11]))
    with pytest.raises(ModelError, match=r"^arm: the model's arm has 5 joints; the ready and folded poses have 6 and"):
        read_description(model, RobotNames.builtin(5), RobotDescription())
