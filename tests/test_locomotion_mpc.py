"""SRB model, condensed QP, QP backends and the MPC controller's fallback."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from oracle_srb import reference_trajectory, state_vector
from quadtrack.errors import ConfigError, SolverError
from quadtrack.geometry import rot_z, skew
from quadtrack.locomotion.mpc import (
    STATUS_LAST_PLAN,
    STATUS_OK,
    STATUS_WEIGHT_SPLIT,
    ConvexMpc,
    MpcConfig,
    weight_split_forces,
)
from quadtrack.locomotion.mpc_problem import (
    BodyCommand,
    MpcProblemConfig,
    build_mpc_qp,
)
from quadtrack.locomotion.qp_solvers import QpSolver, available_backends, kkt_residuals, make_solver
from quadtrack.locomotion.srb_model import GRAV, NU, NX, OMEGA, POS, THETA, VEL, SrbParams

FEET = np.array([[0.24, 0.134, -0.38], [0.24, -0.134, -0.38], [-0.24, 0.134, -0.38], [-0.24, -0.134, -0.38]])
SRB = SrbParams()


def trot_contacts(horizon: int, phase_steps: int = 5, offset: int = 0) -> np.ndarray:
    contacts = np.zeros((horizon, 4), dtype=bool)
    for k in range(horizon):
        a = ((k + offset) // phase_steps) % 2 == 0
        contacts[k] = [a, not a, not a, a]
    return contacts


def continuous_dynamics(yaw: float, r_feet: np.ndarray, params: SrbParams) -> tuple[np.ndarray, np.ndarray]:
    """An oracle of ``srb_model``'s equations written as matrices: ``(A_c (13, 13), B_c (13, 12))``
    about heading ``yaw`` (rad), ``r_feet`` (4, 3) the feet relative to the CoM, world axes (m)."""
    Rz = rot_z(yaw)
    A = np.zeros((NX, NX))
    A[THETA, OMEGA] = Rz.T
    A[POS, VEL] = np.eye(3)
    A[11, GRAV] = -1.0
    I_world_inv = Rz @ np.linalg.inv(params.inertia_matrix) @ Rz.T
    B = np.zeros((NX, NU))
    for i in range(4):
        B[OMEGA, 3 * i:3 * i + 3] = I_world_inv @ skew(np.asarray(r_feet[i], float))
        B[VEL, 3 * i:3 * i + 3] = np.eye(3) / params.mass
    return A, B


def discrete_dynamics(yaw: float, r_feet: np.ndarray, params: SrbParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold of :func:`continuous_dynamics` (``A^3 = 0``): ``A_d = I + A dt + A^2 dt^2 / 2``,
    ``B_d = (I dt + A dt^2 / 2 + A^2 dt^3 / 6) B``."""
    A, B = continuous_dynamics(yaw, r_feet, params)
    A2, eye = A @ A, np.eye(NX)
    return eye + A * dt + A2 * (dt * dt / 2.0), (eye * dt + A * (dt * dt / 2.0) + A2 * (dt ** 3 / 6.0)) @ B


def make_problem(mu: float = 0.6, vy: float = 0.0, roll: float = 0.03, horizon: int = 10):
    cfg = MpcProblemConfig(horizon=horizon, mu=mu)
    x0 = state_vector([roll, -0.02, 0.1], [0.0, 0.0, 0.37], [0.1, -0.05, 0.0], [0.1, 0.0, 0.0])
    x_ref = reference_trajectory(x0, BodyCommand(vx=0.4, vy=vy, yaw_rate=0.3), cfg.horizon, cfg.dt)
    return build_mpc_qp(x0, x_ref, FEET, trot_contacts(cfg.horizon), SRB, cfg), cfg


