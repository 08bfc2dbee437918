"""Condensed QP of the convex SRB MPC (Di Carlo et al. 2018), built apart from any solver.

Over a horizon of ``N`` steps of ``dt`` the SRB dynamics (``srb_model``) are stacked as::

    X = A_qp x_0 + B_qp U,        X = [x_1; ...; x_N] (13N,),   U = [u_0; ...; u_{N-1}] (12N,)

with a step-varying ``A_k, B_k`` (heading of the reference, foot lever arms of that step).  The cost::

    J(U) = (X - X_ref)^T L (X - X_ref) + alpha U^T U

is written as ``0.5 U^T H U + g^T U`` with ``H = 2 (B_qp^T L B_qp + alpha I)`` and
``g = 2 B_qp^T L (A_qp x_0 - X_ref)``.

Constraints per stance foot and step (world axes, flat ground): the friction pyramid
``|f_x| <= mu f_z``, ``|f_y| <= mu f_z`` as general rows ``lbA <= A U <= ubA`` and the normal force
bounds ``f_min <= f_z <= f_max`` as box bounds.  Swing feet carry no force: their variables are
eliminated from the QP (``QpProblem.var_index`` says which full-input entry each QP variable is),
which also halves the problem size in a trot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import rot_z
from quadtrack.locomotion.srb_model import GRAV, N_LEGS, NU, NX, OMEGA, POS, THETA, VEL, SrbParams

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
        mu: friction coefficient of the pyramid.
        f_min, f_max: normal force bounds of a stance foot (N).
        weights: cost weights.
    """

    horizon: int = 10
    dt: float = 0.03
    mu: float = 0.6
    f_min: float = 5.0
    f_max: float = 400.0
    weights: MpcWeights = field(default_factory=MpcWeights)

    def __post_init__(self) -> None:
        require(1 <= self.horizon <= 50, ConfigError, f"MPC horizon must be in [1, 50], got {self.horizon}")
        require(0.001 <= self.dt <= 0.1, ConfigError, f"MPC dt must be in [0.001, 0.1] s, got {self.dt}")
        require(0 < self.mu <= 2, ConfigError, f"friction coefficient must be in (0, 2], got {self.mu}")
        require(0 <= self.f_min < self.f_max, ConfigError,
                f"normal force bounds must satisfy 0 <= f_min < f_max, got [{self.f_min}, {self.f_max}] N")


@dataclass
class QpProblem:
    """``min 0.5 x^T H x + g^T x  s.t.  lbA <= A x <= ubA,  lb <= x <= ub`` — plain arrays.

    Attributes:
        H: (n, n) symmetric positive definite.  g: (n,).
        A: (m, n).  lbA, ubA: (m,), ``-inf`` / ``inf`` where one-sided.
        lb, ub: (n,) box bounds.
        var_index: (n,) index of each QP variable in the full stacked input ``U`` (12N,).
        horizon: ``N``.
        A_qp: (13N, 13), B_qp: (13N, n) — the prediction, kept for diagnostics and tests.
        x0: (13,), x_ref: (N, 13).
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
    A_qp: Array
    B_qp: Array
    x0: Array
    x_ref: Array

    @property
    def n(self) -> int:
        return self.H.shape[0]

    def full_input(self, x: Array) -> Array:
        """Scatter a QP solution (n,) into the full force sequence (N, 4, 3) (zeros for swing feet)."""
        U = np.zeros(self.horizon * NU)
        U[self.var_index] = x
        return U.reshape(self.horizon, N_LEGS, 3)

    def predicted_states(self, x: Array) -> Array:
        """Predicted ``x_1 .. x_N`` (N, 13) for the QP solution ``x``."""
        return (self.A_qp @ self.x0 + self.B_qp @ x).reshape(self.horizon, NX)

    def objective(self, x: Array) -> float:
        return float(0.5 * x @ self.H @ x + self.g @ x)


@dataclass(frozen=True)
class BodyCommand:
    """Commanded base motion: body-frame planar velocity (m/s), yaw rate (rad/s), height (m)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    height: float = 0.40


def reference_trajectory(x0: Array, command: BodyCommand, horizon: int, dt: float,
                         origin: Array | None = None) -> Array:
    """``X_ref`` (N, 13) integrated from the command, starting at ``origin = (x, y, yaw)`` (m, m, rad)
    — by default the current planar position and yaw of ``x0``.

    A caller that integrates its own reference origin from the command (and clamps it near the
    robot) gets integral action on the velocity error from the position weights.

    Roll and pitch are zero, height is ``command.height``; step ``k`` (1..N) has yaw
    ``psi_0 + k dt r`` and planar velocity ``Rz(psi_k) [vx, vy]`` (sec:mpc: "the desired position and
    Euler angles can be obtained by integrating").
    """
    x_ref = np.zeros((horizon, NX))
    yaw, pos = float(x0[THETA][2]), np.array(x0[POS], dtype=float)
    if origin is not None:
        pos[:2] = origin[:2]
        yaw = float(origin[2])
    v_body = np.array([command.vx, command.vy, 0.0])
    for k in range(horizon):
        yaw_next = yaw + command.yaw_rate * dt
        # midpoint heading: exact for the position of a constant-curvature arc to second order
        v_world = rot_z(0.5 * (yaw + yaw_next)) @ v_body
        pos = pos + v_world * dt
        yaw = yaw_next
        x_ref[k, THETA] = (0.0, 0.0, yaw)
        x_ref[k, POS] = (pos[0], pos[1], command.height)
        x_ref[k, OMEGA] = (0.0, 0.0, command.yaw_rate)
        x_ref[k, VEL] = rot_z(yaw) @ v_body
        x_ref[k, GRAV] = x0[GRAV]
    return x_ref


