"""The compiled kernels against their Python source, and against independent formulas.

``quadtrack.jit`` compiles plain Python functions with Numba; the same source run by the
interpreter (``quadtrack.jit.reference``) must give the same numbers.  Where a kernel restates a
formula written elsewhere (batch Kalman update, quaternion of a rotation), it is checked against
that form too.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.arm import computed_torque_kernels as AK
from quadtrack.arm.dynamics_model import set_floating_state
from quadtrack.geometry import euler_zyx_to_matrix, matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix
from quadtrack.jit import ENABLED, reference
from quadtrack.locomotion import estimator_kernels as EK
from quadtrack.locomotion import leg_kernels as LK
from quadtrack.locomotion.estimator import EstimatorConfig, LinearKalmanEstimator, sparse_rows
from quadtrack.locomotion.leg_control import LegControlConfig
from quadtrack.locomotion.leg_model import make_leg_models
from quadtrack.robot.description import LegDescription

LEGS = make_leg_models(LegDescription())
PARAMS = np.array([leg.params for leg in LEGS])
RNG = np.random.default_rng(11)


def _both(kernel, *args):
    """(compiled result, Python result) of one kernel."""
    return kernel(*args), reference(kernel)(*args)


def _close(a, b, tol=1e-12):
    if isinstance(a, tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _close(x, y, tol)
    else:
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=tol, atol=tol)


def test_numba_is_in_use():
    """The default install compiles (``numba`` is a dependency); QUADTRACK_NO_JIT=1 turns it off."""
    import os

    assert ENABLED or os.environ.get("QUADTRACK_NO_JIT")


def _state():
    q = np.tile([0.05, 0.75, -1.5], 4) + RNG.normal(0, 0.2, 12)
    dq = RNG.normal(0, 3.0, 12)
    R = euler_zyx_to_matrix(*RNG.normal(0, 0.3, 3))
    return q, dq, R


@pytest.mark.parametrize("trial", range(5))
def test_leg_kernels_equal_their_python_source(trial):
    q, dq, R = _state()
    stance = RNG.random(4) < 0.5
    phase = np.where(stance, RNG.uniform(0, 0.5, 4), RNG.uniform(0.5, 1.0, 4))
    start, footholds = RNG.normal(0, 0.3, (4, 3)), RNG.normal(0, 0.3, (4, 3))
    grf = RNG.normal(0, 30, (4, 3)) + [0, 0, 80]
    gains = LegControlConfig().gain_rows()
    model = LK.LegTickModel(PARAMS, gains, 0.5, 0.175, 0.08, 0.02, True, 0.9)
    args = (model, q, dq, stance, R, RNG.normal(0, 0.1, 3), RNG.normal(0, 0.5, 3), RNG.normal(0, 0.5, 3), grf,
            start, footholds, phase)
    _close(*_both(LK.torque_tick, *args), tol=1e-10)
    _close(*_both(LK.swing_feedforward, PARAMS[1], *q[:3], *dq[:3], 1.0, -2.0, 3.0, 0.5, -1.0, -9.7, 1e-6), 1e-10)
    _close(*_both(LK.nonlinear_torques, PARAMS[2], *q[3:6], *dq[3:6], 0.1, 0.2, -9.8), 1e-10)
    _close(*_both(LK.jdot_qdot, PARAMS[3], *q[6:9], *dq[6:9]), 1e-10)


def test_estimator_kernels_equal_their_python_source():
    cfg = EstimatorConfig()
    est = LinearKalmanEstimator(LEGS, cfg)
    q, dq, R = _state()
    quat = matrix_to_quat(R)
    A = RNG.normal(size=(18, 18))
    P = A @ A.T * 1e-3 + 1e-4 * np.eye(18)
    args = (est.model, RNG.normal(0, 0.3, 18), P, quat, RNG.normal(0, 1, 3) + [0, 0, 9.81], RNG.normal(0, 1, 3), q,
            dq, RNG.random(4), 0.0025)
    _close(*_both(EK.filter_step, *args), tol=1e-10)
    # the attitude through geometry's one quaternion and Euler convention: back to the rotation it came
    # from, and its (roll, pitch, yaw) the ZYX angles of that rotation
    _, _, R_out, extras = EK.filter_step(*args)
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
    C = est._C
    K = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + np.diag(r))
    np.testing.assert_allclose(R_out, R, atol=1e-12)
    np.testing.assert_allclose(x, xp + K @ (y - C @ xp), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(P, (np.eye(18) - K @ C) @ Pp, rtol=1e-6, atol=1e-12)


def test_sparse_rows_rebuild_the_matrix():
    C = LinearKalmanEstimator(LEGS)._C
    cols, vals = sparse_rows(C)
    rebuilt = np.zeros_like(C)
    for r in range(C.shape[0]):
        for c, v in zip(cols[r], vals[r], strict=True):
            rebuilt[r, c] += v
    np.testing.assert_array_equal(rebuilt, C)


def test_arm_kernels_equal_their_python_source():
    nv, a0, dof = 26, 18, 6
    A = RNG.normal(size=(nv, nv))
    M = A @ A.T + nv * np.eye(nv)
    n, g_base = RNG.normal(size=nv), RNG.normal(size=6)
    for floating, keep in ((True, False), (True, True), (False, False)):
        _close(*_both(AK.floating_base_terms, M, n, g_base, a0, dof, floating, keep), tol=1e-10)
    q, dq = RNG.normal(size=dof), RNG.normal(size=dof)
    args = (M, n, g_base, a0, q + 0.1, RNG.normal(size=dof), RNG.normal(size=dof), q, dq, 150.0, 25.0, True, False,
            np.full(dof, 30.0))
    _close(*_both(AK.computed_torque_tick, *args), tol=1e-10)
    lo, hi = -np.ones(dof), np.ones(dof)
    _close(*_both(AK.advance_reference, q, dq, RNG.normal(size=dof), 0.002, 0.05, q, lo, hi, 0.2), tol=1e-12)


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
    from quadtrack.geometry import rot_z
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.locomotion.footholds import raibert_footholds
    from quadtrack.locomotion.plan_inputs import plan_inputs
    from quadtrack.locomotion.srb_model import state_vector

    ctrl = LocomotionController()
    c, walk, fc = ctrl.config, ctrl.walk, ctrl.footholds_config
    q, _, R = _state()
    rpy = matrix_to_euler_zyx(R)[::-1].copy()
    p, v, w = RNG.normal(0, 0.3, 3) + [0, 0, 0.4], RNG.normal(0, 0.3, 3), RNG.normal(0, 0.5, 3)
    target, now, dt_cmd = RNG.normal(0, 0.3, 3), RNG.normal(0, 0.3, 3), 0.01
    cmd, x0, schedule, footholds, feet, valid = plan_inputs(ctrl._plan_model, t, target, now, dt_cmd, p, v, R, rpy,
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


@pytest.mark.skipif(not ENABLED, reason="Numba types only compiled calls")
def test_a_record_is_typed_as_numba_types_its_fields():
    """``jit.record`` keeps a record's type per instance: the type Numba gives the same tuple, and a
    new record with other field types gets its own."""
    from numba.core.typing.typeof import Purpose, _typeof_tuple, typeof

    model = LK.LegTickModel(PARAMS, LegControlConfig().gain_rows(), 0.5, 0.175, 0.08, 0.02, True, 0.9)
    assert typeof(model, Purpose.argument) == _typeof_tuple(model, None)
    assert typeof(model, Purpose.argument) is typeof(model, Purpose.argument)
    other = model._replace(params=np.asfortranarray(PARAMS))
    assert typeof(other, Purpose.argument) == _typeof_tuple(other, None) != typeof(model, Purpose.argument)
