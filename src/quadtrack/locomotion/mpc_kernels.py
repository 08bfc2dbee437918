"""Compiled kernels of the convex SRB MPC: reference, lever arms, condensed ``H, g``, prediction.

Plain loops over float64 arrays, compiled by ``quadtrack.jit.jit`` (Numba) and readable as the
reference Python (``quadtrack.jit.reference``).  ``mpc_problem.build_mpc_qp`` builds the QP with
them; they are the one implementation of the MPC's dynamics (``srb_model``'s equations, discretised
by the exact zero-order hold), its reference and its prediction.

Notation (``srb_model``, ``mpc_problem``): ``N`` steps of ``dt``; step ``k`` is linearised about the
heading ``psi_k`` (``psi_0`` of ``x0``, then the reference's), ``Rz_k^T = Rz(psi_k)^T``;
``I_k^-1 = Rz_k I_B^-1 Rz_k^T``; ``B_omega,k = I_k^-1 [r_1]x .. [r_4]x`` (3, 12);
``S = [I I I I] / m`` (3, 12) maps the four foot forces to the linear acceleration; ``h = dt^2 / 2``.

An input ``u_j`` enters ``x_{k+1}`` (``k >= j``) through the block ``B_kj`` of ``B_qp`` (13, 12)::

    Theta: T_kj B_omega,j,   T_kj = h Rz_j^T + dt^2 sum_{l=j+1..k} Rz_l^T         (3, 3)
    p:     p_kj S,           p_kj = (1/2 + k - j) dt^2
    omega: dt B_omega,j
    v:     dt S
    g:     0

so with the diagonal weights ``W = diag(W_Theta, W_p, W_omega, W_v, 0)`` the Hessian block of steps
``j <= l`` (only ``k >= l`` contributes) is::

    H_jl / 2 = sum_{k>=l} B_kj^T W B_kl + alpha I [j = l]
             = B_omega,j^T M_jl B_omega,l + S^T (sum_{k>=l} p_kj p_kl W_p + (N - l) dt^2 W_v) S
               + alpha I [j = l],
    M_jl     = sum_{k>=l} T_kj^T W_Theta T_kl + (N - l) dt^2 W_omega                 (3, 3)

(``S^T D S`` for a diagonal ``D`` is ``D / m^2`` between equal force components of any two feet, 0
otherwise), and the gradient of step ``j``, with ``e_k = A_k x0 - x_ref,k`` the free response's
error::

    g_j / 2 = sum_{k>=j} B_kj^T W e_k
            = B_omega,j^T (sum_{k>=j} T_kj^T W_Theta e_Theta,k + dt W_omega e_omega,k)
              + S^T sum_{k>=j} (p_kj W_p e_p,k + dt W_v e_v,k).

Only stance feet carry variables: the sums run over 3x3 blocks and the 3-vectors of the stance
columns; no (13N, 12N) product is formed (``docs/locomotion.md`` has the build times).
"""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import skew
from quadtrack.jit import jit


@jit
def integrate_command(x, y, yaw, vx, vy, yaw_rate, dt):
    """One step ``dt`` (s) of the body-frame command ``(vx, vy)`` (m/s), ``yaw_rate`` (rad/s) from the
    planar pose ``(x, y, yaw)`` (m, m, rad), at the midpoint heading: ``psi+ = psi + dt r``,
    ``(x, y)+ = (x, y) + dt Rz((psi + psi+) / 2) [vx, vy]``.  Returns ``(x+, y+, psi+)``."""
    yaw_next = yaw + yaw_rate * dt
    mid = 0.5 * (yaw + yaw_next)
    cm, sm = np.cos(mid), np.sin(mid)
    return x + (cm * vx - sm * vy) * dt, y + (sm * vx + cm * vy) * dt, yaw_next


