"""The compiled MPC kernels (``locomotion.mpc_kernels``) against the numpy construction they replaced.

The oracle below is the previous ``build_mpc_qp`` (closed-form ``A_qp, B_qp`` with numpy, then
``H = 2 (B^T L B + alpha I)``, ``g = 2 B^T L (A_qp x0 - X_ref)``) and the previous
``reference_trajectory``; the compiled results must agree to 1e-9 relative.  (The kernels are not
compared with their own source run by the interpreter: that checks the compiler, not the formula.)
"""

from __future__ import annotations

import numpy as np
import pytest

from oracle_srb import reference_trajectory, state_vector
from quadtrack.errors import ConfigError
from quadtrack.locomotion import mpc_kernels
from quadtrack.locomotion.mpc import STATUS_OK, STATUS_WEIGHT_SPLIT, ConvexMpc, MpcConfig
from quadtrack.locomotion.mpc_problem import (
    BodyCommand,
    MpcProblemConfig,
    build_mpc_qp,
)
from quadtrack.locomotion.qp_solvers import bounds_crossed, stack_bounds
from quadtrack.locomotion.srb_model import GRAV, NU, NX, OMEGA, POS, THETA, VEL, SrbParams

FEET = np.array([[0.24, 0.134, -0.38], [0.24, -0.134, -0.38], [-0.24, 0.134, -0.38], [-0.24, -0.134, -0.38]])
SRB = SrbParams(mass=26.3, inertia=((0.12, 0.003, -0.01), (0.003, 0.45, 0.002), (-0.01, 0.002, 0.47)))


def numpy_reference(x0, command, horizon, dt, origin=None):
    """The previous vectorised ``reference_trajectory``."""
    x_ref = np.zeros((horizon, NX))
    yaw, pos = float(x0[2]), np.array(x0[3:6], dtype=float)
    if origin is not None:
        pos[:2] = origin[:2]
        yaw = float(origin[2])
    vx, vy = float(command.vx), float(command.vy)
    steps = np.empty(horizon + 1)
    steps[0], steps[1:] = yaw, command.yaw_rate * dt
    yaws = np.add.accumulate(steps)
    mid = 0.5 * (yaws[:-1] + yaws[1:])
    cm, sm = np.cos(mid), np.sin(mid)
    dxy = np.empty((horizon + 1, 2))
    dxy[0] = pos[:2]
    dxy[1:, 0] = (cm * vx - sm * vy) * dt
    dxy[1:, 1] = (sm * vx + cm * vy) * dt
    xy = np.add.accumulate(dxy, axis=0)[1:]
    psi = yaws[1:]
    c, s = np.cos(psi), np.sin(psi)
    x_ref[:, 2] = psi
    x_ref[:, 3:5] = xy
    x_ref[:, 1] = command.pitch
    x_ref[:, 5] = command.height
    x_ref[:, 8] = command.yaw_rate
    x_ref[:, 9] = c * vx - s * vy
    x_ref[:, 10] = s * vx + c * vy
    x_ref[:, 12] = x0[12]
    return x_ref


def numpy_constants(srb, cfg):
    """The prediction's constant blocks: ``A_const`` (N, 13, 13) (``A_qp``'s blocks with the
    ``Theta <- omega`` block left to fill), ``B_const`` (N, 13, N, 12) (the p and v rows of
    ``B_qp``'s blocks), ``lower`` (N, N) (1 where k >= j) and ``lower_dt`` (dt where k >= j)."""
    N, dt = cfg.horizon, cfg.dt
    h2 = 0.5 * dt * dt
    # x_{k+1} from x_0 with no input: p += (k+1) dt v, v_z -= (k+1) dt g, p_z -= (k+1)^2 dt^2/2 g
    A_const = np.zeros((N, NX, NX))
    for k in range(N):
        A_const[k] = np.eye(NX)
        A_const[k, POS, VEL] = (k + 1) * dt * np.eye(3)
        A_const[k, 11, GRAV] = -(k + 1) * dt
        A_const[k, 5, GRAV] = -(k + 1) ** 2 * h2
    B_vel = np.tile(np.eye(3) * (dt / srb.mass), (1, 4))              # v rows of B_d, (3, 12)
    lower = np.tril(np.ones((N, N)))
    B_const = np.zeros((N, NX, N, NU))
    for j in range(N):
        pos = B_vel * (0.5 * dt)                                       # p rows of B_d
        for k in range(j, N):
            B_const[k, POS, j] = pos
            B_const[k, VEL, j] = B_vel
            pos = pos + dt * B_vel                                     # carried by A_{k+1}
    return A_const, B_const, lower, dt * lower


