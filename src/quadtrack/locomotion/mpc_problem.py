"""Condensed QP of the convex SRB MPC (Di Carlo et al. 2018), built apart from any solver.

Over a horizon of ``N`` steps of ``dt`` the SRB dynamics (``srb_model``) are stacked as::

    X = A_qp x_0 + B_qp U,        X = [x_1; ...; x_N] (13N,),   U = [u_0; ...; u_{N-1}] (12N,)

with a step-varying ``A_k, B_k`` (heading of the reference, foot lever arms of that step).  The cost::

    J(U) = (X - X_ref)^T L (X - X_ref) + alpha U^T U

is written as ``0.5 U^T H U + g^T U`` with ``H = 2 (B_qp^T L B_qp + alpha I)`` and
``g = 2 B_qp^T L (A_qp x_0 - X_ref)``.

Constraints per stance foot and step (world axes, flat ground): the friction pyramid
``|f_x| <= mu_p f_z``, ``|f_y| <= mu_p f_z`` (``mu_p = friction_margin mu / sqrt(2)``, inscribed in
the friction cone with a margin: ``MpcProblemConfig.pyramid_mu``) as general rows ``lbA <= A U <= ubA``
and the normal force bounds ``f_min <= f_z <= f_max`` as box bounds.  Swing feet carry no force: their variables are
eliminated from the QP (``QpProblem.var_index`` says which full-input entry each QP variable is),
which also halves the problem size in a trot.

``H`` and ``g`` come from the compiled kernels of ``mpc_kernels`` (block sums over the lower
triangular structure of ``B_qp``, which is never formed); ``QpProblem.A_qp`` and ``B_qp`` are read
off the same kernels' prediction on first access, for diagnostics and tests.  ``build_mpc_qp`` is
the one front door: ``ConvexMpc`` and the tests both build their QPs with it, and no solver is
involved (``qp_solvers`` solves what it returns).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.jit import all_finite
from quadtrack.locomotion.mpc_kernels import condense_kernel, predict_kernel
from quadtrack.locomotion.srb_model import N_LEGS, NU, NX, SrbParams

Array = np.ndarray


@dataclass(frozen=True)
class MpcWeights:
    """Diagonal state weights ``L`` (per state, repeated each step) and input weight ``alpha``.

    Attributes:
        theta: roll, pitch, yaw (1/rad^2).  position: x, y, z (1/m^2).
        omega: world angular velocity (s^2/rad^2).  velocity: world linear velocity (s^2/m^2).
        force: ``alpha`` on every force component (1/N^2).
    """

    theta: tuple[float, float, float] = (20.0, 20.0, 10.0)
    position: tuple[float, float, float] = (10.0, 10.0, 60.0)
    omega: tuple[float, float, float] = (0.5, 0.5, 1.0)
    velocity: tuple[float, float, float] = (20.0, 20.0, 1.0)
    force: float = 1e-5

    def __post_init__(self) -> None:
        for name in ("theta", "position", "omega", "velocity"):
            value = getattr(self, name)
            require(len(value) == 3 and all(w >= 0 for w in value), ConfigError,
                    f"MPC weight {name} must be three values >= 0, got {value}")
        require(self.force > 0, ConfigError, f"MPC force weight must be > 0 (keeps H positive definite), "
                                             f"got {self.force}")

    def state_diagonal(self) -> Array:
        """The 13 diagonal entries of one step's ``L`` (no weight on the gravity state)."""
        return np.concatenate([self.theta, self.position, self.omega, self.velocity, [0.0]])


@dataclass(frozen=True)
class MpcProblemConfig:
    """Horizon, step, friction and force bounds of the MPC.

    Attributes:
        horizon: number of steps ``N``.
        dt: step length (s), 0.01-0.05.
        mu: the ground's friction coefficient the controller assumes: the least it expects to walk
            on (configured; the realistic profile sets the low end of its friction range, and a
            user the floor they know).  The simulator's own friction is never read.
        friction_margin: the fraction of the friction cone the forces may use.  The pyramid is
            inscribed in the cone, ``|f_x|, |f_y| <= friction_margin mu f_z / sqrt(2)``
            (:attr:`pyramid_mu`), so that a corner of the pyramid (both tangential components at
            their bound) stays inside ``|f_t| <= friction_margin mu f_z``: a stance foot that slips
            takes the body with it.
        f_min, f_max: normal force bounds of a stance foot (N).
        weights: cost weights.
    """

    horizon: int = 10
    dt: float = 0.03
    mu: float = 0.6
    friction_margin: float = 0.85
    f_min: float = 5.0
    f_max: float = 400.0
    weights: MpcWeights = field(default_factory=MpcWeights)

    def __post_init__(self) -> None:
        require(1 <= self.horizon <= 50, ConfigError, f"MPC horizon must be in [1, 50], got {self.horizon}")
        require(0.001 <= self.dt <= 0.1, ConfigError, f"MPC dt must be in [0.001, 0.1] s, got {self.dt}")
        require(0 < self.mu <= 2, ConfigError, f"friction coefficient must be in (0, 2], got {self.mu}")
        require(0 < self.friction_margin <= 1, ConfigError,
                f"friction_margin must be in (0, 1], got {self.friction_margin}")
        require(0 <= self.f_min < self.f_max, ConfigError,
                f"normal force bounds must satisfy 0 <= f_min < f_max, got [{self.f_min}, {self.f_max}] N")

    @property
    def pyramid_mu(self) -> float:
        """Bound of each tangential component per unit normal force: ``friction_margin mu / sqrt(2)``."""
        return self.friction_margin * self.mu / math.sqrt(2.0)