@jit
def reference_kernel(x0, vx, vy, yaw_rate, height, pitch, has_origin, ox, oy, oyaw, dt, x_ref):
    """Fill ``x_ref`` (N, 13) with the command integrated from ``(x, y, yaw)`` of ``x0`` (or the
    origin ``(ox, oy, oyaw)`` (m, m, rad) when ``has_origin``): roll zero, pitch ``pitch``, height
    ``height`` (sec:mpc: "the desired position and Euler angles can be obtained by integrating").
    A caller that integrates its own origin from the command (clamped near the robot) gets
    integral action on the velocity error from the position weights.

    Step ``k`` (1..N): ``(x, y, psi)_k`` is ``integrate_command`` of ``(x, y, psi)_{k-1}``; velocity
    ``Rz(psi_k) [vx, vy]``;
    roll zero, pitch ``pitch`` (rad, ZYX: positive lowers the nose), height ``height`` (m).
    """
    N = x_ref.shape[0]
    yaw, px, py = x0[2], x0[3], x0[4]
    if has_origin:
        px, py, yaw = ox, oy, oyaw
    for k in range(N):
        px, py, yaw_next = integrate_command(px, py, yaw, vx, vy, yaw_rate, dt)
        c, s = np.cos(yaw_next), np.sin(yaw_next)
        row = x_ref[k]
        for i in range(13):
            row[i] = 0.0
        row[1] = pitch
        row[2] = yaw_next
        row[3] = px
        row[4] = py
        row[5] = height
        row[8] = yaw_rate
        row[9] = c * vx - s * vy
        row[10] = s * vx + c * vy
        row[12] = x0[12]
        yaw = yaw_next


#: ``lever_arms_kernel`` results
LEVER_OK, LEVER_BAD_INPUT, LEVER_BAD_ARMS = 0, 1, 2


@jit
def _inputs_finite(x0, feet):
    """Whether the MPC's inputs, the state ``x0`` (13,) and the feet (M, 4, 3), are all finite."""
    for i in range(x0.size):
        if not np.isfinite(x0[i]):
            return False
    for m in range(feet.shape[0]):
        for i in range(4):
            for c in range(3):
                if not np.isfinite(feet[m, i, c]):
                    return False
    return True


@jit
def lever_arms_kernel(x0, x_ref, feet, sx, sy, r_feet):
    """Fill ``r_feet`` (N, 4, 3): feet (M, 4, 3), ``M`` 1 (held) or ``N``, relative to the CoM at the
    start of each step: ``x0``'s CoM moved by the reference's planar displacement from ``(sx, sy)``
    (step 0: not moved) — not the reference itself, which may lead the robot.

    Returns ``LEVER_BAD_INPUT`` when ``x0`` or a foot is not finite, else ``LEVER_BAD_ARMS`` when a
    lever arm is not finite (a non-finite reference), else ``LEVER_OK``.
    """
    if not _inputs_finite(x0, feet):
        return LEVER_BAD_INPUT
    N = r_feet.shape[0]
    held = feet.shape[0] == 1
    finite = True
    for k in range(N):
        cx, cy, cz = x0[3], x0[4], x0[5]
        if k > 0:
            cx += x_ref[k - 1, 3] - sx
            cy += x_ref[k - 1, 4] - sy
        f = feet[0] if held else feet[k]
        for i in range(4):
            r0 = f[i, 0] - cx
            r1 = f[i, 1] - cy
            r2 = f[i, 2] - cz
            r_feet[k, i, 0] = r0
            r_feet[k, i, 1] = r1
            r_feet[k, i, 2] = r2
            finite = finite and np.isfinite(r0) and np.isfinite(r1) and np.isfinite(r2)
    return LEVER_OK if finite else LEVER_BAD_ARMS


#: the ``origin`` argument of ``mpc_inputs_kernel`` when there is none
NO_ORIGIN = np.zeros(3)


