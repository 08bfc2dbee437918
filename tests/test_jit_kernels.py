"""The compiled kernels against independent formulas (never against their own source).

``quadtrack.jit`` compiles plain Python functions with Numba.  Running the same source in the
interpreter (``quadtrack.jit.reference``) and comparing would check the compiler, not the formula,
so each kernel here is compared with its equation written another way: the batch Kalman update for
the estimator's 28 scalar updates, the Schur complement and the first-order filter's exact step for
the arm, the gait, footholds and SRB functions for ``plan_inputs``.  The leg kernels have theirs in
the leg tests: finite differences and MuJoCo's fixed-base dynamics (``test_locomotion_leg_model``),
the screw-form RNEA, the reference acceleration a swing torque produces
(``test_locomotion_leg_control``) and the controller's tick in matrix form
(``test_locomotion_controller``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from oracle_legs import make_leg_dynamics
from quadtrack.arm import computed_torque_kernels as AK
from quadtrack.arm.dynamics_model import set_floating_state
from quadtrack.geometry import euler_zyx_to_matrix, matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix
from quadtrack.jit import ENABLED
from quadtrack.locomotion import estimator_kernels as EK
from quadtrack.locomotion.estimator import EstimatorConfig, LinearKalmanEstimator, sparse_rows
from quadtrack.robot.description import LegDescription

LEGS = make_leg_dynamics(LegDescription())
PARAMS = np.array([leg.params for leg in LEGS])
RNG = np.random.default_rng(11)


def test_numba_is_in_use():
    """The default install compiles (``numba`` is a dependency); QUADTRACK_NO_JIT=1 turns it off."""
    import os

    assert ENABLED or os.environ.get("QUADTRACK_NO_JIT")


def _state():
    q = np.tile([0.05, 0.75, -1.5], 4) + RNG.normal(0, 0.2, 12)
    dq = RNG.normal(0, 3.0, 12)
    R = euler_zyx_to_matrix(*RNG.normal(0, 0.3, 3))
    return q, dq, R


def _measurement_matrix() -> np.ndarray:
    """``C`` (28, 18) of the estimator's measurement ``y = C x``, from its rows' definition: state
    ``x = (p, v, p_foot_1..4)``; rows ``p_foot_i - p`` (12), ``v`` (12, the feet's rows of the
    velocity equation), the feet's heights (4)."""
    C = np.zeros((28, 18))
    for i in range(4):
        C[3 * i:3 * i + 3, 0:3] = -np.eye(3)
        C[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = np.eye(3)
        C[12 + 3 * i:15 + 3 * i, 3:6] = np.eye(3)
        C[24 + i, 8 + 3 * i] = 1.0
    return C


def test_filter_step_keeps_the_imu_attitude_in_geometry_s_conventions():
    """The attitude through geometry's one quaternion and Euler convention: back to the rotation it
    came from, and its (roll, pitch, yaw) the ZYX angles of that rotation."""
    est = LinearKalmanEstimator(LEGS, EstimatorConfig())
    q, dq, R = _state()
    A = RNG.normal(size=(18, 18))
    P = A @ A.T * 1e-3 + 1e-4 * np.eye(18)
    _, _, R_out, extras = EK.filter_step(est.model, RNG.normal(0, 0.3, 18), P, matrix_to_quat(R),
                                         RNG.normal(0, 1, 3) + [0, 0, 9.81], RNG.normal(0, 1, 3), q, dq,
                                         RNG.random(4), 0.0025)
    np.testing.assert_allclose(R_out, R, atol=1e-14)
    np.testing.assert_allclose(euler_zyx_to_matrix(extras[2], extras[1], extras[0]), R, atol=1e-14)


def test_row_by_row_update_equals_the_batch_kalman_update():
    """With independent measurement noises the 28 scalar updates give the batch posterior."""
    cfg = EstimatorConfig()
    est = LinearKalmanEstimator(LEGS, cfg)
    q, dq, R = _state()
    x0 = RNG.normal(0, 0.3, 18)
    A = RNG.normal(size=(18, 18))
    P0 = A @ A.T * 1e-3 + 1e-4 * np.eye(18)
    accel, gyro, trust, dt = RNG.normal(0, 1, 3) + [0, 0, 9.81], RNG.normal(0, 1, 3), RNG.random(4), 0.0025
    x, P, R_out, _ = EK.filter_step(est.model, x0, P0, matrix_to_quat(R), accel, gyro, q, dq, trust, dt)
    # the batch form, written out in NumPy
    Am = np.eye(18)
    Am[0:3, 3:6] = dt * np.eye(3)
    a = R @ accel - [0, 0, 9.81]
    xp = Am @ x0
    xp[0:3] += 0.5 * dt * dt * a
    xp[3:6] += dt * a
    weight = 1.0 + (1.0 - trust) * cfg.swing_noise
    # the feet roll in stance and move at their kinematic velocity in swing, blended by trust
    for i, leg in enumerate(LEGS):
        qi, dqi = q.reshape(4, 3)[i], dq.reshape(4, 3)[i]
        rolling = np.cross(R @ (gyro + leg.calf_angular_velocity(qi, dqi)), [0.0, 0.0, cfg.foot_radius])
        kinematic = x0[3:6] + R @ (np.cross(gyro, leg.forward(qi)) + leg.jacobian(qi) @ dqi)
        xp[6 + 3 * i:9 + 3 * i] += (rolling + (1.0 - trust[i]) * (kinematic - rolling)) * dt
    Q = np.concatenate([[dt * cfg.position_process ** 2] * 3, [dt * cfg.accel_noise ** 2] * 3,
                        np.repeat(dt * cfg.foot_process ** 2 * weight, 3)])
    Pp = Am @ P0 @ Am.T + np.diag(Q)
    y, r = est.measurement(R, gyro, q.reshape(4, 3), dq.reshape(4, 3), weight)
    C = _measurement_matrix()
    K = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + np.diag(r))
    np.testing.assert_allclose(R_out, R, atol=1e-12)
    np.testing.assert_allclose(x, xp + K @ (y - C @ xp), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(P, (np.eye(18) - K @ C) @ Pp, rtol=1e-6, atol=1e-12)


def test_sparse_rows_rebuild_the_matrix():
    C = _measurement_matrix()
    cols, vals = sparse_rows(C)
    rebuilt = np.zeros_like(C)
    for r in range(C.shape[0]):
        for c, v in zip(cols[r], vals[r], strict=True):
            rebuilt[r, c] += v
    np.testing.assert_array_equal(rebuilt, C)


def _schur(M, n, g_base, a0, dof, floating, keep_gravity):
    """eq:arm_control_3's ``M^fl = M_aa - F^T M_B^-1 F``, ``n^fl = n_a - F^T M_B^-1 n_B`` by slicing and
    ``np.linalg.solve`` (``n_B`` without ``g_base`` unless ``keep_gravity``)."""
    a = slice(a0, a0 + dof)
    if not floating:
        return M[a, a], n[a]
    F, M_B = M[:6, a], M[:6, :6]
    n_B = n[:6] if keep_gravity else n[:6] - g_base
    return M[a, a] - F.T @ np.linalg.solve(M_B, F), n[a] - F.T @ np.linalg.solve(M_B, n_B)


def _arm_inputs(nv=26, a0=18, dof=6):
    A = RNG.normal(size=(nv, nv))
    return A @ A.T + nv * np.eye(nv), RNG.normal(size=nv), RNG.normal(size=6), a0, dof


@pytest.mark.parametrize("floating, keep", [(True, False), (True, True), (False, False)])
def test_floating_base_terms_are_the_schur_complement(floating, keep):
    M, n, g_base, a0, dof = _arm_inputs()
    M_fl, n_fl = AK.floating_base_terms(M, n, g_base, a0, dof, floating, keep)
    M_ref, n_ref = _schur(M, n, g_base, a0, dof, floating, keep)
    np.testing.assert_allclose(M_fl, M_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(n_fl, n_ref, rtol=1e-10, atol=1e-12)


def test_computed_torque_tick_is_eq_arm_control_3():
    """``tau = clip(M^fl (qdd^d + K_d (qd^d - qd) + K_p (q^d - q)) + n^fl)``, with limits that clip
    some joints and not others."""
    M, n, g_base, a0, dof = _arm_inputs()
    q, dq = RNG.normal(size=dof), RNG.normal(size=dof)
    q_d, qd_d, qdd_d = q + 0.1, RNG.normal(size=dof), RNG.normal(size=dof)
    M_fl, n_fl = _schur(M, n, g_base, a0, dof, True, False)
    free = M_fl @ (qdd_d + 25.0 * (qd_d - dq) + 150.0 * (q_d - q)) + n_fl
    limits = np.abs(free) * np.where(np.arange(dof) % 2 == 0, 0.5, 2.0)  # even joints saturate
    tau = AK.computed_torque_tick(M, n, g_base, a0, q_d, qd_d, qdd_d, q, dq, 150.0, 25.0, True, False, limits,
                                  np.zeros(dof))
    np.testing.assert_allclose(tau, np.clip(free, -limits, limits), rtol=1e-10, atol=1e-10)
    assert np.all(np.abs(tau[::2]) == limits[::2]) and np.all(np.abs(tau[1::2]) < limits[1::2])
    # the passive torques add before the clip
    tau_p = RNG.normal(size=dof)
    tau2 = AK.computed_torque_tick(M, n, g_base, a0, q_d, qd_d, qdd_d, q, dq, 150.0, 25.0, True, False, 10 * limits,
                                   tau_p)
    np.testing.assert_allclose(tau2, free + tau_p, rtol=1e-10, atol=1e-10)


def test_passive_compensation_is_damping_plus_smoothed_friction_towards_the_reference():
    """``tau_p = b qd^d + f tanh((qd^d + lambda (q^d - q)) / s_eps)``; 0 exactly where f = b = 0; at rest
    with an error the friction term pushes towards the reference at nearly its full value."""
    dof = 4
    friction, damping = np.array([1.0, 0.0, 0.5, 0.0]), np.array([2.0, 0.0, 0.0, 0.3])
    q, q_d, qd_d = RNG.normal(size=dof), RNG.normal(size=dof), RNG.normal(size=dof)
    tau = AK.passive_compensation(friction, damping, q_d, qd_d, q, 6.0, 0.02)
    s = qd_d + 6.0 * (q_d - q)
    np.testing.assert_allclose(tau, damping * qd_d + friction * np.tanh(s / 0.02), rtol=1e-12, atol=1e-15)
    assert tau[1] == 0.0
    rest = AK.passive_compensation(friction, damping, np.array([0.1, 0, -0.1, 0]), np.zeros(dof), np.zeros(dof),
                                   6.0, 0.02)
    assert rest[0] > 0.999 * friction[0] and rest[2] < -0.999 * friction[2]


def test_advance_reference_is_the_exact_first_order_step_within_the_limits():
    """``qd^d`` relaxes to the command as ``c + (qd0 - c) e^(-dt/tau)`` (the exact step of
    ``tau qdd = c - qd``), ``qdd^d`` is its difference quotient, and ``q^d + qd^d dt`` is clamped to the
    joint limits and to ``cap`` around the measurement."""
    dof, dt, tau, cap = 6, 0.002, 0.05, 0.2
    q_meas = RNG.normal(size=dof)
    q_d = q_meas + np.array([0.0, 0.1, -0.1, 0.5, -0.5, 0.0])  # two beyond the cap
    qd_d, command = RNG.normal(size=dof), RNG.normal(size=dof)
    lower, upper = np.full(dof, -10.0), np.full(dof, 10.0)
    lower[0], upper[5] = q_meas[0] + 0.05, q_meas[5] - 0.05  # joint 0 at its lower, 5 at its upper limit
    q_new, qd_new, qdd_new = AK.advance_reference(q_d, qd_d, command, dt, tau, q_meas, lower, upper, cap)
    v = command + (qd_d - command) * math.exp(-dt / tau)
    np.testing.assert_allclose(qd_new, v, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(qdd_new, (v - qd_d) / dt, rtol=1e-9, atol=1e-9)
    low, high = np.maximum(lower, q_meas - cap), np.minimum(upper, q_meas + cap)
    np.testing.assert_allclose(q_new, np.clip(q_d + v * dt, low, high), rtol=0, atol=1e-15)
    assert q_new[0] == lower[0] and q_new[5] == upper[5]
    assert q_new[3] == pytest.approx(q_meas[3] + cap) and q_new[4] == pytest.approx(q_meas[4] - cap)


@pytest.mark.parametrize("angles", [(0.3, 0.1, -0.2), (3.0, 0.0, 0.0), (0.0, 1.5, 0.0), (0.2, 0.0, 3.1)])
def test_floating_state_quaternion_matches_geometry(angles):
    R = euler_zyx_to_matrix(*angles)
    qpos, qvel = np.zeros(7 + 18), np.zeros(6 + 18)
    idx = np.arange(12, dtype=np.int64)
    set_floating_state(qpos, qvel, np.ones(3), R, np.full(3, 2.0), np.full(3, 3.0), np.arange(12.0), -np.arange(12.0),
                       np.zeros(6), np.zeros(6), idx + 7, idx + 6, np.arange(6, dtype=np.int64) + 19,
                       np.arange(6, dtype=np.int64) + 18)
    np.testing.assert_allclose(qpos[3:7], matrix_to_quat(R), atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(qpos[3:7]), R, atol=1e-12)
    assert qpos[7 + 5] == 5.0 and qvel[6 + 5] == -5.0 and qvel[2] == 2.0 and qvel[5] == 3.0


@pytest.mark.parametrize("t", [0.2, 0.61, 1.234, 2.0])
def test_plan_inputs_equal_the_numpy_composition(t):
    """plan_inputs (one compiled call) against the gait, footholds and SRB functions it fuses."""
    from oracle_srb import state_vector
    from quadtrack.geometry import rot_z
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.locomotion.footholds import raibert_footholds
    from quadtrack.locomotion.plan_inputs import plan_inputs

    ctrl = LocomotionController()
    c, walk, fc = ctrl.config, ctrl.walk, ctrl.footholds_config
    q, _, R = _state()
    rpy = matrix_to_euler_zyx(R)[::-1].copy()
    p, v, w = RNG.normal(0, 0.3, 3) + [0, 0, 0.4], RNG.normal(0, 0.3, 3), RNG.normal(0, 0.5, 3)
    target, now, dt_cmd = RNG.normal(0, 0.3, 3), RNG.normal(0, 0.3, 3), 0.01
    cmd, x0, schedule, footholds, feet, valid = plan_inputs(ctrl.plan_model, t, target, now, dt_cmd, p, v, R, rpy,
                                                            w, q)
    standing = t < c.stand_time
    step = c.max_accel * dt_cmd
    expect_cmd = np.zeros(3) if standing else now + np.clip(target - now, -step, step)
    np.testing.assert_allclose(cmd, expect_cmd, atol=1e-15)
    rc = R @ ctrl.com_body
    np.testing.assert_allclose(x0, state_vector(rpy, p + rc, w, v + np.cross(w, rc), ctrl.srb.gravity), atol=1e-14)
    times = t + np.arange(ctrl.mpc.horizon) * ctrl.mpc.dt
    expect_schedule = walk.contacts_at(times)
    expect_schedule[times < c.stand_time] = True
    np.testing.assert_array_equal(schedule, expect_schedule)
    gait = ctrl.gait_at(t)
    td = gait.next_touchdown(t)
    v_cmd = rot_z(rpy[2]) @ np.array([cmd[0], cmd[1], 0.0])
    expect_footholds = raibert_footholds(p, rpy[2], v, v_cmd, cmd[2], ctrl.shoulders, td, c.gait.stance_duration,
                                        fc.params())
    np.testing.assert_allclose(footholds, expect_footholds, atol=1e-14)
    now_feet = p + np.array([leg.forward(q[3 * i:3 * i + 3]) for i, leg in enumerate(ctrl.legs)]) @ R.T
    lifted = np.logical_or.accumulate(~expect_schedule, axis=0)
    np.testing.assert_allclose(feet, np.where(lifted[:, :, None], expect_footholds, now_feet), atol=1e-14)
    expected_valid = min(gait.next_switch(t), c.stand_time if standing else np.inf)
    assert valid == pytest.approx(expected_valid, abs=1e-12)


def test_cache_dir_is_keyed_by_the_kernel_sources(tmp_path, monkeypatch):
    from quadtrack.jit import cache_dir

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    first = cache_dir()
    assert first is not None and first.is_dir() and first.parent == tmp_path / "quadtrack" / "numba"
    assert cache_dir() == first  # the same sources, the same place
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() is None  # the user's own setting wins


def test_an_unwritable_cache_root_falls_back_to_a_temporary_folder_never_the_package(tmp_path, monkeypatch):
    """A read-only home (made here by a file where the cache root's parent should be: root cannot
    be refused permissions): the cache moves to the temporary directory, with a warning."""
    import tempfile

    from quadtrack.jit import cache_dir

    blocker = tmp_path / "home-file"
    blocker.write_text("")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    with pytest.warns(UserWarning, match="cannot write the compiled-kernel cache under .*; caching in"):
        fallback = cache_dir()
    assert fallback is not None and fallback.is_dir()
    assert fallback.parent.parent == tmp_path / "tmp" and fallback.parent.name.startswith("quadtrack-numba-")
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(blocker / "tmp"))  # no temporary folder either
    with pytest.warns(UserWarning, match="no writable folder for the compiled-kernel cache"):
        assert cache_dir() is None


def _features_numpy(vc, q_arm, R_I_B):
    """The virtual-camera features in NumPy (the form the compiled ``_features`` replaced)."""
    c, s = R_I_B[0, 0], R_I_B[1, 0]
    n = np.hypot(c, s)
    Rz_T = np.array([[c / n, s / n, 0.0], [-s / n, c / n, 0.0], [0.0, 0.0, 1.0]])
    R_Cp_C = vc.R_B_C.T @ (Rz_T @ R_I_B) @ vc.R_B_C
    p_e, R_S_E, J_e = vc.arm.forward_jacobian(q_arm)
    rho = vc.offsets @ R_S_E.T if vc.config.frame == "end_effector" else vc.offsets
    M_C = R_Cp_C.T @ vc.R_C_S
    Q = (p_e[None, :] + rho) @ M_C.T + R_Cp_C.T @ vc.t_C_S
    r = np.linalg.norm(Q, axis=1)
    S = Q / r[:, None]
    L_t = np.mean([(np.eye(3) - np.outer(si, si)) / ri for si, ri in zip(S, r, strict=True)], axis=0)
    J_lin = M_C @ J_e[:3]
    if vc.config.frame == "end_effector":
        A = np.mean([(np.eye(3) - np.outer(si, si)) / ri @ (J_lin + M_C @ np.cross(-rho_i[:, None], J_e[3:], axis=0))
                     for si, ri, rho_i in zip(S, r, rho, strict=True)], axis=0)
    else:
        A = L_t @ J_lin
    return S.mean(axis=0), L_t, A, Q, R_Cp_C


@pytest.mark.parametrize("frame", ["arm_base", "end_effector"])
def test_virtual_features_kernel_equals_numpy(frame):
    from quadtrack.robot.arm_kinematics import ArmKinematics
    from quadtrack.robot.description import RobotDescription
    from quadtrack.servo.virtual_camera import VirtualCamera, VirtualPointsConfig

    desc = RobotDescription()
    vc = VirtualCamera(ArmKinematics(desc.arm), desc.camera, VirtualPointsConfig(frame=frame))
    for _ in range(5):
        q = np.array(desc.arm.ready_pose) + RNG.normal(0, 0.3, 6)
        R = euler_zyx_to_matrix(*RNG.normal(0, 0.3, 3))
        f = vc.features(q, R)
        for got, expected in zip((f.h_t, f.L_t, f.A, f.Q_prime, f.R_Cp_C), _features_numpy(vc, q, R), strict=True):
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_only_modules_that_define_kernels_key_the_cache():
    """A module that only calls kernels (the runner) can change without a recompile; one that
    defines a kernel or a kernel's parameter record cannot."""
    from quadtrack.jit import _defines_kernels

    assert not _defines_kernels(b"from quadtrack.jit import all_finite\nall_finite(x)\n")
    assert _defines_kernels(b"from quadtrack.jit import jit\n\n@jit\ndef f(x):\n    return x\n")
    assert _defines_kernels(b"class P(NamedTuple):\n    a: float\n")  # a record a kernel may take
    assert _defines_kernels(b"g = jit(f)\n")


def test_clip_into_clips_in_place_and_keeps_nan():
    from quadtrack.jit import clip_into, reference

    for fn in (clip_into, reference(clip_into)):
        out = np.zeros(5)
        fn(out, np.array([4, 0, 2]), np.array([3.0, -9.0, np.nan]), np.array([1.0, 2.0, 5.0]))
        assert out[4] == 1.0 and out[0] == -2.0 and np.isnan(out[2]) and out[1] == out[3] == 0.0
