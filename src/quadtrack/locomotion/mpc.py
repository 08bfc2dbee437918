"""The convex MPC controller: state, feet, contact schedule, command -> ground reaction forces.

Each ``update`` builds the condensed QP with ``mpc_problem.build_mpc_qp`` (Di Carlo et al. 2018;
sec:mpc of the paper: mass and inertia of base plus arm) and solves it with a ``qp_solvers``
backend, warm started from the previous plan shifted by the elapsed time.  Only the first step's
forces are applied.

When the QP fails (``SolverError``: infeasible, iteration limit, non-finite), its solve took longer
than ``solve_budget_ms`` (a real-time loop cannot wait for it: its forces would be applied late), or
the state is non-finite, the controller does not stop: it applies, in order of preference,

1. the last valid plan, at the step that corresponds to the time elapsed since it was computed,
   if that plan is younger than ``plan_age_limit_s`` and loads exactly the feet now in stance;
2. otherwise a weight split ``f_i = (0, 0, m g / n_stance)`` on the stance feet.

Every fallback is logged (``logging`` warning) and counted (``ConvexMpc.failures``, ``events``).

Sign convention: the returned ``forces`` are ground reaction forces, world axes (N): the force the
ground exerts on foot ``i``.  The stance torque of eq:stance_leg_control is
``tau = J^T R_I_B^T (-f_i)`` (the leg pushes on the ground with ``-f_i``).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ConfigError, SolverError, require
from quadtrack.locomotion.mpc_kernels import (
    LEVER_BAD_INPUT,
    NO_ORIGIN,
    mpc_inputs_kernel,
    shift_plan_kernel,
)
from quadtrack.locomotion.mpc_problem import (
    BodyCommand,
    MpcProblemConfig,
    QpProblem,
    build_mpc_qp,
)
from quadtrack.locomotion.qp_solvers import DEFAULT_BACKEND, QpSolver, make_solver
from quadtrack.locomotion.srb_model import N_LEGS, NX, SrbParams

Array = np.ndarray
log = logging.getLogger(__name__)

STATUS_OK = "ok"
STATUS_LAST_PLAN = "fallback_last_plan"
STATUS_WEIGHT_SPLIT = "fallback_weight_split"


@dataclass(frozen=True)
class MpcConfig:
    """Controller settings.

    Attributes:
        problem: horizon, dt, friction, force bounds, weights.
        backend: QP backend name (``qp_solvers.available_backends()``).
        warm_start: warm start the backend from the shifted previous plan.
        plan_age_limit_s: oldest plan (s) the fallback may still replay.
        solve_budget_ms: longest solve (ms, wall time) whose solution is used; ``None``: no budget,
            so that a run does not depend on the machine's load (replays, the paper's figures).
    """

    problem: MpcProblemConfig = field(default_factory=MpcProblemConfig)
    backend: str = DEFAULT_BACKEND
    warm_start: bool = True
    plan_age_limit_s: float = 0.05
    solve_budget_ms: float | None = None

    def __post_init__(self) -> None:
        require(self.plan_age_limit_s >= 0, ConfigError,
                f"plan_age_limit_s must be >= 0 s, got {self.plan_age_limit_s}")
        require(self.solve_budget_ms is None or self.solve_budget_ms > 0, ConfigError,
                f"solve_budget_ms must be > 0 ms or null, got {self.solve_budget_ms}")


@dataclass
class MpcOutput:
    """Result of one update.

    Attributes:
        forces: ground reaction forces to apply now (4, 3), world axes (N).
        status: ``ok``, ``fallback_last_plan`` or ``fallback_weight_split``.
        build_ms, solve_ms: time spent building and solving the QP (ms).
        plan: the full force plan (N, 4, 3) when ``status == ok``, else ``None``.
        predicted: predicted states (N, 13) when ``status == ok``, else ``None`` (computed on first
            access from ``problem`` and ``solution``: the controller never reads it).
        message: why a fallback was taken ('' when ok).
        problem, solution: the QP and its solution (n,) when ``status == ok``.
    """

    forces: Array
    status: str
    build_ms: float
    solve_ms: float
    plan: Array | None = None
    message: str = ""
    problem: QpProblem | None = field(default=None, repr=False)
    solution: Array | None = field(default=None, repr=False)

    @functools.cached_property
    def predicted(self) -> Array | None:
        if self.problem is None or self.solution is None:
            return None
        return self.problem.predicted_states(self.solution)


class ConvexMpc:
    """Convex single-rigid-body MPC with fallback.

    Args:
        srb: lumped body parameters (mass incl. arm, inertia incl. arm nominal inertia).
        config: controller settings.
        solver: a backend instance; by default ``make_solver(config.backend)``.
    """

    def __init__(self, srb: SrbParams | None = None, config: MpcConfig | None = None,
                 solver: QpSolver | None = None) -> None:
        self.srb = srb or SrbParams()
        self.config = config or MpcConfig()
        self.solver = solver or make_solver(self.config.backend)
        self.failures = 0
        self.events: list[tuple[float, str, str]] = []  # (time s, status, message)
        self._plan: Array | None = None       # (N, 4, 3) last valid plan
        self._plan_time = -np.inf
        self._last_problem: QpProblem | None = None

    @property
    def horizon(self) -> int:
        return self.config.problem.horizon

    @property
    def dt(self) -> float:
        return self.config.problem.dt

    def reset(self) -> None:
        self._plan, self._plan_time = None, -np.inf

    def update(self, t: float, x0: Array, foot_positions: Array, contacts: Array,
               command: BodyCommand, origin: Array | None = None) -> MpcOutput:
        """Plan forces.

        Args:
            t: controller time (s); only differences matter (plan replay, warm start shift).
            x0: SRB state (13,) — see ``srb_model.com_state`` (CoM position, world velocities).
            foot_positions: world foot positions (m): (4, 3) now, or (N, 4, 3) per step (current
                positions for stance feet, planned footholds for feet that touch down later).
            contacts: (N, 4) bool stance schedule, row ``k`` for the interval ``[t + k dt, t + (k+1) dt)``.
            command: body-frame velocity, yaw rate, height.
            origin: ``(x, y, yaw)`` where the reference starts (``mpc_kernels.reference_kernel``); default
                the current state.
        """
        problem_config = self.config.problem
        N, dt = problem_config.horizon, problem_config.dt
        contacts = np.asarray(contacts, dtype=bool)
        if contacts.shape != (N, N_LEGS):  # (not require: its message would be formatted every call)
            raise ConfigError(f"contact schedule must be ({N}, 4), got {contacts.shape}")
        x0 = np.asarray(x0, dtype=float)
        foot_positions = np.asarray(foot_positions, dtype=float)
        t_build = time.perf_counter()
        build_ms = solve_ms = 0.0
        try:
            if x0.shape != (NX,):
                raise SolverError("MPC input state or foot positions are not finite")
            problem = self.build_problem(x0, foot_positions, contacts, command, origin, N, dt)
            build_ms = (time.perf_counter() - t_build) * 1e3
            warm = self._warm_start(t, problem) if self.config.warm_start else None
            solution = self.solver.solve(problem, warm)
            solve_ms = solution.solve_time_s * 1e3
            budget = self.config.solve_budget_ms
            if budget is not None and solve_ms > budget:
                raise SolverError(f"solve took {solve_ms:.2f} ms, over its {budget:g} ms budget")
        except SolverError as exc:
            build_ms = build_ms or (time.perf_counter() - t_build) * 1e3
            return self._fallback(t, contacts[0], str(exc), build_ms)
        plan = problem.full_input(solution.x)
        self._plan, self._plan_time, self._last_problem = plan, t, problem
        return MpcOutput(forces=plan[0].copy(), status=STATUS_OK, build_ms=build_ms, solve_ms=solve_ms,
                         plan=plan, problem=problem, solution=solution.x)

    def build_problem(self, x0: Array, foot_positions: Array, contacts: Array, command: BodyCommand,
                      origin: Array | None, N: int, dt: float) -> QpProblem:
        """The QP ``update`` solves (reference, lever arms, matrices), built apart from solving it;
        raises ``SolverError`` for a non-finite state or foot."""
        feet = foot_positions
        if feet.shape == (N_LEGS, 3):
            feet = feet.reshape(1, N_LEGS, 3)
        if feet.shape != (N, N_LEGS, 3) and feet.shape != (1, N_LEGS, 3):
            raise ConfigError(f"foot positions must be (4, 3) or ({N}, 4, 3), got {foot_positions.shape}")
        origin_arr = NO_ORIGIN if origin is None else np.ascontiguousarray(origin, dtype=float)
        if origin_arr.shape != (3,):
            raise ConfigError(f"reference origin must be (x, y, yaw), got shape {origin_arr.shape}")
        # one compiled call: finiteness, x_ref (mpc_kernels.reference_kernel), r_feet (the lever arms)
        x0 = np.ascontiguousarray(x0)
        x_ref, r_feet = np.empty((N, NX)), np.empty((N, N_LEGS, 3))
        status = mpc_inputs_kernel(x0, np.ascontiguousarray(feet), origin is not None, origin_arr,
                                   float(command.vx), float(command.vy), float(command.yaw_rate),
                                   float(command.height), float(command.pitch), float(dt), x_ref, r_feet)
        if status == LEVER_BAD_INPUT:
            raise SolverError("MPC input state or foot positions are not finite")
        # (non-finite lever arms, LEVER_BAD_ARMS, come from a non-finite origin: build_mpc_qp's ConfigError)
        return build_mpc_qp(x0, x_ref, r_feet, contacts, self.srb, self.config.problem)

    def _warm_start(self, t: float, problem: QpProblem) -> Array | None:
        if self._plan is None:
            return None
        shift = int(round((t - self._plan_time) / self.dt))
        if shift < 0 or shift >= self.horizon:
            return None
        # the plan advanced by shift steps, its last step repeated, at the QP's variables
        return shift_plan_kernel(self._plan, shift, problem.var_index)

    def _fallback(self, t: float, stance: Array, reason: str, build_ms: float) -> MpcOutput:
        self.failures += 1
        age = t - self._plan_time
        if self._plan is not None and 0.0 <= age <= self.config.plan_age_limit_s:
            k = min(int(age / self.dt), self.horizon - 1)
            forces = self._plan[k].copy()
            loaded = forces[:, 2] > 0.0
            if np.array_equal(loaded, stance):
                msg = f"QP failed ({reason}); replaying the plan of {age * 1e3:.0f} ms ago, step {k}"
                return self._record(t, STATUS_LAST_PLAN, msg, forces, build_ms)
            reason += "; the last plan loads other feet than the current stance"
        else:
            reason += "; no plan younger than the age limit"
        forces = weight_split_forces(stance, self.srb.mass, self.srb.gravity)
        return self._record(t, STATUS_WEIGHT_SPLIT, f"QP failed ({reason}); weight split", forces, build_ms)

    def _record(self, t: float, status: str, message: str, forces: Array, build_ms: float) -> MpcOutput:
        log.warning("MPC t=%.3f s: %s", t, message)
        self.events.append((t, status, message))
        return MpcOutput(forces=forces, status=status, build_ms=build_ms, solve_ms=0.0, message=message)


def weight_split_forces(stance: Array, mass: float, gravity: float) -> Array:
    """Vertical forces (4, 3) sharing the weight ``m g`` equally among the stance feet (zero if none)."""
    stance = np.asarray(stance, dtype=bool)
    forces = np.zeros((N_LEGS, 3))
    n = int(stance.sum())
    if n:
        forces[stance, 2] = mass * gravity / n
    return forces
