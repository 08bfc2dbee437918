"""General three-hinge legs read from a compiled model, against MuJoCo itself.

The built-in robot's model is bent out of its Aliengo topology leg by leg (no two legs alike): the
thigh and knee joints get x and z offsets (Spot's knee sits ahead of its thigh joint), the feet sit
off the calf's axis (Go2's is 2 mm behind), every joint axis is tilted, the link inertias get products
of inertia, the rear knees bend forward (ANYmal), and the base is tilted so that gravity has every
component in B.  The chains read from it must give MuJoCo's foot positions, Jacobians, ``Jdot dq``,
mass matrices and bias forces on the fixed-base model to ~1e-10.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from oracle_legs import make_leg_dynamics
from quadtrack.errors import ModelError
from quadtrack.robot.catalog import default_robot
from quadtrack.robot.description import LEG_NAMES
from quadtrack.robot.model_reading import read_description

mujoco = pytest.importorskip("mujoco")

RNG = np.random.default_rng(17)
BASE_QUAT = np.array([0.96, 0.12, -0.2, 0.15]) / np.linalg.norm([0.96, 0.12, -0.2, 0.15])


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def bent_spec(knee_forward_rear: bool = True):
    """The built-in robot's spec with four different, general legs (module docstring)."""
    robot = default_robot()
    spec = robot.spec()
    rng = np.random.default_rng(5)
    for k, leg in enumerate(LEG_NAMES):
        hip, thigh, calf = (spec.body(f"{leg}_{b}") for b in ("hip", "thigh", "calf"))
        hip.pos = np.asarray(hip.pos) + rng.uniform(-0.02, 0.02, 3)
        thigh.pos = np.asarray(thigh.pos) + (rng.uniform(-0.04, 0.04), 0.0, rng.uniform(-0.03, 0.03))
        calf.pos = np.asarray(calf.pos) + (0.025 + 0.01 * k, rng.uniform(-0.01, 0.01), 0.0)
        for body in (hip, thigh, calf):
            q = _unit(np.concatenate([[1.0], rng.uniform(-0.3, 0.3, 3)]))
            body.iquat = q  # principal axes turned: products of inertia in B
        for j in ("hip", "thigh", "calf"):
            joint = spec.joint(f"{leg}_{j}_joint")
            joint.axis = _unit(np.asarray(joint.axis) + rng.uniform(-0.12, 0.12, 3))
        foot = spec.geom(f"{leg}_foot")
        foot.pos = np.asarray(foot.pos) + (-0.002 - 0.004 * k, 0.003, 0.0)
        spec.site(f"{leg}_foot_site").pos = foot.pos
        if knee_forward_rear and leg in ("RR", "RL"):
            spec.joint(f"{leg}_calf_joint").range = (0.5, 2.7)
            spec.joint(f"{leg}_thigh_joint").range = (-3.0, 1.0)
    return robot, spec


@pytest.fixture(scope="module")
def bent():
    """(robot names, chains read from the floating model, fixed-base model) of :func:`bent_spec`."""
    robot, spec = bent_spec()
    desc = read_description(spec.compile(), robot.names, robot.description)
    spec.delete(spec.joint("base_free"))
    spec.body(robot.names.base_body).quat = BASE_QUAT
    spec.option.gravity = (0.0, 0.0, -9.81)
    return robot.names, desc, spec.compile()


def _state(m, names, k):
    joints = [m.joint(names.leg_joints[3 * k + i]).id for i in range(3)]
    return [int(m.jnt_qposadr[j]) for j in joints], [int(m.jnt_dofadr[j]) for j in joints]


def test_legs_are_read_each_their_own(bent):
    _, desc, _ = bent
    chains = desc.legs
    assert len(chains) == 4
    # no two legs mirror each other: the hip anchors' |x| differ
    assert len({round(abs(c.anchors[0][0]), 6) for c in chains}) == 4
    assert [c.bend for c in chains] == [-1.0, -1.0, 1.0, 1.0]


