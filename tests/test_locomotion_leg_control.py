"""eq:leg_control with its stance and swing feed-forward terms."""

from __future__ import annotations

import numpy as np

from oracle_legs import LegReference, leg_torques, make_leg_dynamics
from quadtrack.geometry import euler_zyx_to_matrix
from quadtrack.locomotion.leg_control import LegControlConfig
from quadtrack.robot.description import LegDescription

MODELS = make_leg_dynamics(LegDescription())
Q = np.tile([0.05, 0.75, -1.5], 4)


def _ref_at(q, dq, a=None):
    p = np.array([m.forward(q[3 * i:3 * i + 3]) for i, m in enumerate(MODELS)])
    v = np.array([m.foot_velocity(q[3 * i:3 * i + 3], dq[3 * i:3 * i + 3]) for i, m in enumerate(MODELS)])
    return LegReference(p=p, v=v, a=np.zeros((4, 3)) if a is None else a)


def test_stance_torque_is_jacobian_transpose_of_the_ground_force():
    R = euler_zyx_to_matrix(0.3, 0.05, -0.04)
    f = np.array([[5.0, -3.0, 70.0], [0, 0, 0], [0, 0, 0], [-4.0, 2.0, 65.0]])
    dq = np.zeros(12)
    stance = np.array([True, False, False, True])
    cfg = LegControlConfig(swing_feedforward=False)
    tau = leg_torques(MODELS, Q, dq, stance, _ref_at(Q, dq), f, R, cfg).reshape(4, 3)
    for i in (0, 3):
        J = MODELS[i].jacobian(Q[3 * i:3 * i + 3])
        assert np.allclose(tau[i], J.T @ R.T @ -f[i])
        # the foot pushes on the ground: the body-frame foot force J^-T tau is -R^T f
        assert np.allclose(np.linalg.solve(J.T, tau[i]), -R.T @ f[i])
    assert np.allclose(tau[[1, 2]], 0.0)


def test_swing_feedforward_produces_the_reference_acceleration():
    rng = np.random.default_rng(0)
    dq = rng.normal(0, 2.0, 12)
    a_ref = rng.normal(0, 5.0, (4, 3))
    R = euler_zyx_to_matrix(0.0, 0.1, 0.05)
    stance = np.zeros(4, bool)
    # every joint's damping compensated (the built-in legs' is below the default threshold)
    tau = leg_torques(MODELS, Q, dq, stance, _ref_at(Q, dq, a_ref), np.zeros((4, 3)), R,
                      LegControlConfig(torque_scale=1.0, damping_compensation_min=0.0)).reshape(4, 3)
    g_B = R.T @ np.array([0, 0, -9.81])
    leg = LegDescription()
    b = np.array([j.damping for j in (leg.hip_joint, leg.thigh_joint, leg.calf_joint)])  # the joints' damping
    for i, m in enumerate(MODELS):
        qi, dqi = Q[3 * i:3 * i + 3], dq[3 * i:3 * i + 3]
        qdd = np.linalg.solve(m.mass_matrix(qi), tau[i] - m.nonlinear(qi, dqi, g_B) - b * dqi)
        foot_acc = m.jacobian(qi) @ qdd + m.jacobian_dot_qdot(qi, dqi)
        assert np.allclose(foot_acc, a_ref[i], atol=1e-4)


def test_pd_pulls_towards_the_reference_and_torques_are_limited():
    dq = np.zeros(12)
    ref = _ref_at(Q, dq)
    ref.p[1] += [0.0, 0.0, 0.02]  # swing foot 2 cm below its reference
    stance = np.array([True, False, False, True])
    cfg = LegControlConfig(swing_feedforward=False)
    tau = leg_torques(MODELS, Q, dq, stance, ref, np.zeros((4, 3)), np.eye(3), cfg).reshape(4, 3)
    J = MODELS[1].jacobian(Q[3:6])
    assert np.allclose(np.linalg.solve(J.T, tau[1]), [0.0, 0.0, 600.0 * 0.02])
    ref.p[1] += [0.0, 0.0, 5.0]  # absurd error -> clipped at the actuator limits
    tau = leg_torques(MODELS, Q, dq, stance, ref, np.zeros((4, 3)), np.eye(3), cfg).reshape(4, 3)
    assert np.all(np.abs(tau[1]) <= MODELS[1].torque_limits + 1e-12)
    assert np.isclose(np.abs(tau[1]).max(), MODELS[1].torque_limits[np.argmax(np.abs(tau[1]))])


def _leg_torques_matrix_form(models, q, dq, stance, ref, grf_world, R_I_B, config):
    """eq:leg_control written with the leg model's matrix API (the form the scalar loop replaced)."""
    q, dq = q.reshape(4, 3), dq.reshape(4, 3)
    g_B = R_I_B.T @ np.array([0.0, 0.0, -9.81])
    tau = np.zeros((4, 3))
    for i, m in enumerate(models):
        J, p = m.jacobian(q[i]), m.forward(q[i])
        v = J @ dq[i]
        if stance[i]:
            kp, kd = np.asarray(config.kp_stance), np.asarray(config.kd_stance)
            ff = J.T @ (R_I_B.T @ -grf_world[i])
        else:
            kp, kd = np.asarray(config.kp_swing), np.asarray(config.kd_swing)
            ff = J.T @ m.operational_inertia(q[i]) @ (ref.a[i] - m.jacobian_dot_qdot(q[i], dq[i])) \
                + m.nonlinear(q[i], dq[i], g_B)
        if config.damping_compensation:
            ff = ff + np.array([j.damping for j in m.chain.joints]) * dq[i]
        tau[i] = np.clip(J.T @ (kp * (ref.p[i] - p) + kd * (ref.v[i] - v)) + ff,
                         -config.torque_scale * m.torque_limits, config.torque_scale * m.torque_limits)
    return tau.reshape(-1)