@jit
def mpc_inputs_kernel(x0, feet, has_origin, origin, vx, vy, yaw_rate, height, pitch, dt, x_ref, r_feet):
    """``ConvexMpc.update``'s inputs in one call: ``x_ref`` (``reference_kernel``) and ``r_feet``
    (``lever_arms_kernel``, from ``origin[:2]`` when ``has_origin``, else the CoM of ``x0``).

    Returns ``LEVER_BAD_INPUT`` (before anything else is computed) when ``x0`` or a foot is not
    finite, else ``lever_arms_kernel``'s result.
    """
    if not _inputs_finite(x0, feet):
        return LEVER_BAD_INPUT
    reference_kernel(x0, vx, vy, yaw_rate, height, pitch, has_origin, origin[0], origin[1], origin[2], dt, x_ref)
    sx, sy = (origin[0], origin[1]) if has_origin else (x0[3], x0[4])
    return lever_arms_kernel(x0, x_ref, feet, sx, sy, r_feet)


@jit
def condense_kernel(x0, x_ref, r_feet, contacts, model, H, g, var_index, rzt, b_omega):
    """Fill the condensed QP's ``H`` (n, n) and ``g`` (n,) (module docstring), and what the
    prediction needs: ``var_index`` (n,), ``Rz_k^T`` (N, 3, 3), ``B_omega,k`` (N, 3, 12).

    Args:
        x0: (13,).  x_ref: (N, 13).  r_feet: (N, 4, 3) lever arms, world axes (m).
        contacts: (N, 4) bool; ``n`` is 3 x its count.
        model: ``mpc_problem.MpcModel``: body inverse inertia ``I_inv`` (3, 3) (1/(kg m^2)), one
            step's 13 diagonal state weights ``w``, ``mass`` (kg), ``dt`` (s), force weight
            ``alpha`` (1/N^2).

    The outputs are the caller's arrays (Numba returns arrays to Python at a cost of about 1 us
    each, more than some of the sums below).
    """
    rz_sums = _yaw_frames(x0, x_ref, rzt)
    _angular_inputs(rzt, model.I_inv, r_feet, b_omega)
    start = _stance_variables(contacts, var_index)
    T, WT = _step_maps(rzt, rz_sums, model.w, model.dt)
    bv, comp = _variable_columns(b_omega, var_index, start)
    _hessian(T, WT, bv, comp, start, model, H)
    e = _free_response(x0, x_ref, rz_sums, model.dt)
    _gradient(T, e, b_omega, var_index, start, model, g)


