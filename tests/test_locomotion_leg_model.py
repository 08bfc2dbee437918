"""Leg kinematics (finite differences, IK) and dynamics (against MuJoCo's fixed-base model)."""

from __future__ import annotations

import numpy as np
import pytest

from oracle_legs import LegDynamics, make_leg_dynamics
from quadtrack.geometry import rot_x, rot_y
from quadtrack.robot.description import LEG_NAMES, LEG_SIDES, LegDescription, RobotDescription

LEG = LegDescription()
RNG = np.random.default_rng(3)
_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])


def _frames(model, q):
    """The Aliengo-class chain written out with rotation matrices (an oracle independent of the
    general chain's kernels): link rotations ``(R_0, R_1, R_2)``, joint origins ``(o_0, o_1, o_2)``,
    joint axes and the foot centre, all in B::

        o_0 = hip, o_1 = o_0 + Rx(q_0) (0, s_y d, 0), o_2 = o_1 + Rx(q_0) Ry(q_1) (0, 0, -l_1),
        p = o_2 + Rx(q_0) Ry(q_1 + q_2) (0, 0, -l_2)
    """
    sx, sy = LEG_SIDES[model.index]
    R0 = rot_x(q[0])
    R1 = R0 @ rot_y(q[1])
    R2 = R0 @ rot_y(q[1] + q[2])
    o0 = np.array([sx * LEG.hip_x, sy * LEG.hip_y, 0.0])
    o1 = o0 + R0 @ np.array([0.0, sy * LEG.thigh_offset, 0.0])
    o2 = o1 + R1 @ np.array([0.0, 0.0, -LEG.thigh_length])
    p = o2 + R2 @ np.array([0.0, 0.0, -LEG.calf_length])
    a1 = R0 @ _EY
    return (R0, R1, R2), (o0, o1, o2), (_EX, a1, a1), p


def _links(model):
    """``(com in the link's joint frame (3,), inertia (3, 3), mass)`` of the three links, from the
    Aliengo-class description (mirrored as ``robot.mjcf`` builds it)."""
    sx, sy = LEG_SIDES[model.index]
    out = []
    for k, link in enumerate((LEG.hip, LEG.thigh, LEG.calf)):
        cx, cy, cz = link.com
        out.append((np.array([sx * cx if k == 0 else cx, -sy * cy, cz]), np.diag(link.inertia), link.mass))
    return out


def random_q():
    return np.array([RNG.uniform(-0.5, 0.5), RNG.uniform(0.0, 1.5), RNG.uniform(-2.4, -0.8)])


def test_standing_pose_puts_the_foot_below_the_shoulder():
    desc = RobotDescription()
    q = np.array(desc.leg.standing_pose(desc.nominal_height))
    for model in make_leg_dynamics(LEG):
        p = model.forward(q)
        assert np.allclose(p[:2], model.shoulder[:2], atol=1e-9)
        assert np.isclose(p[2], -(desc.nominal_height - LEG.foot_radius))


@pytest.mark.parametrize("index", range(4))
def test_jacobian_matches_finite_differences(index):
    model = LegDynamics(LEG, index)
    for _ in range(5):
        q = random_q()
        J = model.jacobian(q)
        h = 1e-6
        Jfd = np.column_stack([(model.forward(q + h * e) - model.forward(q - h * e)) / (2 * h)
                               for e in np.eye(3)])
        assert np.allclose(J, Jfd, atol=1e-8)


def test_jdot_qdot_matches_second_derivative_of_fk():
    model = LegDynamics(LEG, 1)
    q, dq = random_q(), RNG.normal(0, 3, 3)
    h = 1e-4
    # d2/dt2 p(q + t dq) at t = 0 equals J dq' + Jdot dq with dq' = 0
    acc = (model.forward(q + h * dq) - 2 * model.forward(q) + model.forward(q - h * dq)) / h**2
    assert np.allclose(model.jacobian_dot_qdot(q, dq), acc, atol=1e-4)


def test_inverse_kinematics_round_trip():
    for index in range(4):
        model = LegDynamics(LEG, index)
        q = np.array([0.1, 0.7, -1.5])
        assert np.allclose(model.inverse(model.forward(q)), q, atol=1e-8)


def test_mass_matrix_is_spd_and_lambda_inverts_the_mobility():
    model = LegDynamics(LEG, 2)
    q = random_q()
    M = model.mass_matrix(q)
    assert np.allclose(M, M.T) and np.linalg.eigvalsh(M).min() > 0
    J = model.jacobian(q)
    Lam = model.operational_inertia(q, damping=0.0)
    assert np.allclose(Lam @ (J @ np.linalg.solve(M, J.T)), np.eye(3), atol=1e-8)