def test_zero_order_hold_is_exact():
    A, B = continuous_dynamics(0.4, FEET, SRB)
    assert np.allclose(np.linalg.matrix_power(A, 3), 0.0)
    dt = 0.03
    M = np.zeros((NX + 12, NX + 12))
    M[:NX, :NX], M[:NX, NX:] = A, B
    E = expm(M * dt)
    Ad, Bd = discrete_dynamics(0.4, FEET, SRB, dt)
    assert np.allclose(Ad, E[:NX, :NX], atol=1e-12)
    assert np.allclose(Bd, E[:NX, NX:], atol=1e-12)


def test_standing_forces_are_an_equilibrium():
    """Weight split under four feet below the CoM keeps v and omega constant."""
    A, B = continuous_dynamics(0.0, FEET, SRB)
    x = state_vector([0, 0, 0], [0, 0, 0.38], [0, 0, 0], [0, 0, 0])
    u = weight_split_forces(np.ones(4, bool), SRB.mass, SRB.gravity).reshape(-1)
    assert np.allclose(A @ x + B @ u, 0.0, atol=1e-9)


def test_condensed_prediction_matches_rollout():
    qp, cfg = make_problem()
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 30.0, qp.n)
    U = qp.full_input(x)
    pred = qp.predicted_states(x)
    state = qp.x0.copy()
    for k in range(cfg.horizon):
        yaw = qp.x0[2] if k == 0 else qp.x_ref[k - 1, 2]
        Ad, Bd = discrete_dynamics(yaw, FEET, SRB, cfg.dt)
        state = Ad @ state + Bd @ U[k].reshape(-1)
        assert np.allclose(pred[k], state, atol=1e-9)
    # swing feet carry no variable and therefore no force
    contacts = trot_contacts(cfg.horizon)
    assert np.all(U[~contacts] == 0.0)
    assert qp.n == 3 * int(contacts.sum())


def test_hessian_and_gradient_match_the_cost():
    qp, cfg = make_problem()
    w = np.tile(cfg.weights.state_diagonal(), cfg.horizon)
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 20.0, qp.n)

    def cost(u):
        e = qp.A_qp @ qp.x0 + qp.B_qp @ u - qp.x_ref.reshape(-1)
        return e @ (w * e) + cfg.weights.force * u @ u

    assert np.allclose(qp.H, qp.H.T)
    assert np.linalg.eigvalsh(qp.H).min() > 0
    c0 = cost(np.zeros(qp.n))
    assert np.isclose(cost(x), c0 + qp.objective(x), rtol=1e-9)


def test_reference_integrates_the_command():
    x0 = state_vector([0.1, 0.1, 0.5], [1.0, 2.0, 0.3], [0, 0, 0], [0, 0, 0])
    cmd = BodyCommand(vx=0.5, vy=0.0, yaw_rate=0.0, height=0.4)
    ref = reference_trajectory(x0, cmd, 10, 0.03)
    assert np.allclose(ref[:, :2], 0.0)  # zero roll and pitch
    assert np.allclose(ref[:, 5], 0.4)
    assert np.allclose(ref[-1, 3:5], [1.0, 2.0] + 0.5 * 0.3 * np.array([np.cos(0.5), np.sin(0.5)]))
    turning = reference_trajectory(x0, BodyCommand(vx=0.5, yaw_rate=1.0), 10, 0.03)
    assert np.isclose(turning[-1, 2], 0.5 + 0.3)
    assert np.allclose(turning[:, 8], 1.0)


@pytest.mark.parametrize("backend", available_backends())
@pytest.mark.parametrize("mu", [0.6, 0.15])
def test_backend_solution_satisfies_kkt(backend, mu):
    qp, _ = make_problem(mu=mu, vy=0.3, roll=0.1)
    sol = make_solver(backend).solve(qp)
    # first-order and interior point methods stop near, not on, the active constraints
    tol, active_tol = {"osqp": (1e-3, 1e-3), "piqp": (1e-5, 1e-4)}.get(backend, (1e-6, 1e-5))
    kkt = kkt_residuals(qp, sol.x, active_tol=active_tol)
    assert kkt["primal_violation"] < tol * 100
    assert kkt["stationarity"] < tol * 10