def test_kinematics_and_dynamics_match_mujoco(bent):
    names, desc, m = bent
    d = mujoco.MjData(m)
    base = m.body(names.base_body).id
    legs = make_leg_dynamics(desc.leg_chains)
    worst = {"p": 0.0, "J": 0.0, "Jdot": 0.0, "M": 0.0, "n": 0.0}
    for _ in range(6):
        d.qpos[:] = RNG.uniform(-0.6, 0.6, m.nq)
        d.qvel[:] = RNG.normal(0.0, 2.0, m.nv)
        mujoco.mj_forward(m, d)
        R = d.xmat[base].reshape(3, 3)
        g_B = R.T @ np.array([0.0, 0.0, -9.81])
        M_full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_full)
        for k, leg in enumerate(legs):
            qadr, dofs = _state(m, names, k)
            q, dq = d.qpos[qadr], d.qvel[dofs]
            site = m.site(f"{LEG_NAMES[k]}_foot_site").id
            jacp, jdot = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jacp, None, site)
            mujoco.mj_jacDot(m, d, jdot, None, d.site_xpos[site], m.site_bodyid[site])
            worst["p"] = max(worst["p"], np.abs(R.T @ (d.site_xpos[site] - d.xpos[base]) - leg.forward(q)).max())
            worst["J"] = max(worst["J"], np.abs(R.T @ jacp[:, dofs] - leg.jacobian(q)).max())
            worst["Jdot"] = max(worst["Jdot"], np.abs(R.T @ jdot[:, dofs] @ dq - leg.jacobian_dot_qdot(q, dq)).max())
            worst["M"] = max(worst["M"], np.abs(M_full[np.ix_(dofs, dofs)] - leg.mass_matrix(q)).max())
            worst["n"] = max(worst["n"], np.abs(d.qfrc_bias[dofs] - leg.nonlinear(q, dq, g_B)).max())
    assert worst["p"] < 1e-12 and worst["J"] < 1e-12, worst
    assert worst["Jdot"] < 1e-10 and worst["M"] < 1e-12 and worst["n"] < 1e-10, worst


def test_jacobian_and_jdot_match_finite_differences(bent):
    _, desc, _ = bent
    for leg in make_leg_dynamics(desc.leg_chains):
        q, dq = RNG.uniform(-0.8, 0.8, 3), RNG.normal(0.0, 2.0, 3)
        h = 1e-6
        J_fd = np.column_stack([(leg.forward(q + h * e) - leg.forward(q - h * e)) / (2 * h) for e in np.eye(3)])
        assert np.abs(leg.jacobian(q) - J_fd).max() < 1e-8
        # d/dt (J(q + t dq) dq) at t = 0
        jd_fd = (leg.jacobian(q + h * dq) - leg.jacobian(q - h * dq)) @ dq / (2 * h)
        assert np.abs(leg.jacobian_dot_qdot(q, dq) - jd_fd).max() < 1e-7


def test_standing_pose_and_inverse_kinematics(bent):
    _, desc, _ = bent
    q_all = np.asarray(desc.standing_leg_pose).reshape(4, 3)
    for chain, leg, q in zip(desc.leg_chains, make_leg_dynamics(desc.leg_chains), q_all, strict=True):
        p = leg.forward(q)
        assert np.allclose(p, [chain.anchors[1][0], chain.foot[1], -(desc.nominal_height - chain.foot_radius)],
                           atol=1e-9)
        assert np.sign(q[2]) == chain.bend
        # the knee point is behind the thigh-joint-to-foot line for a backward knee, ahead for a forward one
        from quadtrack.robot.leg_chain_kernels import chain_points

        _, o1, o2, foot = chain_points(leg.params, *q)
        assert np.sign(o2[0] - 0.5 * (o1[0] + foot[0])) == chain.bend
        target = p + (0.03, -0.02, 0.04)
        assert np.allclose(leg.forward(leg.inverse(target, q)), target, atol=1e-9)


