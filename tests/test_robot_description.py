"""Robot description: physical parameters, validation, derived mass properties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.errors import ConfigError, ModelError
from quadtrack.experiments.run.scenarios import get_scenario
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import (
    LEG_NAMES,
    ArmDescription,
    ArmInertialDescription,
    BaseDescription,
    DHLink,
    GripperDescription,
    JointActuation,
    LegDescription,
    LinkInertial,
    RobotDescription,
)
from quadtrack.robot.mass_properties import (
    arm_inertia_about_base_com,
    arm_inertia_in_body,
    arm_link_inertials,
    composite_inertia,
)


def test_masses_add_up():
    d = RobotDescription()
    assert d.arm_inertial.mass + d.gripper.mass == pytest.approx(4.4, abs=1e-9)  # the paper's arm mass
    legs = 4 * (1.993 + 0.639 + 0.267)
    assert d.total_mass == pytest.approx(13.04 + legs + 4.4, abs=1e-9)


def test_base_inertia_is_smallest_about_the_long_axis():
    b = BaseDescription()
    assert b.size[0] > b.size[1] and b.size[0] > b.size[2]
    assert b.inertia[0] < b.inertia[1] < b.inertia[2]


def test_leg_order_and_hips_are_mirrored():
    leg = LegDescription()
    assert LEG_NAMES == ("FR", "FL", "RR", "RL")
    hips = np.array([leg.hip_position(k) for k in range(4)])
    np.testing.assert_allclose(hips, [[0.2399, -0.051, 0], [0.2399, 0.051, 0], [-0.2399, -0.051, 0],
                                      [-0.2399, 0.051, 0]])


@pytest.mark.parametrize("height", [0.30, 0.40, 0.45])
def test_standing_pose_puts_the_foot_below_the_thigh_joint_at_the_height(height):
    leg = LegDescription()
    _, thigh, calf = leg.standing_pose(height)
    # Sagittal-plane FK: thigh angle about y swings the knee backwards (Ry applied to -z).
    knee = leg.thigh_length * np.array([-math.sin(thigh), -math.cos(thigh)])
    foot = knee + leg.calf_length * np.array([-math.sin(thigh + calf), -math.cos(thigh + calf)])
    assert foot[0] == pytest.approx(0.0, abs=1e-12)
    assert -foot[1] + leg.foot_radius == pytest.approx(height, abs=1e-12)
    assert leg.calf_joint.lower <= calf <= leg.calf_joint.upper


def test_standing_leg_pose_has_12_angles_in_leg_order():
    d = RobotDescription()
    pose = np.array(d.standing_leg_pose).reshape(4, 3)
    np.testing.assert_allclose(pose, np.tile(pose[0], (4, 1)), rtol=0, atol=1e-12)


def test_unreachable_height_is_a_model_error():
    with pytest.raises(ModelError, match="out of the leg's reach"):
        RobotDescription(nominal_height=0.7)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: BaseDescription(mass=-1.0), "base mass must be a finite number > 0 kg"),
        (lambda: LinkInertial(-0.5, (0, 0, 0), (1e-3, 1e-3, 1e-3)), "link mass must be"),
        (lambda: LinkInertial(0.5, (0, 0, 0), (1e-3, 1e-3, 5e-3)), "triangle inequality"),
        (lambda: GripperDescription(finger_mass=-0.1), "finger mass must be"),
        (lambda: ArmInertialDescription(base_mass=-0.1), "arm base mass must be"),
        (lambda: ArmInertialDescription(link_masses=(1.0, 1.0)), "one value per link"),
    ],
)
def test_impossible_masses_are_model_errors(build, message):
    with pytest.raises(ModelError, match=message):
        build()


@pytest.mark.parametrize("field", ["thigh_length", "calf_length", "foot_radius", "hip_x"])
def test_zero_length_leg_link_is_a_model_error(field):
    with pytest.raises(ModelError, match="zero-length"):
        LegDescription(**{field: 0.0})


def test_zero_length_arm_link_is_a_model_error():
    arm = ArmDescription(links=(DHLink(alpha=0.0, a=0.0, d=0.0),), ready_pose=(0.0,), folded_pose=(0.0,))
    inertial = ArmInertialDescription(link_masses=(1.0,), link_radii=(0.03,), torque_limits=(5.0,),
                                      nominal_torques=(2.0,), damping=(0.1,), frictionloss=(0.1,),
                                      armature=(0.01,))
    with pytest.raises(ModelError, match="zero length"):
        RobotDescription(arm=arm, arm_inertial=inertial)


def test_bad_joint_parameters_are_model_errors():
    with pytest.raises(ModelError, match="lower < upper"):
        JointActuation(1.0, -1.0, 10.0)
    with pytest.raises(ModelError, match="torque limit"):
        JointActuation(-1.0, 1.0, 0.0)


def test_unknown_scenario_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown scenario 'nope'; known:"):
        get_scenario("nope")


def test_arm_link_com_is_midway_along_its_dh_segment_for_any_pose():
    d = RobotDescription()
    kin = ArmKinematics(d.arm)
    links = arm_link_inertials(d)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, 6)
        # DH frames from the chain's joint frames: frame i is joint i+1's turned back by its offset
        chain = kin.frames(q)
        frames = [chain[i] @ _rz4(-link.theta_offset) for i, link in enumerate(d.arm.links)] + [chain[-1]]
        for i, li in enumerate(links):
            com_S = frames[i + 1][:3, :3] @ li.com + frames[i + 1][:3, 3]
            np.testing.assert_allclose(com_S, 0.5 * (frames[i][:3, 3] + frames[i + 1][:3, 3]), atol=1e-12)
        assert [li.mass for li in links] == list(d.arm_inertial.link_masses)


def _rz4(angle):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    return T


def _is_physical_inertia(I):
    w = np.linalg.eigvalsh(I)
    return np.allclose(I, I.T) and np.all(w > 0) and w[0] + w[1] >= w[2] - 1e-12


def test_composite_inertia_is_physical_and_holds_the_whole_mass():
    d = RobotDescription()
    c = composite_inertia(d)
    arm = arm_inertia_in_body(d)
    assert c.mass == pytest.approx(d.total_mass)
    assert arm.mass == pytest.approx(4.4)
    assert _is_physical_inertia(c.inertia) and _is_physical_inertia(arm.inertia)
    # CoM of trunk + arm is their mass-weighted mean, and the arm (ahead, above) pulls it forward/up.
    expected = (d.base.mass * np.asarray(d.base.com) + arm.mass * arm.com) / (d.base.mass + arm.mass)
    np.testing.assert_allclose(c.com, expected, atol=1e-12)
    assert c.com[0] > 0 and c.com[2] > 0
    # Adding a body can only increase the moments about the common CoM beyond the trunk's own.
    assert np.all(np.linalg.eigvalsh(c.inertia - np.diag(d.base.inertia)) > -1e-12)


def test_composite_inertia_depends_on_the_arm_pose():
    d = RobotDescription()
    a = composite_inertia(d).inertia
    b = composite_inertia(d, np.zeros(6)).inertia
    assert not np.allclose(a, b)


def test_arm_inertia_about_the_base_com_is_the_parallel_axis_shift():
    d = RobotDescription()
    arm, c = arm_inertia_in_body(d), composite_inertia(d)
    about_base = arm_inertia_about_base_com(d)
    # Trunk + arm about the trunk CoM, shifted to the common CoM, is the composite inertia.
    r = c.com - np.asarray(d.base.com)
    m = d.base.mass + arm.mass
    shifted = np.diag(d.base.inertia) + about_base - m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    np.testing.assert_allclose(shifted, c.inertia, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(about_base - arm.inertia) > -1e-12)