def test_scalar_torque_loop_equals_the_matrix_form():
    rng = np.random.default_rng(7)
    cfg = LegControlConfig(torque_scale=0.8, damping_compensation_min=0.0)  # every joint's damping compensated
    for _ in range(20):
        q = Q + rng.normal(0, 0.2, 12)
        dq = rng.normal(0, 3.0, 12)
        R = euler_zyx_to_matrix(*rng.normal(0, 0.3, 3))
        ref = LegReference(p=_ref_at(q, dq).p + rng.normal(0, 0.02, (4, 3)), v=rng.normal(0, 0.5, (4, 3)),
                           a=rng.normal(0, 5.0, (4, 3)))
        f = rng.normal(0, 20.0, (4, 3)) + [0, 0, 80.0]
        stance = rng.random(4) < 0.5
        tau = leg_torques(MODELS, q, dq, stance, ref, f, R, cfg)
        assert np.allclose(tau, _leg_torques_matrix_form(MODELS, q, dq, stance, ref, f, R, cfg), rtol=1e-9,
                           atol=1e-9)


def test_damped_joints_get_the_reference_acceleration_with_damping_compensation():
    """A joint's viscous damping ``b`` (Menagerie's Unitree legs: 2 N m s/rad) takes ``b dq`` from the
    motor: the law adds it back, so the swing foot still gets its reference acceleration; without
    the compensation it misses by ``J M^-1 b dq``."""
    import dataclasses

    leg = LegDescription()
    damped = dataclasses.replace(leg, **{name: dataclasses.replace(getattr(leg, name), damping=2.0)
                                         for name in ("hip_joint", "thigh_joint", "calf_joint")})
    models = make_leg_dynamics(damped)
    rng = np.random.default_rng(1)
    dq = rng.normal(0, 4.0, 12)
    a_ref = rng.normal(0, 5.0, (4, 3))
    R = euler_zyx_to_matrix(0.0, 0.1, 0.05)
    g_B = R.T @ np.array([0, 0, -9.81])
    ref = _ref_at(Q, dq, a_ref)
    misses = []
    for on in (True, False):
        tau = leg_torques(models, Q, dq, np.zeros(4, bool), ref, np.zeros((4, 3)), R,
                          LegControlConfig(damping_compensation=on)).reshape(4, 3)
        for i, m in enumerate(models):
            qi, dqi = Q[3 * i:3 * i + 3], dq[3 * i:3 * i + 3]
            # the joint's damping torque -b dq acts on the leg as in MuJoCo's passive forces
            qdd = np.linalg.solve(m.mass_matrix(qi), tau[i] - m.nonlinear(qi, dqi, g_B) - 2.0 * dqi)
            misses.append((on, float(np.linalg.norm(m.jacobian(qi) @ qdd + m.jacobian_dot_qdot(qi, dqi) - a_ref[i]))))
    assert max(e for on, e in misses if on) < 1e-4
    assert min(e for on, e in misses if not on) > 1.0  # m/s^2: what the damping costs uncompensated


def test_damping_is_compensated_only_where_it_rivals_the_swing_laws_own():
    """``damping_compensation_min``: a joint's damping is compensated where it is at least that fraction
    of ``min(kd_swing) l^2`` (``l`` the joint's distance to the foot at the reference configuration)."""
    import dataclasses

    from quadtrack.robot.leg_chain_kernels import ANCHOR, DAMPING, FOOT

    leg = LegDescription()
    rows = np.array([m.params for m in MODELS])
    cfg = LegControlConfig()
    lever = np.linalg.norm(rows[:, None, FOOT:FOOT + 3] - rows[:, ANCHOR:ANCHOR + 9].reshape(4, 3, 3), axis=2)
    law = min(cfg.kd_swing) * lever**2
    # the built-in legs' 0.1 N m s/rad is a small fraction of the law's damping: left alone
    assert np.all(rows[:, DAMPING:DAMPING + 3] < cfg.damping_compensation_min * law)
    assert np.all(cfg.leg_params(rows)[:, DAMPING:DAMPING + 3] == 0.0)
    damped = dataclasses.replace(leg, **{name: dataclasses.replace(getattr(leg, name), damping=2.0)
                                         for name in ("hip_joint", "thigh_joint", "calf_joint")})
    drows = np.array([m.params for m in make_leg_dynamics(damped)])
    assert np.all(cfg.leg_params(drows)[:, DAMPING:DAMPING + 3] == 2.0)  # Menagerie-like: every joint
    # the threshold between the two: joints whose share of the law's damping is above it are kept
    mid = LegControlConfig(damping_compensation_min=float(np.median(2.0 / law)))
    kept = mid.leg_params(drows)[:, DAMPING:DAMPING + 3] > 0
    assert np.array_equal(kept, 2.0 >= mid.damping_compensation_min * law) and 0 < kept.sum() < 12
    assert np.all(LegControlConfig(damping_compensation=False).leg_params(drows)[:, DAMPING:DAMPING + 3] == 0.0)