def build_mpc_qp(
    x0: Array,
    x_ref: Array,
    r_feet: Array,
    contacts: Array,
    srb: SrbParams,
    config: MpcProblemConfig,
) -> QpProblem:
    """Build the condensed QP.

    Args:
        x0: current state (13,).
        x_ref: reference ``x_1..x_N`` (N, 13).
        r_feet: foot positions relative to the centre of mass, world axes (m): (4, 3) held over the
            horizon, or (N, 4, 3) per step (e.g. planned footholds for legs that touch down).
        contacts: (N, 4) bool, stance flag of each foot at each step.
        srb: lumped body.  config: horizon, dt, friction, bounds, weights.
    """
    N, dt = config.horizon, config.dt
    x0 = np.asarray(x0, dtype=float)
    x_ref = np.asarray(x_ref, dtype=float)
    contacts = np.asarray(contacts, dtype=bool)
    r_feet = np.asarray(r_feet, dtype=float)
    if r_feet.shape == (N_LEGS, 3):
        r_feet = np.broadcast_to(r_feet, (N, N_LEGS, 3))
    require(x0.shape == (NX,) and bool(np.all(np.isfinite(x0))), ConfigError,
            f"MPC state must be 13 finite values, got shape {x0.shape}")
    require(x_ref.shape == (N, NX), ConfigError, f"x_ref must be ({N}, {NX}), got {x_ref.shape}")
    require(contacts.shape == (N, N_LEGS), ConfigError, f"contacts must be ({N}, 4), got {contacts.shape}")
    require(r_feet.shape == (N, N_LEGS, 3) and bool(np.all(np.isfinite(r_feet))), ConfigError,
            f"r_feet must be finite (4, 3) or ({N}, 4, 3), got {r_feet.shape}")

    # prediction matrices with step-varying A_k (reference heading) and B_k (lever arms)
    A_qp = np.zeros((N * NX, NX))
    B_full = np.zeros((N * NX, N * NU))
    I_inv_body = np.linalg.inv(srb.inertia_matrix)
    # Closed-form zero-order hold of srb_model.discretize for this A_c (A^2 B = 0, A^2 only p_z <- g):
    #   A_d = I + A dt + A^2 dt^2/2,  B_d rows: omega, v = dt B_c;  Theta = dt^2/2 Rz^T B_omega;  p = dt^2/2 B_v
    # (the rollout test checks it against srb_model.discrete_dynamics).
    h2 = 0.5 * dt * dt
    Ad = np.eye(NX)
    Ad[POS, VEL] = dt * np.eye(3)
    Ad[11, GRAV] = -dt
    Ad[5, GRAV] = -h2
    Bd = np.zeros((NX, NU))
    Bd[VEL] = np.tile(np.eye(3) * (dt / srb.mass), (1, N_LEGS))
    Bd[POS] = Bd[VEL] * (0.5 * dt)
    A_prev = np.eye(NX)
    for k in range(N):
        # heading at the start of step k (the linearisation point of A_k)
        yaw = float(x0[THETA][2] if k == 0 else x_ref[k - 1, THETA][2])
        Rz = rot_z(yaw)
        Ad[THETA, OMEGA] = dt * Rz.T
        r = r_feet[k]
        # [r_i]x for all feet at once, (3, 12)
        skews = np.zeros((3, N_LEGS, 3))
        skews[0, :, 1], skews[0, :, 2] = -r[:, 2], r[:, 1]
        skews[1, :, 0], skews[1, :, 2] = r[:, 2], -r[:, 0]
        skews[2, :, 0], skews[2, :, 1] = -r[:, 1], r[:, 0]
        B_omega = (Rz @ I_inv_body @ Rz.T) @ skews.reshape(3, NU)
        Bd[OMEGA] = dt * B_omega
        Bd[THETA] = h2 * (Rz.T @ B_omega)
        rows = slice(k * NX, (k + 1) * NX)
        A_qp[rows] = Ad @ A_prev
        A_prev = A_qp[rows]
        if k > 0:
            B_full[rows, :k * NU] = Ad @ B_full[(k - 1) * NX:k * NX, :k * NU]
        B_full[rows, k * NU:(k + 1) * NU] = Bd

    stance_mask = np.repeat(contacts.reshape(-1), 3)  # (12N,)
    var_index = np.flatnonzero(stance_mask)
    B_qp = B_full[:, var_index]
    n = var_index.size

    L = np.tile(config.weights.state_diagonal(), N)
    LB = B_qp * L[:, None]
    H = 2.0 * (B_qp.T @ LB + config.weights.force * np.eye(n))
    H = 0.5 * (H + H.T)
    g = 2.0 * LB.T @ (A_qp @ x0 - x_ref.reshape(-1))

    # per stance foot, variables (fx, fy, fz): rows fx -+ mu fz, fy -+ mu fz
    n_feet = n // 3
    mu = config.mu
    pyramid = np.array([[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu]])
    A = np.kron(np.eye(n_feet), pyramid)
    lbA = np.tile([-np.inf, 0.0, -np.inf, 0.0], n_feet)
    ubA = np.tile([0.0, np.inf, 0.0, np.inf], n_feet)
    f_tan = mu * config.f_max
    lb = np.tile([-f_tan, -f_tan, config.f_min], n_feet)
    ub = np.tile([f_tan, f_tan, config.f_max], n_feet)
    return QpProblem(H=H, g=g, A=A, lbA=lbA, ubA=ubA, lb=lb, ub=ub, var_index=var_index, horizon=N,
                     A_qp=A_qp, B_qp=B_qp, x0=x0, x_ref=x_ref)
