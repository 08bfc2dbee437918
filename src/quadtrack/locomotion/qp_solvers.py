"""QP backends behind one interface: ``QpSolver.solve(problem, warm_start) -> QpSolution``.

Every backend solves the same ``QpProblem`` (``mpc_problem``)::

    min 0.5 x^T H x + g^T x   s.t.   lbA <= A x <= ubA,   lb <= x <= ub

and raises ``SolverError`` when it reports anything but an optimal solution or returns a non-finite
one, so the caller (``mpc.ConvexMpc``) has one failure path.  Backends:

* ``daqp``: dual active set, dense; warm start from the primal guess (sets the initial active set).
* ``proxsuite``: proximal ALM (ProxQP), dense, box constraints native; warm start primal.
* ``piqp``: proximal interior point, dense; no warm start (interior point methods gain little).
* ``osqp``: ADMM, sparse; warm start primal.  Loose-tolerance first-order method: its solutions
  agree with the others to about 1e-3 relative, not 1e-6.
* qpOASES (the paper's solver) has no package on the index this project installs from
  (``pip download qpoases`` finds none), so it is not offered.

``DEFAULT_BACKEND`` is the backend with the fastest MPC update, median and p99, in
``quadtrack bench mpc`` (all four apply the same forces); the figures per backend are in
``docs/locomotion.md``.
"""

from __future__ import annotations

import functools
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ConfigError, SolverError
from quadtrack.jit import all_finite, jit
from quadtrack.locomotion.mpc_problem import QpProblem

Array = np.ndarray

DEFAULT_BACKEND = "daqp"
_INF = 1e20  # finite stand-in for infinity where a backend wants finite bounds


@dataclass
class QpSolution:
    """A backend's optimal solution.

    Attributes:
        x: primal solution (n,).
        iterations: backend iterations (-1 where not reported).  solve_time_s: wall time of the call (s).
        backend: which backend solved it.
        problem: the QP solved.
        objective: ``0.5 x^T H x + g^T x``, computed on first access (the MPC never reads it).
    """

    x: Array
    iterations: int
    solve_time_s: float
    backend: str
    problem: QpProblem = field(repr=False)

    @functools.cached_property
    def objective(self) -> float:
        return self.problem.objective(self.x)


@jit
def bounds_crossed(lb, ub, lbA, ubA):
    """Whether some ``lb > ub`` or ``lbA > ubA`` (NaN compares false, as in numpy)."""
    for i in range(lb.size):
        if lb[i] > ub[i]:
            return True
    for i in range(lbA.size):
        if lbA[i] > ubA[i]:
            return True
    return False


@jit
def stack_bounds(lb, ub, lbA, ubA, big, bl, bu):
    """``bl = [lb; max(lbA, -big)]``, ``bu = [ub; min(ubA, big)]`` (daqp's bound layout)."""
    n = lb.size
    for i in range(n):
        bl[i] = lb[i]
        bu[i] = ub[i]
    for i in range(lbA.size):
        bl[n + i] = max(lbA[i], -big)
        bu[n + i] = min(ubA[i], big)


class QpSolver(ABC):
    """A QP backend.  ``solve`` raises ``SolverError`` unless it found an optimal, finite solution."""

    name: str = ""
    supports_warm_start: bool = False

    def solve(self, problem: QpProblem, warm_start: Array | None = None) -> QpSolution:
        if warm_start is not None and warm_start.shape != (problem.n,):
            warm_start = None
        if bounds_crossed(problem.lb, problem.ub, problem.lbA, problem.ubA):
            # some backends (proxsuite) iterate for tens of seconds on crossed bounds
            raise SolverError(f"{self.name}: a lower bound exceeds its upper bound; the QP is infeasible")
        t0 = time.perf_counter()
        try:
            x, iterations = self._solve(problem, warm_start)
        except SolverError:
            raise
        except (ValueError, RuntimeError, ArithmeticError) as exc:
            raise SolverError(f"{self.name}: backend error {type(exc).__name__}: {exc}") from exc
        elapsed = time.perf_counter() - t0
        if x is None or x.shape != (problem.n,) or not all_finite(x):
            raise SolverError(f"{self.name}: returned no finite solution for a QP with n={problem.n}")
        return QpSolution(x=x, iterations=iterations, solve_time_s=elapsed, backend=self.name, problem=problem)

    @abstractmethod
    def _solve(self, problem: QpProblem, warm_start: Array | None) -> tuple[Array | None, int]:
        """Return ``(x, iterations)``; raise ``SolverError`` on a non-optimal status."""