def numpy_condensed(x0, x_ref, r_feet, contacts, srb, cfg):
    """The previous numpy ``build_mpc_qp``: ``(A_qp, B_qp, H, g, var_index)``."""
    N, dt = cfg.horizon, cfg.dt
    A_const, B_const, lower, lower_dt = numpy_constants(srb, cfg)
    r = np.broadcast_to(np.asarray(r_feet, float), (N, 4, 3))
    yaws = np.empty(N)
    yaws[0] = x0[2]
    yaws[1:] = x_ref[:-1, 2]
    cy, sy = np.cos(yaws), np.sin(yaws)
    RzT = np.zeros((N, 3, 3))
    RzT[:, 0, 0], RzT[:, 0, 1], RzT[:, 1, 0], RzT[:, 1, 1], RzT[:, 2, 2] = cy, sy, -sy, cy, 1.0
    Rz = RzT.transpose(0, 2, 1)
    skews = np.zeros((N, 3, 4, 3))
    skews[:, 0, :, 1], skews[:, 0, :, 2] = -r[..., 2], r[..., 1]
    skews[:, 1, :, 0], skews[:, 1, :, 2] = r[..., 2], -r[..., 0]
    skews[:, 2, :, 0], skews[:, 2, :, 1] = -r[..., 1], r[..., 0]
    B_omega = (Rz @ np.linalg.inv(srb.inertia_matrix) @ RzT) @ skews.reshape(N, 3, NU)
    csum = np.cumsum(RzT, axis=0)
    A_blocks = A_const.copy()
    A_blocks[:, THETA, OMEGA] = dt * csum
    A_qp = A_blocks.reshape(N * NX, NX)
    T = (0.5 * dt * dt) * RzT[None, :] + (dt * dt) * (csum[:, None] - csum[None, :])
    T *= lower[:, :, None, None]
    B_blocks = B_const.copy()
    B_blocks[:, THETA] = (T @ B_omega[None]).transpose(0, 2, 1, 3)
    B_blocks[:, OMEGA] = lower_dt[:, None, :, None] * B_omega.transpose(1, 0, 2)[None]
    var_index = np.flatnonzero(np.repeat(np.asarray(contacts, bool).reshape(-1), 3))
    B_qp = B_blocks.reshape(N * NX, N * NU)[:, var_index]
    L = np.tile(cfg.weights.state_diagonal(), N)
    W = B_qp * np.sqrt(L)[:, None]
    H = W.T @ W
    H.flat[::var_index.size + 1] += cfg.weights.force
    H *= 2.0
    H = 0.5 * (H + H.T)
    g = 2.0 * (B_qp.T @ (L * (A_qp @ x0 - x_ref.reshape(-1))))
    return A_qp, B_qp, H, g, var_index


def assert_close(actual, expected, rtol=1e-9):
    """Entry-wise within ``rtol`` of the array's largest entry (entries of H span many decades)."""
    assert actual.shape == expected.shape
    scale = max(1e-300, float(np.abs(expected).max(initial=0.0)))
    err = float(np.abs(actual - expected).max(initial=0.0))
    assert err <= rtol * scale, f"max error {err:.3e} vs scale {scale:.3e}"