def test_low_friction_problem_has_active_constraints():
    qp, _ = make_problem(mu=0.15, vy=0.3, roll=0.1)
    x = make_solver("daqp").solve(qp).x
    Ax = qp.A @ x
    active = np.sum(np.isclose(Ax, 0.0, atol=1e-6))
    assert active > 0  # the KKT test above then exercises non-zero multipliers


@pytest.mark.parametrize("mu", [0.6, 0.15])
def test_backends_agree(mu):
    qp, _ = make_problem(mu=mu, vy=0.3, roll=0.1)
    names = available_backends()
    assert "daqp" in names
    ref = make_solver("daqp").solve(qp)
    scale = 1.0 + np.abs(ref.x).max()
    for name in names:
        sol = make_solver(name).solve(qp)
        tol = 2e-3 if name == "osqp" else 1e-5
        assert np.abs(sol.x - ref.x).max() / scale < tol, name
        assert abs(sol.objective - ref.objective) <= tol * (1.0 + abs(ref.objective)), name


def test_warm_start_gives_the_same_solution():
    qp, _ = make_problem(mu=0.15, vy=0.3)
    for name in available_backends():
        solver = make_solver(name)
        cold = solver.solve(qp)
        warm = solver.solve(qp, warm_start=cold.x)
        tol = 2e-3 if name == "osqp" else 1e-6
        assert np.abs(warm.x - cold.x).max() / (1.0 + np.abs(cold.x).max()) < tol


def test_infeasible_problem_raises_solver_error():
    qp, _ = make_problem()
    # consistent bounds, but fx >= 20 N needs fz >= 20 / mu > 20 N = f_max: pyramid infeasible
    qp.lb[0], qp.ub[0], qp.ub[2] = 20.0, 30.0, 20.0
    for name in available_backends():
        with pytest.raises(SolverError):
            make_solver(name).solve(qp)
    qp.lb[2], qp.ub[2] = 10.0, 5.0  # crossed bounds are refused before any backend runs
    with pytest.raises(SolverError):
        make_solver("proxsuite").solve(qp)


def test_unknown_backend_is_a_config_error():
    with pytest.raises(ConfigError):
        make_solver("qpfoo")


class FailingSolver(QpSolver):
    """Succeeds ``n_ok`` times through daqp, then fails."""

    name = "failing"

    def __init__(self, n_ok: int) -> None:
        self.n_ok = n_ok
        self.inner = make_solver("daqp")

    def _solve(self, problem, warm_start):
        if self.n_ok <= 0:
            raise SolverError("forced failure")
        self.n_ok -= 1
        solution = self.inner.solve(problem, warm_start)
        return solution.x, solution.iterations


def _standing_state():
    return state_vector([0, 0, 0], [0, 0, 0.38], [0, 0, 0], [0, 0, 0])


def test_standing_mpc_carries_the_weight():
    mpc = ConvexMpc(SRB, MpcConfig())
    feet = FEET + np.array([0, 0, 0.38])
    out = mpc.update(0.0, _standing_state(), feet, np.ones((10, 4), bool), BodyCommand(height=0.38))
    assert out.status == STATUS_OK
    assert np.isclose(out.forces[:, 2].sum(), SRB.mass * SRB.gravity, rtol=0.02)
    assert np.allclose(out.forces[:, :2], 0.0, atol=1.0)