class Linearisation(NamedTuple):
    """What the prediction of a built QP needs: per-step ``Rz_k^T`` (N, 3, 3) and ``B_omega,k``
    (N, 3, 12) (``mpc_kernels``), the body and the problem settings."""

    rzt: Array
    b_omega: Array
    srb: SrbParams
    config: MpcProblemConfig


@dataclass
class QpProblem:
    """``min 0.5 x^T H x + g^T x  s.t.  lbA <= A x <= ubA,  lb <= x <= ub`` — plain arrays.

    Attributes:
        H: (n, n) symmetric positive definite.  g: (n,).
        A: (m, n).  lbA, ubA: (m,), ``-inf`` / ``inf`` where one-sided.
        lb, ub: (n,) box bounds.
        var_index: (n,) index of each QP variable in the full stacked input ``U`` (12N,).
        horizon: ``N``.
        x0: (13,), x_ref: (N, 13).
        linearisation: per-step dynamics behind ``predicted_states``, ``A_qp`` and ``B_qp``.
        A_qp: (13N, 13), B_qp: (13N, n) — the prediction ``X = A_qp x0 + B_qp x``, from the
            kernels on first access (diagnostics, tests).
    """

    H: Array
    g: Array
    A: Array
    lbA: Array
    ubA: Array
    lb: Array
    ub: Array
    var_index: Array
    horizon: int
    x0: Array
    x_ref: Array
    linearisation: Linearisation = field(repr=False)

    @property
    def n(self) -> int:
        return self.H.shape[0]

    def full_input(self, x: Array) -> Array:
        """Scatter a QP solution (n,) into the full force sequence (N, 4, 3) (zeros for swing feet)."""
        U = np.zeros(self.horizon * NU)
        U[self.var_index] = x
        return U.reshape(self.horizon, N_LEGS, 3)

    def predicted_states(self, x: Array) -> Array:
        """Predicted ``x_1 .. x_N`` (N, 13) for the QP solution ``x``: ``A_qp x0 + B_qp x``, by the
        step recursion (``mpc_kernels.predict_kernel``; no (13N, n) product)."""
        lin = self.linearisation
        X = np.empty((self.horizon, NX))
        predict_kernel(self.x0, lin.rzt, lin.b_omega, float(lin.srb.mass), float(lin.config.dt),
                       self.full_input(x).reshape(self.horizon, NU), X)
        return X

    @functools.cached_property
    def _prediction(self) -> tuple[Array, Array]:
        # the prediction is linear in (x0, U) (gravity is the state x0[12]): its columns under unit
        # states and unit inputs are A_qp and B_qp
        lin = self.linearisation
        N, mass, dt = self.horizon, float(lin.srb.mass), float(lin.config.dt)
        X = np.empty((N, NX))
        A_qp, B_qp = np.empty((N * NX, NX)), np.empty((N * NX, self.n))
        zero_u, zero_x = np.zeros((N, NU)), np.zeros(NX)
        for i in range(NX):
            predict_kernel(np.eye(NX)[i], lin.rzt, lin.b_omega, mass, dt, zero_u, X)
            A_qp[:, i] = X.reshape(-1)
        for v, col in enumerate(self.var_index):
            U = np.zeros(N * NU)
            U[col] = 1.0
            predict_kernel(zero_x, lin.rzt, lin.b_omega, mass, dt, U.reshape(N, NU), X)
            B_qp[:, v] = X.reshape(-1)
        return A_qp, B_qp

    @property
    def A_qp(self) -> Array:
        return self._prediction[0]

    @property
    def B_qp(self) -> Array:
        return self._prediction[1]

    def objective(self, x: Array) -> float:
        return float(0.5 * x @ self.H @ x + self.g @ x)