def test_a_foot_named_by_its_body_or_a_site_is_its_sphere(bent):
    names, desc, _ = bent
    robot, spec = bent_spec()
    model = spec.compile()
    for feet in ([f"{leg}_calf" for leg in LEG_NAMES], [f"{leg}_foot_site" for leg in LEG_NAMES]):
        other = read_description(model, dataclasses.replace(names, foot_geoms=tuple(feet)), robot.description)
        for a, b in zip(other.legs, desc.legs, strict=True):
            assert a.foot == b.foot and a.foot_radius == b.foot_radius


def test_a_knee_range_that_bends_both_ways_needs_a_direction():
    robot, spec = bent_spec(knee_forward_rear=False)
    spec.joint("FL_calf_joint").range = (-2.0, 2.0)
    spec.joint("FL_thigh_joint").range = (-3.0, 3.9)
    model = spec.compile()
    with pytest.raises(ModelError, match=r"legs\.FL\.knee: the knee joint's range \[-2, 2\] rad bends both ways"):
        read_description(model, robot.names, robot.description)
    desc = read_description(model, robot.names, robot.description, knees=(None, "forward", None, None))
    assert desc.legs[1].bend == 1.0 and desc.legs[0].bend == -1.0


def test_refusals_name_the_field_and_the_number():
    robot, spec = bent_spec(knee_forward_rear=False)
    model = spec.compile()
    names = dataclasses.replace(robot.names, foot_geoms=("FR_foot", "FL_foot", "RR_hip_joint", "RL_foot"))
    with pytest.raises(ModelError, match=r"legs\.RR\.foot: the model has no geom, site or body 'RR_hip_joint'"):
        read_description(model, names, robot.description)
    names = dataclasses.replace(robot.names, foot_geoms=("FR_foot", "FL_foot", "RR_foot", "FR_foot"))
    with pytest.raises(ModelError, match=r"legs\.RL\.foot: 'FR_foot' is not on the knee joint's link"):
        read_description(model, names, robot.description)
    with pytest.raises(ModelError, match=r"leg FR: standing height 0\.9 m is out of the leg's reach"):
        read_description(model, robot.names, robot.description, nominal_height=0.9)


def test_coordinate_axes_take_the_plane_rotation_and_give_rodrigues_numbers():
    """Joints along a coordinate axis (every built-in leg's) are turned as plane rotations; the same
    leg with its axis codes cleared goes through Rodrigues' formula: the same numbers to rounding."""
    from quadtrack.robot import leg_chain_kernels as K
    from quadtrack.robot.anymal_c_kinova import anymal_leg

    for chain in (default_robot().description.leg_chains[2], anymal_leg(1)):
        fast = chain.params()
        assert list(fast[K.AXIS_CODE:K.AXIS_CODE + 3]) == [1.0, 2.0, 2.0]
        slow = fast.copy()
        slow[K.AXIS_CODE:K.AXIS_CODE + 3] = 0.0
        for _ in range(5):
            q, dq, g = RNG.uniform(-1, 1, 3), RNG.normal(0, 2, 3), RNG.normal(0, 5, 3)
            for kernel, args in ((K.foot_kinematics, q), (K.mass_matrix, q[1:]), (K.mass_moment, q),
                                 (K.jdot_qdot, (*q, *dq)), (K.nonlinear_torques, (*q, *dq, *g))):
                a, b = kernel(fast, *args), kernel(slow, *args)
                np.testing.assert_allclose(np.hstack(a), np.hstack(b), rtol=0, atol=1e-13, err_msg=kernel.__name__)
    assert K.axis_code((0.0, -1.0, 0.0)) == -2.0 and K.axis_code((0.0, 1.0, 1e-17)) == 0.0