def test_forced_failure_replays_last_plan_then_splits_the_weight():
    config = MpcConfig(plan_age_limit_s=0.05)
    mpc = ConvexMpc(SRB, config, solver=FailingSolver(n_ok=1))
    feet = FEET + np.array([0, 0, 0.38])
    x0 = _standing_state()
    contacts = trot_contacts(10)
    first = mpc.update(0.0, x0, feet, contacts, BodyCommand(vx=0.3, height=0.38))
    assert first.status == STATUS_OK
    # 0.03 s later (one MPC step): same stance phase -> the plan's step 1 is replayed
    second = mpc.update(0.03, x0, feet, trot_contacts(10, offset=1), BodyCommand(vx=0.3, height=0.38))
    assert second.status == STATUS_LAST_PLAN
    assert np.allclose(second.forces, first.plan[1])
    # beyond the age limit -> weight split on the current stance feet, logged
    third = mpc.update(0.09, x0, feet, trot_contacts(10, offset=3), BodyCommand(vx=0.3, height=0.38))
    assert third.status == STATUS_WEIGHT_SPLIT
    stance = trot_contacts(10, offset=3)[0]
    assert np.allclose(third.forces, weight_split_forces(stance, SRB.mass, SRB.gravity))
    assert np.isclose(third.forces[:, 2].sum(), SRB.mass * SRB.gravity)
    assert np.all(third.forces[~stance] == 0.0)
    assert mpc.failures == 2
    assert [e[1] for e in mpc.events] == [STATUS_LAST_PLAN, STATUS_WEIGHT_SPLIT]


def test_stance_change_forbids_replay():
    mpc = ConvexMpc(SRB, MpcConfig(plan_age_limit_s=0.2), solver=FailingSolver(n_ok=1))
    feet = FEET + np.array([0, 0, 0.38])
    mpc.update(0.0, _standing_state(), feet, trot_contacts(10), BodyCommand(height=0.38))
    # 0.15 s later the other diagonal is in stance: the old plan's step 5 loads it, replay is allowed
    out = mpc.update(0.15, _standing_state(), feet, trot_contacts(10, offset=5), BodyCommand(height=0.38))
    assert out.status == STATUS_LAST_PLAN
    # a stance that the plan never had (all four feet) must not replay
    out = mpc.update(0.16, _standing_state(), feet, np.ones((10, 4), bool), BodyCommand(height=0.38))
    assert out.status == STATUS_WEIGHT_SPLIT


def test_nonfinite_state_falls_back():
    mpc = ConvexMpc(SRB, MpcConfig())
    x0 = _standing_state()
    x0[3] = np.nan
    out = mpc.update(0.0, x0, FEET, np.ones((10, 4), bool), BodyCommand())
    assert out.status == STATUS_WEIGHT_SPLIT
    assert np.all(np.isfinite(out.forces))


def test_daqp_matches_an_independent_scipy_solve():
    """A short-horizon MPC QP solved by scipy's SLSQP (no QP library) gives daqp's solution."""
    from scipy.optimize import minimize

    cfg = MpcProblemConfig(horizon=3, mu=0.3)
    x0 = state_vector([0.05, -0.03, 0.1], [0.0, 0.0, 0.37], [0.2, 0.0, 0.1], [0.1, 0.1, 0.0])
    x_ref = reference_trajectory(x0, BodyCommand(vx=0.5, vy=0.3, yaw_rate=0.3), 3, cfg.dt)
    qp = build_mpc_qp(x0, x_ref, FEET, trot_contacts(3, phase_steps=2), SRB, cfg)
    ref = make_solver("daqp").solve(qp)
    scale = 100.0  # forces of O(100 N): solve for x / scale so SLSQP's tolerances bite
    rows = np.vstack([qp.A, -qp.A])
    bounds = np.concatenate([qp.ubA, -qp.lbA])
    finite = np.isfinite(bounds)
    cons = {"type": "ineq", "fun": lambda z: bounds[finite] - rows[finite] @ (scale * z),
            "jac": lambda z: -scale * rows[finite]}
    res = minimize(lambda z: qp.objective(scale * z), np.ones(qp.n),
                   jac=lambda z: scale * (qp.H @ (scale * z) + qp.g), constraints=[cons],
                   bounds=list(zip(qp.lb / scale, qp.ub / scale, strict=True)), method="SLSQP",
                   options={"ftol": 1e-12, "maxiter": 500})
    # SLSQP may stop with "positive directional derivative" at the limit of its precision; the
    # comparison below is the test
    assert res.success or res.status == 8, res.message
    assert np.abs(scale * res.x - ref.x).max() < 1e-3 * (1.0 + np.abs(ref.x).max())
    assert qp.objective(scale * res.x) >= ref.objective - 1e-6 * (1.0 + abs(ref.objective))