@dataclass(frozen=True)
class BodyCommand:
    """Commanded base motion: body-frame planar velocity (m/s), yaw rate (rad/s), height (m) and pitch
    (rad, ZYX Euler: positive lowers the nose)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    height: float = 0.40
    pitch: float = 0.0


def build_mpc_qp(
    x0: Array,
    x_ref: Array,
    r_feet: Array,
    contacts: Array,
    srb: SrbParams,
    config: MpcProblemConfig,
) -> QpProblem:
    """Build the condensed QP (module docstring; ``mpc_kernels.condense_kernel``).

    Args:
        x0: current state (13,).
        x_ref: reference ``x_1..x_N`` (N, 13).
        r_feet: foot positions relative to the centre of mass, world axes (m): (4, 3) held over the
            horizon, or (N, 4, 3) per step (e.g. planned footholds for legs that touch down).
        contacts: (N, 4) bool, stance flag of each foot at each step.
        srb: lumped body.  config: horizon, dt, friction, bounds, weights.

    Raises ``ConfigError`` naming the input that has the wrong shape or is not finite.
    """
    N = config.horizon
    x0 = np.ascontiguousarray(x0, dtype=float)
    x_ref = np.ascontiguousarray(x_ref, dtype=float)
    contacts = np.ascontiguousarray(contacts, dtype=bool)
    r_feet = np.asarray(r_feet, dtype=float)
    if r_feet.shape == (N_LEGS, 3):
        r_feet = np.broadcast_to(r_feet, (N, N_LEGS, 3))
    r_feet = np.ascontiguousarray(r_feet)
    # (if-raise rather than require: the messages are formatted only when raised, at 100 Hz)
    if x0.shape != (NX,) or not all_finite(x0):
        raise ConfigError(f"MPC state must be 13 finite values, got shape {x0.shape}")
    if x_ref.shape != (N, NX):
        raise ConfigError(f"x_ref must be ({N}, {NX}), got {x_ref.shape}")
    if contacts.shape != (N, N_LEGS):
        raise ConfigError(f"contacts must be ({N}, 4), got {contacts.shape}")
    if r_feet.shape != (N, N_LEGS, 3) or not all_finite(r_feet.reshape(-1)):
        raise ConfigError(f"r_feet must be finite (4, 3) or ({N}, 4, 3), got {r_feet.shape}")
    model = mpc_model(srb, config)
    n = 3 * int(np.count_nonzero(contacts))
    H, g, var_index = np.empty((n, n)), np.empty(n), np.empty(n, dtype=np.int64)
    rzt, b_omega = np.empty((N, 3, 3)), np.empty((N, 3, NU))
    condense_kernel(x0, x_ref, r_feet, contacts, model, H, g, var_index, rzt, b_omega)
    A, lbA, ubA, lb, ub = (m.copy() for m in _constraints(var_index.size // 3, config.pyramid_mu, config.f_min,
                                                          config.f_max))
    return QpProblem(H=H, g=g, A=A, lbA=lbA, ubA=ubA, lb=lb, ub=ub, var_index=var_index, horizon=N,
                     x0=x0, x_ref=x_ref, linearisation=Linearisation(rzt, b_omega, srb, config))


class MpcModel(NamedTuple):
    """The condensed QP's constants for one body and problem (built once, ``mpc_model``): the
    parameter record of ``mpc_kernels.condense_kernel``.

    Attributes:
        I_inv: body-frame inverse inertia ``I_B^-1`` (3, 3) (1/(kg m^2)).
        w: one step's diagonal state weights (13,) (``MpcWeights.state_diagonal``).
        mass: (kg).  dt: step (s).  alpha: force weight (1/N^2).
    """

    I_inv: Array
    w: Array
    mass: float
    dt: float
    alpha: float


@functools.lru_cache(maxsize=16)
def mpc_model(srb: SrbParams, config: MpcProblemConfig) -> MpcModel:
    """The :class:`MpcModel` of a body and a problem (cached: both are frozen)."""
    return MpcModel(I_inv=np.ascontiguousarray(np.linalg.inv(srb.inertia_matrix)),
                    w=np.ascontiguousarray(config.weights.state_diagonal(), dtype=float),
                    mass=float(srb.mass), dt=float(config.dt), alpha=float(config.weights.force))


@functools.lru_cache(maxsize=64)
def _constraints(n_feet: int, mu: float, f_min: float, f_max: float) -> tuple[Array, ...]:
    """Friction pyramid rows and force boxes for ``n_feet`` stance feet (the same for every call
    with as many loaded feet); callers get copies."""
    # per stance foot, variables (fx, fy, fz): rows fx -+ mu fz, fy -+ mu fz
    pyramid = np.array([[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu]])
    A = np.kron(np.eye(n_feet), pyramid)
    lbA = np.tile([-np.inf, 0.0, -np.inf, 0.0], n_feet)
    ubA = np.tile([0.0, np.inf, 0.0, np.inf], n_feet)
    f_tan = mu * f_max
    lb = np.tile([-f_tan, -f_tan, f_min], n_feet)
    ub = np.tile([f_tan, f_tan, f_max], n_feet)
    return A, lbA, ubA, lb, ub
