"""Compiled steps of the arm's torque loop (``computed_torque``, 500 Hz): the reference filter and
eq:arm_control_3 on the floating base.

The formulas are ``computed_torque``'s module docstring; here they are loops over the mass matrix
blocks so that ``quadtrack.jit`` compiles them (6 x 6 and 6 x dof blocks: in NumPy their cost was
the per-call overhead, not the arithmetic).
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.jit import jit


@jit
def advance_reference(q_d, qd_d, command, dt, tau, q_measured, lower, upper, cap):
    """First-order filter (time constant ``tau`` s) of the joint-velocity ``command``, integrated to
    the position reference within the joint limits and within ``cap`` (rad) of the measurement.

    Returns ``(q^d, qdot^d, qddot^d)`` (dof,) each (rad, rad/s, rad/s^2).
    """
    alpha = 1.0 - math.exp(-dt / tau)
    n = q_d.shape[0]
    q_new, qd_new, qdd_new = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        v = qd_d[i] + alpha * (command[i] - qd_d[i])
        qdd_new[i] = (v - qd_d[i]) / dt
        qd_new[i] = v
        low = max(lower[i], q_measured[i] - cap)
        high = min(upper[i], q_measured[i] + cap)
        q_new[i] = min(max(q_d[i] + v * dt, low), high)
    return q_new, qd_new, qdd_new


@jit
def _cholesky_solve(A, B):
    """``A^-1 B`` for a symmetric positive definite ``A`` (n, n) (the base block ``M_B``); LU should a
    pivot not be positive."""
    n, m = B.shape
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if d <= 0.0:
            return np.linalg.solve(A, B)
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    X = B.copy()
    for c in range(m):
        for i in range(n):
            v = X[i, c]
            for k in range(i):
                v -= L[i, k] * X[k, c]
            X[i, c] = v / L[i, i]
        for i in range(n - 1, -1, -1):
            v = X[i, c]
            for k in range(i + 1, n):
                v -= L[k, i] * X[k, c]
            X[i, c] = v / L[i, i]
    return X


@jit
def floating_base_terms(M, n, g_base, a0, dof, floating_base, keep_gravity):
    """``(M^fl, n^fl)`` (dof, dof), (dof,) of eq:arm_control_3 from the mass matrix ``M`` (nv, nv) and
    nonlinear effects ``n`` (nv,), base dofs ``0..5``, arm dofs ``a0..a0 + dof - 1``::

        M^fl = M_arm - F^T M_B^-1 F,     n^fl = n_arm - F^T M_B^-1 n_B

    ``n_B`` without its gravity part ``g_base`` (6,) unless ``keep_gravity`` (the stance legs carry
    the base's weight); ``floating_base = False`` gives the fixed-base ``M_arm, n_arm``.
    """
    M_fl = np.empty((dof, dof))
    n_fl = np.empty(dof)
    for i in range(dof):
        n_fl[i] = n[a0 + i]
        for j in range(dof):
            M_fl[i, j] = M[a0 + i, a0 + j]
    if not floating_base:
        return M_fl, n_fl
    M_B = np.empty((6, 6))
    rhs = np.empty((6, dof + 1))        # [F, n_B]
    for i in range(6):
        for j in range(6):
            M_B[i, j] = M[i, j]
        for j in range(dof):
            rhs[i, j] = M[i, a0 + j]
        rhs[i, dof] = n[i] if keep_gravity else n[i] - g_base[i]
    X = _cholesky_solve(M_B, rhs)       # M_B^-1 [F, n_B]
    for i in range(dof):
        for j in range(dof + 1):
            v = 0.0
            for k in range(6):
                v += rhs[k, i] * X[k, j]
            if j < dof:
                M_fl[i, j] -= v
            else:
                n_fl[i] -= v
    return M_fl, n_fl


@jit
def arm_torques(M_fl, n_fl, qdd_cmd, limits):
    """``tau = M^fl qddot + n^fl`` (dof,) (N m), clipped to the torque limits."""
    dof = n_fl.shape[0]
    tau = np.empty(dof)
    for i in range(dof):
        v = n_fl[i]
        for j in range(dof):
            v += M_fl[i, j] * qdd_cmd[j]
        tau[i] = min(max(v, -limits[i]), limits[i])
    return tau


@jit
def passive_compensation(friction, damping, q_d, qd_d, q, slope, smoothing):
    """Torques (dof,) (N m) that cancel the joints' own passive forces, which the controller's model
    knows (MuJoCo's ``frictionloss`` f and ``damping`` b)::

        tau_p = b qdot^d + f tanh(s / s_eps),     s = qdot^d + lambda (q^d - q)

    ``s`` (rad/s) is where the tracking law wants the joint to go (``lambda = slope``, 1/s), so the
    dry-friction term pushes the same way at rest as in motion; ``s_eps = smoothing`` (rad/s) keeps it
    continuous through zero.  A joint with ``f = b = 0`` gets exactly 0.
    """
    dof = q.shape[0]
    tau = np.zeros(dof)
    for i in range(dof):
        if friction[i] != 0.0 or damping[i] != 0.0:
            s = qd_d[i] + slope * (q_d[i] - q[i])
            tau[i] = damping[i] * qd_d[i] + friction[i] * math.tanh(s / smoothing)
    return tau


@jit
def computed_torque_tick(M, n, g_base, a0, q_d, qd_d, qdd_d, q, dq, kp, kd, floating_base, keep_gravity, limits,
                         tau_passive):
    """eq:arm_control_3: ``qddot = qddot^d + K_d (qdot^d - qdot) + K_p (q^d - q)``, then
    ``tau = M^fl qddot + n^fl + tau_passive`` clipped to the limits (dof,) (N m)."""
    dof = q.shape[0]
    qdd_cmd = np.empty(dof)
    for i in range(dof):
        qdd_cmd[i] = qdd_d[i] + kd * (qd_d[i] - dq[i]) + kp * (q_d[i] - q[i])
    M_fl, n_fl = floating_base_terms(M, n, g_base, a0, dof, floating_base, keep_gravity)
    for i in range(dof):
        n_fl[i] += tau_passive[i]
    return arm_torques(M_fl, n_fl, qdd_cmd, limits)


@jit
def reference_and_torques(M, n, g_base, a0, q_d, qd_d, qdd_d, command, dt, tau_ref, lower, upper, cap, q, dq, kp, kd,
                          floating_base, keep_gravity, limits, friction, damping, smoothing):
    """``advance_reference`` (written into ``q_d, qd_d, qdd_d`` in place), ``passive_compensation``
    (slope ``kp / kd``) then ``computed_torque_tick``: one 500 Hz tick of the arm, torques (dof,) (N m)."""
    q_new, qd_new, qdd_new = advance_reference(q_d, qd_d, command, dt, tau_ref, q, lower, upper, cap)
    q_d[:] = q_new
    qd_d[:] = qd_new
    qdd_d[:] = qdd_new
    tau_passive = passive_compensation(friction, damping, q_d, qd_d, q, kp / kd, smoothing)
    return computed_torque_tick(M, n, g_base, a0, q_d, qd_d, qdd_d, q, dq, kp, kd, floating_base, keep_gravity,
                                limits, tau_passive)