@jit
def _yaw_frames(x0, x_ref, rzt):
    """Fill ``rzt`` (N, 3, 3) with ``Rz_k^T`` at the start of each step (yaw of ``x0``, then of the
    reference); returns their running sums ``sum_{l<=k} Rz_l^T`` (N, 3, 3)."""
    N = x_ref.shape[0]
    rzt[:] = 0.0
    for k in range(N):
        yaw = x0[2] if k == 0 else x_ref[k - 1, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        rzt[k, 0, 0], rzt[k, 0, 1], rzt[k, 1, 0], rzt[k, 1, 1], rzt[k, 2, 2] = c, s, -s, c, 1.0
    return _running_sums(rzt)


@jit
def _running_sums(rzt):
    """``sum_{l<=k} Rz_l^T`` (N, 3, 3) of the yaw frames ``rzt`` (N, 3, 3)."""
    N = rzt.shape[0]
    csum = np.empty((N, 3, 3))
    for k in range(N):
        for a in range(3):
            for b in range(3):
                csum[k, a, b] = rzt[k, a, b] if k == 0 else csum[k - 1, a, b] + rzt[k, a, b]
    return csum


@jit
def _angular_inputs(rzt, I_inv, r_feet, b_omega):
    """Fill ``b_omega`` (N, 3, 12) with ``B_omega,k = (Rz_k I_B^-1) Rz_k^T [r_i]x``."""
    N = rzt.shape[0]
    RI = np.empty((3, 3))
    Iw = np.empty((3, 3))
    for k in range(N):
        for a in range(3):
            for b in range(3):
                RI[a, b] = rzt[k, 0, a] * I_inv[0, b] + rzt[k, 1, a] * I_inv[1, b] + rzt[k, 2, a] * I_inv[2, b]
        for a in range(3):
            for b in range(3):
                Iw[a, b] = RI[a, 0] * rzt[k, 0, b] + RI[a, 1] * rzt[k, 1, b] + RI[a, 2] * rzt[k, 2, b]
        for i in range(4):
            sk = skew(r_feet[k, i])
            for a in range(3):
                for b in range(3):
                    b_omega[k, a, 3 * i + b] = Iw[a, 0] * sk[0, b] + Iw[a, 1] * sk[1, b] + Iw[a, 2] * sk[2, b]


@jit
def _stance_variables(contacts, var_index):
    """Fill ``var_index`` (n,) with the stance columns step by step (the order of flatnonzero over
    the (N, 12) input); returns each step's first variable, (N + 1,) (the last: n)."""
    N = contacts.shape[0]
    n = var_index.size
    start = np.zeros(N + 1, dtype=np.int64)
    v = 0
    for k in range(N):
        start[k] = v
        for i in range(4):
            if contacts[k, i]:
                for c in range(3):
                    var_index[v] = 12 * k + 3 * i + c
                    v += 1
    start[N] = n
    return start


@jit
def _step_maps(rzt, csum, w, dt):
    """``T_kj`` (k >= j) (N, N, 3, 3), how step j's angular input reaches the attitude at step k,
    zero above the diagonal, and ``W_Theta T_kj``."""
    N = rzt.shape[0]
    h = 0.5 * dt * dt
    dt2 = dt * dt
    T = np.zeros((N, N, 3, 3))
    WT = np.zeros((N, N, 3, 3))
    for j in range(N):
        for k in range(j, N):
            for a in range(3):
                for b in range(3):
                    T[k, j, a, b] = h * rzt[j, a, b] + dt2 * (csum[k, a, b] - csum[j, a, b])
                    WT[k, j, a, b] = w[a] * T[k, j, a, b]
    return T, WT


@jit
def _variable_columns(b_omega, var_index, start):
    """Per variable: its column of ``B_omega`` (3, n) and its force component (x, y, z = 0, 1, 2), (n,)."""
    N = b_omega.shape[0]
    n = var_index.size
    bv = np.empty((3, n))
    comp = np.empty(n, dtype=np.int64)
    for k in range(N):
        for v in range(start[k], start[k + 1]):
            col = var_index[v] - 12 * k
            comp[v] = col % 3
            for a in range(3):
                bv[a, v] = b_omega[k, a, col]
    return bv, comp


@jit
def _hessian(T, WT, bv, comp, start, model, H):
    """Fill ``H`` (n, n): the upper triangle block row j <= block column l, rows written
    contiguously, plus ``2 alpha`` on the diagonal, then mirrored."""
    w, dt, alpha = model.w, model.dt, model.alpha
    N = T.shape[0]
    n = bv.shape[1]
    dt2 = dt * dt
    inv_m2 = 1.0 / (model.mass * model.mass)
    Q = np.empty((3, n))      # M_jl B_omega,l of the column block's variables
    D = np.zeros((3, n))      # D_c / m^2 of those with force component c, 0 for the others
    d = np.empty(3)
    for j in range(N):
        if start[j + 1] == start[j]:
            continue
        for l in range(j, N):
            if start[l + 1] == start[l]:
                continue
            steps_left = N - l
            # M_jl = sum_{k>=l} T_kj^T W_Theta T_kl + (N - l) dt^2 W_omega;  Sp = sum_{k>=l} p_kj p_kl.
            # T_kj = [[a, b, 0], [-b, a, 0], [0, 0, t]] (as Rz^T): M has the same zeros, and the
            # products skipped here are exact zeros of the full 3x3 sum.
            m00 = m01 = m10 = m11 = m22 = 0.0
            sp = 0.0
            for k in range(l, N):
                m00 += T[k, j, 0, 0] * WT[k, l, 0, 0] + T[k, j, 1, 0] * WT[k, l, 1, 0]
                m01 += T[k, j, 0, 0] * WT[k, l, 0, 1] + T[k, j, 1, 0] * WT[k, l, 1, 1]
                m10 += T[k, j, 0, 1] * WT[k, l, 0, 0] + T[k, j, 1, 1] * WT[k, l, 1, 0]
                m11 += T[k, j, 0, 1] * WT[k, l, 0, 1] + T[k, j, 1, 1] * WT[k, l, 1, 1]
                m22 += T[k, j, 2, 2] * WT[k, l, 2, 2]
                sp += (0.5 + k - j) * (0.5 + k - l)
            sp *= dt2 * dt2
            m00 += steps_left * dt2 * w[6]
            m11 += steps_left * dt2 * w[7]
            m22 += steps_left * dt2 * w[8]
            # S^T (Sp W_p + (N - l) dt^2 W_v) S: D_c / m^2 between equal components c of any feet
            for c in range(3):
                d[c] = (sp * w[3 + c] + steps_left * dt2 * w[9 + c]) * inv_m2
            l0, l1 = start[l], start[l + 1]
            for vb in range(l0, l1):
                Q[0, vb] = m00 * bv[0, vb] + m01 * bv[1, vb]
                Q[1, vb] = m10 * bv[0, vb] + m11 * bv[1, vb]
                Q[2, vb] = m22 * bv[2, vb]
                for c in range(3):
                    D[c, vb] = d[c] if comp[vb] == c else 0.0
            for va in range(start[j], start[j + 1]):
                b0, b1, b2 = bv[0, va], bv[1, va], bv[2, va]
                Dc = D[comp[va]]
                row = H[va]
                for vb in range(l0 if l > j else va, l1):
                    row[vb] = 2.0 * (b0 * Q[0, vb] + b1 * Q[1, vb] + b2 * Q[2, vb] + Dc[vb])
    for v in range(n):
        H[v, v] += 2.0 * alpha  # = 2 (... + alpha) exactly: doubling commutes with rounding
    for a in range(n):
        for b in range(a + 1, n):
            H[b, a] = H[a, b]


@jit
def _free_response(x0, x_ref, csum, dt):
    """The free response's error ``e_k = A_k x0 - x_ref,k`` (N, 12): ``x_{k+1}`` with no input, in
    closed form (the g state has no weight)::

        Theta_k = Theta_0 + dt (sum_{l<=k} Rz_l^T) omega_0,    p_k = p_0 + t v_0 - (k+1)^2 dt^2/2 g e_z
        omega_k = omega_0,                                    v_k = v_0 - t g e_z,     t = (k+1) dt

    The one implementation of the free response: ``g`` uses it against the reference, and
    :func:`predict_kernel` with ``x_ref = 0`` (the states themselves) adds the inputs' part."""
    N = x_ref.shape[0]
    h = 0.5 * dt * dt
    e = np.empty((N, 12))
    g0 = x0[12]
    for k in range(N):
        t = (k + 1) * dt
        for a in range(3):
            e[k, a] = x0[a] + dt * (csum[k, a, 0] * x0[6] + csum[k, a, 1] * x0[7] + csum[k, a, 2] * x0[8]) \
                - x_ref[k, a]
            e[k, 3 + a] = x0[3 + a] + t * x0[9 + a] - x_ref[k, 3 + a]
            e[k, 6 + a] = x0[6 + a] - x_ref[k, 6 + a]
            e[k, 9 + a] = x0[9 + a] - x_ref[k, 9 + a]
        e[k, 5] -= (k + 1) * (k + 1) * h * g0
        e[k, 11] -= t * g0
    return e


@jit
def _gradient(T, e, b_omega, var_index, start, model, g):
    """Fill ``g`` (n,) from the free response's error ``e``, step by step."""
    w, dt, mass = model.w, model.dt, model.mass
    N = T.shape[0]
    dt2 = dt * dt
    u_rot = np.empty(3)
    u_lin = np.empty(3)
    for j in range(N):
        if start[j + 1] == start[j]:
            continue
        for a in range(3):
            u_rot[a] = 0.0
            u_lin[a] = 0.0
        for k in range(j, N):
            p = (0.5 + k - j) * dt2
            for a in range(3):
                u_rot[a] += (T[k, j, 0, a] * w[0] * e[k, 0] + T[k, j, 1, a] * w[1] * e[k, 1]
                             + T[k, j, 2, a] * w[2] * e[k, 2]) + dt * w[6 + a] * e[k, 6 + a]
                u_lin[a] += p * w[3 + a] * e[k, 3 + a] + dt * w[9 + a] * e[k, 9 + a]
        for va in range(start[j], start[j + 1]):
            ca = var_index[va] - 12 * j
            g[va] = 2.0 * (b_omega[j, 0, ca] * u_rot[0] + b_omega[j, 1, ca] * u_rot[1]
                           + b_omega[j, 2, ca] * u_rot[2] + u_lin[ca % 3] / mass)


@jit
def predict_kernel(x0, rzt, b_omega, mass, dt, U, X):
    """Fill ``X`` (N, 13) with ``x_1 .. x_N`` under the forces ``U`` (N, 12) by the exact zero-order
    hold of ``srb_model``'s dynamics (``A^2`` only ``p_z <- g``, ``A^2 B = 0``)::

        Theta+ = Theta + dt Rz_k^T omega + h Rz_k^T B_omega,k u_k
        p+     = p + dt v + h (S u_k - g e_z)
        omega+ = omega + dt B_omega,k u_k
        v+     = v + dt (S u_k - g e_z)

    The system is linear: ``X`` is :func:`_free_response`'s closed form (no input) plus this
    recursion run from rest under ``U`` alone.
    """
    N = X.shape[0]
    h = 0.5 * dt * dt
    free = _free_response(x0, np.zeros((N, 13)), _running_sums(rzt), dt)
    x = np.zeros(13)                    # the inputs' part: the same recursion from rest, without g
    dw = np.empty(3)
    acc = np.empty(3)
    th = np.empty(3)
    for k in range(N):
        for a in range(3):
            dw[a] = 0.0
            for col in range(12):
                dw[a] += b_omega[k, a, col] * U[k, col]
            acc[a] = (U[k, a] + U[k, 3 + a] + U[k, 6 + a] + U[k, 9 + a]) / mass
        for a in range(3):
            th[a] = x[a] + rzt[k, a, 0] * (dt * x[6] + h * dw[0]) + rzt[k, a, 1] * (dt * x[7] + h * dw[1]) \
                + rzt[k, a, 2] * (dt * x[8] + h * dw[2])
        for a in range(3):
            x[a] = th[a]
            x[3 + a] = x[3 + a] + dt * x[9 + a] + h * acc[a]
            x[6 + a] = x[6 + a] + dt * dw[a]
            x[9 + a] = x[9 + a] + dt * acc[a]
        for i in range(12):
            X[k, i] = free[k, i] + x[i]
        X[k, 12] = x0[12]


@jit
def shift_plan_kernel(plan, shift, var_index):
    """The previous plan (N, 4, 3) advanced by ``shift`` steps (the last step repeated), at the QP
    variables ``var_index`` (n,): the warm start."""
    N = plan.shape[0]
    flat = plan.reshape(N, 12)
    out = np.empty(var_index.size)
    for v in range(var_index.size):
        k = var_index[v] // 12
        col = var_index[v] - 12 * k
        out[v] = flat[min(k + shift, N - 1), col]
    return out