def _vector(a: Array) -> Array:
    """``a`` as C-contiguous float64, without a call when it already is (the usual case)."""
    if a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=np.float64)


class DaqpSolver(QpSolver):
    name = "daqp"
    supports_warm_start = True

    def __init__(self, primal_tol: float = 1e-6, iter_limit: int = 2000) -> None:
        import daqp

        self._daqp = daqp
        self.primal_tol = primal_tol
        self.iter_limit = iter_limit

    def _solve(self, problem, warm_start):
        # daqp reads leading bound entries beyond A's rows as simple bounds on x
        size = problem.lb.size + problem.lbA.size
        bl, bu = np.empty(size), np.empty(size)
        stack_bounds(_vector(problem.lb), _vector(problem.ub), _vector(problem.lbA), _vector(problem.ubA),
                     _INF, bl, bu)
        sense = np.zeros(size, dtype=np.int32)
        if warm_start is None:
            x, _fval, exitflag, info = self._daqp.solve(
                _vector(problem.H), _vector(problem.g), _vector(problem.A), bu, bl, sense,
                primal_tol=self.primal_tol, iter_limit=self.iter_limit)
        else:
            x, _fval, exitflag, info = self._daqp.solve(
                _vector(problem.H), _vector(problem.g), _vector(problem.A), bu, bl, sense,
                primal_tol=self.primal_tol, iter_limit=self.iter_limit, primal_start=_vector(warm_start))
        if exitflag != 1:
            raise SolverError(f"daqp: exit flag {exitflag} (1 = optimal; -1 infeasible, -2 cycling, "
                              f"-4 iteration limit)")
        return np.asarray(x, dtype=float), int(info.get("iterations", -1))