def test_coriolis_is_consistent_with_energy():
    """Passivity: dq^T (Mdot - 2 C) dq = 0, i.e. dq^T C dq = 0.5 dq^T Mdot dq."""
    model = LegDynamics(LEG, 0)
    q, dq = random_q(), RNG.normal(0, 2, 3)
    h = 1e-6
    Mdot = (model.mass_matrix(q + h * dq) - model.mass_matrix(q - h * dq)) / (2 * h)
    assert np.isclose(dq @ model.coriolis(q, dq), 0.5 * dq @ Mdot @ dq, rtol=1e-5, atol=1e-8)


def _fixed_base_mujoco():
    mujoco = pytest.importorskip("mujoco")
    from quadtrack.robot.mjcf import robot_spec

    spec = robot_spec(RobotDescription())
    spec.delete(spec.joint("base_free"))
    spec.option.gravity = (0.0, 0.0, -9.81)
    model = spec.compile()
    return mujoco, model, mujoco.MjData(model)


def test_dynamics_match_mujoco_fixed_base():
    mujoco, m, d = _fixed_base_mujoco()
    for index, name in enumerate(LEG_NAMES):
        leg = LegDynamics(LEG, index)
        dofs = [m.jnt_dofadr[m.joint(f"{name}_{j}_joint").id] for j in ("hip", "thigh", "calf")]
        qadr = [m.jnt_qposadr[m.joint(f"{name}_{j}_joint").id] for j in ("hip", "thigh", "calf")]
        q, dq = random_q(), RNG.normal(0, 2, 3)
        d.qpos[:] = 0
        d.qvel[:] = 0
        d.qpos[qadr] = q
        d.qvel[dofs] = dq
        mujoco.mj_forward(m, d)
        M_full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_full)
        assert np.allclose(M_full[np.ix_(dofs, dofs)], leg.mass_matrix(q), atol=1e-9)
        # qfrc_bias = C dq + G, without the passive damping (which MuJoCo keeps in qfrc_passive)
        assert np.allclose(d.qfrc_bias[dofs], leg.nonlinear(q, dq, np.array([0, 0, -9.81])), atol=1e-6)
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, None, m.site(f"{name}_foot_site").id)
        base_pos = d.xpos[m.body("base").id]
        assert np.allclose(d.site_xpos[m.site(f"{name}_foot_site").id] - base_pos, leg.forward(q), atol=1e-9)
        assert np.allclose(jacp[:, dofs], leg.jacobian(q), atol=1e-9)


def test_closed_form_jacobian_equals_the_screw_form():
    """Column j of J is a_j x (p - o_j) with the joint axes and origins of the chain."""
    for index in range(4):
        model = LegDynamics(LEG, index)
        q = random_q()
        _, origins, axes, p = _frames(model, q)
        screw = np.column_stack([np.cross(a, p - o) for a, o in zip(axes, origins, strict=True)])
        assert np.allclose(model.jacobian(q), screw, atol=1e-12)
        assert np.allclose(model.forward(q), p, atol=1e-12)


def test_calf_angular_velocity_matches_the_frame_rotation():
    model = LegDynamics(LEG, 3)
    q, dq = random_q(), RNG.normal(0, 2, 3)
    h = 1e-6
    R = _frames(model, q)[0][2]
    R_next = _frames(model, q + h * dq)[0][2]
    W = (R_next - R) @ R.T / h  # [w]x to first order
    assert np.allclose(model.calf_angular_velocity(q, dq), [W[2, 1], W[0, 2], W[1, 0]], atol=1e-5)


def test_lumped_com_and_mass_match_the_mujoco_robot():
    """SrbParams.from_description: total mass and whole-robot CoM (legs at the standing pose)."""
    mujoco, _, _ = _fixed_base_mujoco()
    from quadtrack.locomotion.srb_model import SrbParams
    from quadtrack.sim.scene import build_model

    desc = RobotDescription()
    m = build_model(desc)
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    for name in LEG_NAMES:
        for j, value in zip(("hip", "thigh", "calf"), desc.leg.standing_pose(desc.nominal_height), strict=True):
            d.qpos[m.jnt_qposadr[m.joint(f"{name}_{j}_joint").id]] = value
    for i, value in enumerate(desc.arm.ready_pose):
        d.qpos[m.jnt_qposadr[m.joint(f"arm_joint{i + 1}").id]] = value
    mujoco.mj_forward(m, d)
    base = m.body("base").id
    srb, com_B = SrbParams.from_description(desc)
    assert np.isclose(srb.mass, m.body_subtreemass[base], rtol=1e-6)
    R = d.xmat[base].reshape(3, 3)
    com_mj = R.T @ (d.subtree_com[base] - d.xpos[base])
    assert np.allclose(com_B, com_mj, atol=5e-3)