def schedules(horizon, rng):
    trot = np.array([[((k // 3) % 2 == 0), ((k // 3) % 2 == 1), ((k // 3) % 2 == 1), ((k // 3) % 2 == 0)]
                     for k in range(horizon)])
    one = np.zeros((horizon, 4), bool)
    one[:, rng.integers(4)] = True
    random = rng.random((horizon, 4)) < 0.5
    random[0, 0] = True
    swing_first = random.copy()
    swing_first[0] = False  # a step with no foot on the ground
    swing_first[-1, 2] = True
    return {"all_stance": np.ones((horizon, 4), bool), "trot": trot, "one_foot": one, "random": random,
            "no_stance_step": swing_first}


def random_case(rng, horizon, per_step_feet=True):
    cfg = MpcProblemConfig(horizon=horizon, dt=float(rng.uniform(0.01, 0.05)), mu=float(rng.uniform(0.2, 1.0)))
    x0 = state_vector(rng.normal(0, 0.1, 3) + [0, 0, rng.uniform(-np.pi, np.pi)], rng.normal(0, 1.0, 3) + [0, 0, 0.4],
                      rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3))
    cmd = BodyCommand(vx=float(rng.normal(0, 0.6)), vy=float(rng.normal(0, 0.3)),
                      yaw_rate=float(rng.normal(0, 1.0)), height=0.42)
    x_ref = reference_trajectory(x0, cmd, horizon, cfg.dt, None if rng.random() < 0.5 else rng.normal(0, 1, 3))
    shape = (horizon, 4, 3) if per_step_feet else (4, 3)
    r_feet = np.broadcast_to(FEET, shape) + rng.normal(0, 0.05, shape)
    return cfg, x0, x_ref, r_feet


@pytest.mark.parametrize("horizon", [1, 4, 10, 16])
def test_compiled_qp_equals_the_numpy_construction(horizon):
    rng = np.random.default_rng(100 + horizon)
    for trial in range(4):
        cfg, x0, x_ref, r_feet = random_case(rng, horizon, per_step_feet=trial % 2 == 0)
        for name, contacts in schedules(horizon, rng).items():
            qp = build_mpc_qp(x0, x_ref, r_feet, contacts, SRB, cfg)
            A_qp, B_qp, H, g, var_index = numpy_condensed(x0, x_ref, r_feet, contacts, SRB, cfg)
            assert np.array_equal(qp.var_index, var_index), name
            assert qp.n == var_index.size and qp.H.shape == (qp.n, qp.n)
            assert np.array_equal(qp.H, qp.H.T), name  # exactly symmetric, as before
            assert_close(qp.H, H)
            assert_close(qp.g, g)
            assert_close(qp.A_qp, A_qp)
            assert_close(qp.B_qp, B_qp)
            x = rng.normal(0, 40.0, qp.n)
            assert_close(qp.predicted_states(x), (A_qp @ x0 + B_qp @ x).reshape(horizon, NX))
            if qp.n:
                assert np.isclose(qp.objective(x), 0.5 * x @ H @ x + g @ x, rtol=1e-9, atol=1e-9 * abs(g @ x))


def test_reference_kernel_equals_the_numpy_reference():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x0 = state_vector([0.01, -0.02, rng.uniform(-4, 4)], rng.normal(0, 2, 3), [0, 0, 0.1], [0.2, 0, 0])
        cmd = BodyCommand(vx=rng.normal(0, 0.5), vy=rng.normal(0, 0.3), yaw_rate=rng.normal(0, 2), height=0.42,
                           pitch=rng.normal(0, 0.1))
        origin = None if rng.random() < 0.4 else rng.normal(0, 1, 3)
        horizon = int(rng.integers(1, 20))
        assert_close(reference_trajectory(x0, cmd, horizon, 0.03, origin),
                     numpy_reference(x0, cmd, horizon, 0.03, origin), rtol=1e-13)


def _update_inputs(rng, N=10):
    x0 = state_vector([0.02, -0.01, rng.uniform(-3, 3)], [0.3, -0.2, 0.41], rng.normal(0, 0.2, 3),
                      [0.3, 0.05, 0.0])
    feet = np.broadcast_to(FEET + [0.3, -0.2, 0.41], (N, 4, 3)) + rng.normal(0, 0.03, (N, 4, 3))
    return x0, feet


def _build_numpy(mpc, x0, foot_positions, contacts, command, origin, N, dt):
    """The NumPy steps ``ConvexMpc.build_problem`` replaced: reference, lever arms from the CoM moved by the
    reference's displacement, then ``build_mpc_qp``."""
    x_ref = reference_trajectory(x0, command, N, dt, origin)
    start = x0[3:5] if origin is None else np.asarray(origin, float)[:2]
    shift = np.zeros((N, 3))
    shift[1:, :2] = x_ref[:-1, 3:5] - start
    com = x0[3:6] + shift
    feet = np.broadcast_to(foot_positions, (N, 4, 3)) if foot_positions.shape == (4, 3) else foot_positions
    return build_mpc_qp(x0, x_ref, feet - com[:, None, :], contacts, mpc.srb, mpc.config.problem)


def test_update_fast_path_equals_the_numpy_path():
    """``ConvexMpc.build_problem`` (one compiled call for reference and lever arms) builds the same QP as
    the numpy steps it replaced, for held and per-step feet, with and without a reference origin."""
    rng = np.random.default_rng(5)
    mpc = ConvexMpc(SRB, MpcConfig())
    cmd = BodyCommand(vx=0.4, vy=0.1, yaw_rate=0.5, height=0.42)
    for contacts in schedules(10, rng).values():
        x0, feet = _update_inputs(rng)
        for f in (feet, np.ascontiguousarray(feet[0])):
            for origin in (None, x0[[3, 4, 2]] + [0.05, -0.02, 0.1]):
                fast = mpc.build_problem(x0, f, contacts, cmd, origin, 10, 0.03)
                slow = _build_numpy(mpc, x0, f, contacts, cmd, origin, 10, 0.03)
                assert_close(fast.x_ref, slow.x_ref, rtol=1e-13)
                assert_close(fast.H, slow.H, rtol=1e-12)
                assert_close(fast.g, slow.g, rtol=1e-12)
                assert np.array_equal(fast.var_index, slow.var_index)


def test_update_keeps_its_fallbacks_and_errors():
    rng = np.random.default_rng(9)
    x0, feet = _update_inputs(rng)
    contacts = np.ones((10, 4), bool)
    cmd = BodyCommand(height=0.41)
    mpc = ConvexMpc(SRB, MpcConfig())
    assert mpc.update(0.0, x0, feet, contacts, cmd).status == STATUS_OK
    bad_feet = feet.copy()
    bad_feet[3, 1, 2] = np.inf
    assert mpc.update(0.01, x0, bad_feet, contacts, cmd).status != STATUS_OK
    assert ConvexMpc(SRB, MpcConfig()).update(0.0, x0, bad_feet, contacts, cmd).status == STATUS_WEIGHT_SPLIT
    bad_x0 = x0.copy()
    bad_x0[7] = np.nan
    assert ConvexMpc(SRB, MpcConfig()).update(0.0, bad_x0, feet, contacts, cmd).status == STATUS_WEIGHT_SPLIT
    # a non-finite reference origin makes non-finite lever arms: build_mpc_qp's ConfigError, as before
    with pytest.raises(ConfigError):
        ConvexMpc(SRB, MpcConfig()).update(0.0, x0, feet, contacts, cmd, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="origin"):
        ConvexMpc(SRB, MpcConfig()).update(0.0, x0, feet, contacts, cmd, np.zeros(2))
    with pytest.raises(ConfigError, match="foot positions"):
        ConvexMpc(SRB, MpcConfig()).update(0.0, x0, feet[:3], contacts, cmd)
    # an origin given as a list is the same origin
    out_list = ConvexMpc(SRB, MpcConfig()).update(0.0, x0, feet, contacts, cmd, [0.3, -0.2, 0.05])
    out_arr = ConvexMpc(SRB, MpcConfig()).update(0.0, x0, feet, contacts, cmd, np.array([0.3, -0.2, 0.05]))
    assert_close(out_list.forces, out_arr.forces, rtol=1e-9)
    assert out_arr.predicted.shape == (10, NX)


def test_warm_start_kernel_equals_the_shifted_plan():
    rng = np.random.default_rng(2)
    plan = rng.normal(0, 30, (10, 4, 3))
    var_index = np.flatnonzero(rng.random(120) < 0.5)
    for shift in range(10):
        shifted = np.concatenate([plan[shift:], np.repeat(plan[-1:], shift, axis=0)])
        assert np.array_equal(mpc_kernels.shift_plan_kernel(plan, shift, var_index),
                              shifted.reshape(-1)[var_index])


def test_solver_helpers_equal_the_numpy_expressions():
    rng = np.random.default_rng(4)
    lb, ub = rng.normal(0, 1, 9), rng.normal(3, 1, 9)
    lbA = np.where(rng.random(12) < 0.5, -np.inf, rng.normal(0, 1, 12))
    ubA = np.where(rng.random(12) < 0.5, np.inf, rng.normal(3, 1, 12))
    bl, bu = np.empty(21), np.empty(21)
    stack_bounds(lb, ub, lbA, ubA, 1e20, bl, bu)
    assert np.array_equal(bl, np.concatenate([lb, np.maximum(lbA, -1e20)]))
    assert np.array_equal(bu, np.concatenate([ub, np.minimum(ubA, 1e20)]))
    for lo, hi in ((lb, ub), (ub, lb), (np.full(9, np.nan), ub)):
        for loA, hiA in ((lbA, ubA), (ubA + 10, lbA)):
            expected = bool(np.any(lo > hi) or np.any(loA > hiA))
            assert bounds_crossed(lo, hi, loA, hiA) == expected