def _step_by_step_condensing(x0, x_ref, r_feet, srb, cfg):
    """``A_qp``, ``B_full`` by the recursion X_k = A_k X_{k-1} + B_k u_k on srb_model's discretisation
    (the form the closed-form, vectorised condensing replaced)."""
    N = cfg.horizon
    A_qp, B_full = np.zeros((N * NX, NX)), np.zeros((N * NX, N * 12))
    A_prev = np.eye(NX)
    for k in range(N):
        yaw = x0[2] if k == 0 else x_ref[k - 1, 2]
        Ad, Bd = discrete_dynamics(yaw, r_feet[k], srb, cfg.dt)
        rows = slice(k * NX, (k + 1) * NX)
        A_qp[rows] = A_prev = Ad @ A_prev
        if k > 0:
            B_full[rows, :k * 12] = Ad @ B_full[(k - 1) * NX:k * NX, :k * 12]
        B_full[rows, k * 12:(k + 1) * 12] = Bd
    return A_qp, B_full


@pytest.mark.parametrize("horizon", [1, 4, 10])
def test_vectorised_condensing_equals_the_step_by_step_recursion(horizon):
    rng = np.random.default_rng(horizon)
    cfg = MpcProblemConfig(horizon=horizon)
    for _ in range(5):
        x0 = state_vector(rng.normal(0, 0.05, 3) + [0, 0, rng.uniform(-3, 3)], [0.1, 0.2, 0.4],
                          rng.normal(0, 0.3, 3), rng.normal(0, 0.5, 3))
        x_ref = reference_trajectory(x0, BodyCommand(vx=0.4, vy=-0.1, yaw_rate=rng.normal(0, 1.0)),
                                     horizon, cfg.dt)
        r_feet = FEET + rng.normal(0, 0.05, (horizon, 4, 3))
        contacts = rng.random((horizon, 4)) < 0.6
        contacts[0, 0] = True
        qp = build_mpc_qp(x0, x_ref, r_feet, contacts, SRB, cfg)
        A_qp, B_full = _step_by_step_condensing(x0, x_ref, r_feet, SRB, cfg)
        B_qp = B_full[:, qp.var_index]
        assert np.allclose(qp.A_qp, A_qp, rtol=0, atol=1e-12)
        assert np.allclose(qp.B_qp, B_qp, rtol=0, atol=1e-12)
        L = np.tile(cfg.weights.state_diagonal(), horizon)
        H = 2.0 * (B_qp.T @ (B_qp * L[:, None]) + cfg.weights.force * np.eye(qp.n))
        g = 2.0 * (B_qp * L[:, None]).T @ (A_qp @ x0 - x_ref.reshape(-1))
        assert np.allclose(qp.H, H, rtol=1e-10, atol=1e-12)
        assert np.allclose(qp.g, g, rtol=1e-10, atol=1e-9)
        assert qp.A.shape == (4 * qp.n // 3, qp.n) and qp.lb.shape == qp.ub.shape == (qp.n,)


def test_vectorised_reference_equals_the_step_by_step_integration():
    from quadtrack.geometry import rot_z

    rng = np.random.default_rng(11)
    for _ in range(10):
        x0 = state_vector([0.01, -0.02, rng.uniform(-3, 3)], rng.normal(0, 1, 3), [0, 0, 0.1], [0.2, 0, 0])
        cmd = BodyCommand(vx=rng.normal(0, 0.5), vy=rng.normal(0, 0.3), yaw_rate=rng.normal(0, 1), height=0.42)
        origin = None if rng.random() < 0.3 else rng.normal(0, 1, 3)
        yaw, pos = x0[2], x0[3:6].copy()
        if origin is not None:
            pos[:2], yaw = origin[:2], origin[2]
        ref = reference_trajectory(x0, cmd, 10, 0.03, origin)
        v_body = np.array([cmd.vx, cmd.vy, 0.0])
        for k in range(10):
            yaw_next = yaw + cmd.yaw_rate * 0.03
            pos = pos + rot_z(0.5 * (yaw + yaw_next)) @ v_body * 0.03
            yaw = yaw_next
            expected = np.concatenate([[0, 0, yaw], [pos[0], pos[1], 0.42], [0, 0, cmd.yaw_rate],
                                       rot_z(yaw) @ v_body, [x0[12]]])
            assert np.allclose(ref[k], expected, rtol=0, atol=1e-12)


class SlowSolver(QpSolver):
    """daqp, then ``delay_s`` of wall time (a QP that finishes after its deadline)."""

    name = "slow"

    def __init__(self, delay_s: float) -> None:
        self.inner, self.delay_s = make_solver("daqp"), delay_s

    def _solve(self, problem, warm_start):
        import time

        solution = self.inner.solve(problem, warm_start)
        out = solution.x, solution.iterations
        time.sleep(self.delay_s)
        return out


def test_a_solve_over_its_time_budget_falls_back_to_the_last_plan():
    feet = FEET + np.array([0, 0, 0.38])
    x0, cmd = _standing_state(), BodyCommand(vx=0.3, height=0.38)
    mpc = ConvexMpc(SRB, MpcConfig(solve_budget_ms=50.0))
    solver = SlowSolver(0.0)
    mpc.solver = solver
    first = mpc.update(0.0, x0, feet, trot_contacts(10), cmd)
    assert first.status == STATUS_OK
    solver.delay_s = 0.06  # 60 ms: over the 50 ms budget
    late = mpc.update(0.03, x0, feet, trot_contacts(10, offset=1), cmd)
    assert late.status == STATUS_LAST_PLAN and "budget" in late.message
    assert np.allclose(late.forces, first.plan[1])
    # without a budget the same late solution is used
    mpc_free = ConvexMpc(SRB, MpcConfig(), solver=SlowSolver(0.06))
    assert mpc_free.update(0.0, x0, feet, trot_contacts(10), cmd).status == STATUS_OK
    with pytest.raises(ConfigError, match="solve_budget_ms"):
        MpcConfig(solve_budget_ms=0.0)


@pytest.mark.parametrize("margin", [1.0, 0.85])
def test_forces_stay_inside_the_friction_cone_with_its_margin(margin):
    """A demanding command on a slippery floor: every planned force's tangential resultant stays
    within ``margin mu f_z`` (the pyramid is inscribed in the cone), and the bound is reached."""
    mu = 0.3
    cfg = MpcProblemConfig(mu=mu, friction_margin=margin)
    x0 = state_vector([0.05, -0.02, 0.1], [0.0, 0.0, 0.37], [0.8, -0.3, 0.0], [0.1, 0.0, 0.4])
    x_ref = reference_trajectory(x0, BodyCommand(vx=-0.6, vy=0.6, yaw_rate=-0.8), cfg.horizon, cfg.dt)
    qp = build_mpc_qp(x0, x_ref, FEET, trot_contacts(cfg.horizon), SRB, cfg)
    U = qp.full_input(make_solver("daqp").solve(qp).x).reshape(-1, 3)
    loaded = U[:, 2] > 1.0
    ratio = np.hypot(U[loaded, 0], U[loaded, 1]) / U[loaded, 2]
    assert ratio.max() <= margin * mu + 1e-6
    assert ratio.max() >= 0.95 * margin * mu / np.sqrt(2.0)  # the constraint is active