# ---------------------------------------------------------------------------------------------------
# The scalar abduction-frame dynamics against the generic screw-form implementation they replaced.

def _screw_link_jacobians(model, q):
    rots, origins, axes, _ = _frames(model, q)
    out = []
    for k, (com, inertia, mass) in enumerate(_links(model)):
        c = origins[k] + rots[k] @ com
        Jv, Jw = np.zeros((3, 3)), np.zeros((3, 3))
        for j in range(k + 1):
            Jv[:, j] = np.cross(axes[j], c - origins[j])
            Jw[:, j] = axes[j]
        out.append((Jv, Jw, rots[k] @ inertia @ rots[k].T, mass))
    return out


def _screw_mass_matrix(model, q):
    M = np.diag([LEG.hip_joint.armature, LEG.thigh_joint.armature, LEG.calf_joint.armature])
    for Jv, Jw, I_B, m in _screw_link_jacobians(model, q):
        M = M + m * Jv.T @ Jv + Jw.T @ I_B @ Jw
    return M


def _screw_rnea(model, q, dq, gravity_body):
    rots, origins, axes, _ = _frames(model, q)
    w, dw, acc = np.zeros(3), np.zeros(3), -np.asarray(gravity_body, float)
    o_prev = origins[0]
    forces, moments, arms = [], [], []
    for k, (com, inertia, mass) in enumerate(_links(model)):
        r = origins[k] - o_prev
        acc = acc + np.cross(dw, r) + np.cross(w, np.cross(w, r))
        wk = w + axes[k] * dq[k]
        dw = dw + np.cross(w, axes[k] * dq[k])
        w = wk
        rc = rots[k] @ com
        a_c = acc + np.cross(dw, rc) + np.cross(w, np.cross(w, rc))
        I_B = rots[k] @ inertia @ rots[k].T
        forces.append(mass * a_c)
        moments.append(I_B @ dw + np.cross(w, I_B @ w))
        arms.append(rc)
        o_prev = origins[k]
    tau, f_next, n_next = np.zeros(3), np.zeros(3), np.zeros(3)
    for k in (2, 1, 0):
        r_next = (origins[k + 1] - origins[k]) if k < 2 else np.zeros(3)
        n_k = moments[k] + np.cross(arms[k], forces[k]) + n_next + np.cross(r_next, f_next)
        f_next = forces[k] + f_next
        n_next = n_k
        tau[k] = axes[k] @ n_k
    return tau


def _screw_jacobian(model, q):
    _, origins, axes, p = _frames(model, q)
    return np.column_stack([np.cross(a, p - o) for a, o in zip(axes, origins, strict=True)])


def _screw_jdot_qdot(model, q, dq, eps=1e-6):
    h = eps / np.linalg.norm(dq)
    return (_screw_jacobian(model, q + h * dq) - _screw_jacobian(model, q - h * dq)) @ dq / (2 * h)


@pytest.mark.parametrize("index", range(4))
def test_scalar_dynamics_equal_the_screw_form(index):
    model = LegDynamics(LEG, index)
    for _ in range(20):
        q, dq = random_q(), RNG.normal(0, 4, 3)
        g = RNG.normal(0, 5, 3)
        assert np.allclose(model.mass_matrix(q), _screw_mass_matrix(model, q), rtol=0, atol=1e-12)
        rots, origins, _, _ = _frames(model, q)
        moment = sum(m * (origins[k] + rots[k] @ com) for k, (com, _I, m) in enumerate(_links(model)))
        assert np.allclose(model.mass_moment(q), moment, rtol=0, atol=1e-13)
        assert np.allclose(model.nonlinear(q, dq, g), _screw_rnea(model, q, dq, g), rtol=0, atol=1e-10)
        assert np.allclose(model.coriolis(q, dq), _screw_rnea(model, q, dq, np.zeros(3)), rtol=0, atol=1e-10)
        assert np.allclose(model.gravity_torque(q, g), _screw_rnea(model, q, np.zeros(3), g), rtol=0,
                           atol=1e-10)
        assert np.allclose(model.jacobian_dot_qdot(q, dq), _screw_jdot_qdot(model, q, dq), rtol=0, atol=1e-6)
        M, J = _screw_mass_matrix(model, q), model.jacobian(q)
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T) + 1e-6 * np.eye(3))
        assert np.allclose(model.operational_inertia(q), Lam, rtol=1e-9, atol=1e-9)
        a_ref = RNG.normal(0, 3, 3)
        ff = J.T @ Lam @ (a_ref - model.jacobian_dot_qdot(q, dq)) + _screw_rnea(model, q, dq, g)
        got = model.swing_feedforward(tuple(q), tuple(dq), tuple(a_ref), tuple(g))
        assert np.allclose(got, ff, rtol=1e-9, atol=1e-9)