class ProxsuiteSolver(QpSolver):
    name = "proxsuite"
    supports_warm_start = True

    def __init__(self, eps_abs: float = 1e-8, max_iter: int = 1000) -> None:
        import proxsuite

        self._proxqp = proxsuite.proxqp
        self.eps_abs = eps_abs
        self.max_iter = max_iter

    def _solve(self, problem, warm_start):
        proxqp = self._proxqp
        n, m = problem.n, problem.A.shape[0]
        qp = proxqp.dense.QP(n, 0, m, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        if warm_start is not None:
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
        qp.init(problem.H, problem.g, None, None, problem.A,
                np.maximum(problem.lbA, -_INF), np.minimum(problem.ubA, _INF), problem.lb, problem.ub)
        if warm_start is not None:
            qp.solve(warm_start, None, None)
        else:
            qp.solve()
        status = qp.results.info.status
        if status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise SolverError(f"proxsuite: status {status} (PROXQP_SOLVED expected)")
        return np.array(qp.results.x, dtype=float), int(qp.results.info.iter)


class PiqpSolver(QpSolver):
    name = "piqp"
    supports_warm_start = False

    def __init__(self, eps_abs: float = 1e-8, eps_rel: float = 1e-9, max_iter: int = 250) -> None:
        import piqp

        self._piqp = piqp
        self.eps_abs = eps_abs
        self.eps_rel = eps_rel
        self.max_iter = max_iter

    def _solve(self, problem, warm_start):
        piqp = self._piqp
        solver = piqp.DenseSolver()
        solver.settings.eps_abs = self.eps_abs
        solver.settings.eps_rel = self.eps_rel
        solver.settings.max_iter = self.max_iter
        solver.settings.verbose = False
        # piqp takes infinite one-sided bounds natively; a large finite stand-in stalls it
        solver.setup(np.asfortranarray(problem.H), problem.g, None, None, np.asfortranarray(problem.A),
                     problem.lbA, problem.ubA, problem.lb, problem.ub)
        status = solver.solve()
        if status != piqp.PIQP_SOLVED:
            raise SolverError(f"piqp: status {status} (PIQP_SOLVED expected)")
        return np.array(solver.result.x, dtype=float), int(solver.result.info.iter)


class OsqpSolver(QpSolver):
    name = "osqp"
    supports_warm_start = True

    def __init__(self, eps_abs: float = 1e-6, eps_rel: float = 1e-6, max_iter: int = 20000) -> None:
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        self._sp = sp
        self.eps_abs = eps_abs
        self.eps_rel = eps_rel
        self.max_iter = max_iter

    def _solve(self, problem, warm_start):
        sp = self._sp
        n = problem.n
        P = sp.csc_matrix(np.triu(problem.H))
        A = sp.csc_matrix(np.vstack([problem.A, np.eye(n)]))
        lo = np.concatenate([problem.lbA, problem.lb])
        hi = np.concatenate([problem.ubA, problem.ub])
        solver = self._osqp.OSQP()
        solver.setup(P, problem.g, A, lo, hi, eps_abs=self.eps_abs, eps_rel=self.eps_rel,
                     max_iter=self.max_iter, polishing=False, verbose=False)
        if warm_start is not None:
            solver.warm_start(x=warm_start)
        result = solver.solve(raise_error=False)
        status = str(result.info.status).lower()
        if not status.startswith("solved") or "inaccurate" in status:
            raise SolverError(f"osqp: status '{result.info.status}' ('solved' expected)")
        return np.array(result.x, dtype=float), int(result.info.iter)


_BACKENDS: dict[str, type[QpSolver]] = {
    "daqp": DaqpSolver,
    "proxsuite": ProxsuiteSolver,
    "piqp": PiqpSolver,
    "osqp": OsqpSolver,
}


def available_backends() -> list[str]:
    """Backends whose Python package imports here."""
    names = []
    for name, cls in _BACKENDS.items():
        try:
            cls()
        except ImportError:
            continue
        names.append(name)
    return names


def make_solver(name: str = DEFAULT_BACKEND, **settings) -> QpSolver:
    """Construct a backend by name (``available_backends()``); ``settings`` go to its constructor."""
    if name not in _BACKENDS:
        raise ConfigError(f"unknown QP backend '{name}'; choose one of {sorted(_BACKENDS)}")
    try:
        return _BACKENDS[name](**settings)
    except ImportError as exc:
        raise ConfigError(f"QP backend '{name}' is not installed ({exc}); "
                          f"installed: {available_backends()}") from exc


def kkt_residuals(problem: QpProblem, x: Array, active_tol: float = 1e-5) -> dict[str, float]:
    """Solver-independent optimality check of a candidate ``x``.

    Primal feasibility is the largest bound or row violation.  Multipliers are recovered on the
    constraints active within ``active_tol`` by non-negative least squares on the stationarity
    condition ``H x + g + sum_j lambda_j s_j a_j = 0`` (``s_j = +1`` on an upper, ``-1`` on a lower
    bound), which enforces dual feasibility ``lambda >= 0`` and complementarity by construction; the
    returned ``stationarity`` is the residual norm relative to ``max(1, |H x + g|)``.
    """
    from scipy.optimize import nnls

    Ax = problem.A @ x
    viol = max(
        float(np.max(problem.lb - x, initial=0.0)), float(np.max(x - problem.ub, initial=0.0)),
        float(np.max(problem.lbA - Ax, initial=0.0)), float(np.max(Ax - problem.ubA, initial=0.0)),
    )
    eye = np.eye(problem.n)
    cols = []
    for rows, vals, lo, hi in ((eye, x, problem.lb, problem.ub), (problem.A, Ax, problem.lbA, problem.ubA)):
        scale = 1.0 + np.abs(vals)
        for j in np.flatnonzero(np.abs(vals - hi) <= active_tol * scale):
            cols.append(rows[j])
        for j in np.flatnonzero(np.abs(vals - lo) <= active_tol * scale):
            cols.append(-rows[j])
    grad = problem.H @ x + problem.g
    if cols:
        C = np.array(cols).T
        _lam, resid = nnls(C, -grad, maxiter=50 * C.shape[1])
    else:
        resid = float(np.linalg.norm(grad))
    return {"primal_violation": viol, "stationarity": float(resid) / max(1.0, float(np.linalg.norm(grad)))}
