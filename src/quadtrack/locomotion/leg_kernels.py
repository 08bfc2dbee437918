"""Compiled leg kernels: the whole torque tick of eq:leg_control.

The leg's own formulas (kinematics, Jacobian, ``Jdot dq``, ``M``, RNEA ``n``) are those of a general
three-hinge chain, ``robot.leg_chain_kernels`` (re-exported here); this module adds the operational
inertia, eq:swing_leg_control's feed-forward, the foot references and ``leg_control``'s
eq:leg_control / eq:stance_leg_control, as free functions over floats and one parameter row per leg
(``leg_chain_kernels.N_PARAMS``), so that ``quadtrack.jit`` can compile them: the torque loop runs
at 500 Hz and its cost in Python was the interpreter, not the arithmetic.  ``LegModel`` calls the
same kernels, so the tests of ``leg_model`` (finite differences, MuJoCo's fixed-base dynamics) check
them.  Everything is in the body frame B; joint-space quantities (``M``, ``n``, ``tau``) are frame
invariant.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadtrack.geometry import GRAVITY, inv3_rows
from quadtrack.jit import jit
from quadtrack.locomotion.swing import swing_point
from quadtrack.robot.leg_chain_kernels import (  # noqa: F401 (the leg's formulas, re-exported for the loop)
    DAMPING,
    LIMITS,
    N_PARAMS,
    foot_kinematics,
    foot_kinematics_cs,
    jdot_qdot,
    jdot_qdot_cs,
    joint_trig,
    mass_matrix,
    mass_matrix_cs,
    mass_moment,
    nonlinear_torques,
    nonlinear_torques_cs,
)

Array = np.ndarray

@jit
def operational_inertia(J, M, damping):
    """``Lambda = (J M^-1 J^T + damping I)^-1`` (3, 3) (kg) from the row-major 9-tuples ``J``, ``M``."""
    L = operational_inertia_rows(J, M, damping)
    out = np.empty((3, 3))
    for k in range(9):
        out[k // 3, k % 3] = L[k]
    return out


@jit
def operational_inertia_rows(J, M, damping):
    """:func:`operational_inertia` as a row-major 9-tuple (no arrays in the torque loop)."""
    Mi = inv3_rows(M)
    X = (J[0] * Mi[0] + J[1] * Mi[3] + J[2] * Mi[6], J[0] * Mi[1] + J[1] * Mi[4] + J[2] * Mi[7],
         J[0] * Mi[2] + J[1] * Mi[5] + J[2] * Mi[8],
         J[3] * Mi[0] + J[4] * Mi[3] + J[5] * Mi[6], J[3] * Mi[1] + J[4] * Mi[4] + J[5] * Mi[7],
         J[3] * Mi[2] + J[4] * Mi[5] + J[5] * Mi[8],
         J[6] * Mi[0] + J[7] * Mi[3] + J[8] * Mi[6], J[6] * Mi[1] + J[7] * Mi[4] + J[8] * Mi[7],
         J[6] * Mi[2] + J[7] * Mi[5] + J[8] * Mi[8])
    s00 = X[0] * J[0] + X[1] * J[1] + X[2] * J[2] + damping
    s01 = X[0] * J[3] + X[1] * J[4] + X[2] * J[5]
    s02 = X[0] * J[6] + X[1] * J[7] + X[2] * J[8]
    s10 = X[3] * J[0] + X[4] * J[1] + X[5] * J[2]
    s11 = X[3] * J[3] + X[4] * J[4] + X[5] * J[5] + damping
    s12 = X[3] * J[6] + X[4] * J[7] + X[5] * J[8]
    s20 = X[6] * J[0] + X[7] * J[1] + X[8] * J[2]
    s21 = X[6] * J[3] + X[7] * J[4] + X[8] * J[5]
    s22 = X[6] * J[6] + X[7] * J[7] + X[8] * J[8] + damping
    return inv3_rows((s00, s01, s02, s10, s11, s12, s20, s21, s22))


@jit
def swing_feedforward(prm, q0, q1, q2, d0, d1, d2, ax, ay, az, gx, gy, gz, damping):
    """``J^T Lambda (a_ref - Jdot dq) + n`` (3-tuple, N m) of eq:swing_leg_control: the torque that
    gives the foot the reference acceleration ``a_ref`` (B, m/s^2) under gravity ``g`` (B, m/s^2)."""
    trig = joint_trig(q0, q1, q2)
    c0, s0, c1, s1, c2, s2 = trig
    _, J = foot_kinematics_cs(prm, c0, s0, c1, s1, c2, s2)
    return _swing_torque(prm, trig, J, (d0, d1, d2), (ax, ay, az), (gx, gy, gz), damping)


@jit
def _swing_torque(prm, trig, J, d, a, g, damping):
    """:func:`swing_feedforward` from the joints' :func:`joint_trig` and the foot Jacobian ``J``
    (row-major 9-tuple) the caller already has; ``d`` (joint rates), ``a``, ``g``: 3-tuples."""
    d0, d1, d2 = d
    M = mass_matrix_cs(prm, trig[2], trig[3], trig[4], trig[5])
    n0, n1, n2 = nonlinear_torques_cs(prm, trig, d0, d1, d2, g[0], g[1], g[2])
    L = operational_inertia_rows(J, M, damping)
    j0, j1, j2 = jdot_qdot_cs(prm, trig, d0, d1, d2)
    e0, e1, e2 = a[0] - j0, a[1] - j1, a[2] - j2
    f0 = L[0] * e0 + L[1] * e1 + L[2] * e2
    f1 = L[3] * e0 + L[4] * e1 + L[5] * e2
    f2 = L[6] * e0 + L[7] * e1 + L[8] * e2
    return (J[0] * f0 + J[3] * f1 + J[6] * f2 + n0,
            J[1] * f0 + J[4] * f1 + J[7] * f2 + n1,
            J[2] * f0 + J[5] * f1 + J[8] * f2 + n2)


@jit
def foot_references(q, stance, R, p_base, v_base, w_body, swing_start, footholds, phase, duty, swing_T,
                    swing_height, depth, params):
    """Foot references in B (position m, velocity m/s, acceleration m/s^2), each (4, 3).

    A stance foot stays where it is in the world: its reference is where it is, with velocity
    ``-R^T v - omega_B x p_i``.  A swing foot follows ``swing.swing_point`` (world) from its lift-off
    point to ``depth`` (m) below its foothold (so that it lands firmly), at swing progress
    ``(phase - duty) / (1 - duty)`` (``gait``), mapped into B:
    ``R^T (p_w - p)``, ``R^T (v_w - v) - omega_B x p_ref``, ``R^T a_w``.
    """
    ref_p, ref_v, ref_a = np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3))
    vx, vy, vz = v_base[0], v_base[1], v_base[2]
    w0, w1, w2 = w_body[0], w_body[1], w_body[2]
    # R^T v: the base velocity in B
    bx = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
    by = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
    bz = R[0, 2] * vx + R[1, 2] * vy + R[2, 2] * vz
    for i in range(4):
        if stance[i]:
            p, _ = foot_kinematics(params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
            ref_p[i, 0], ref_p[i, 1], ref_p[i, 2] = p[0], p[1], p[2]
            ref_v[i, 0] = -bx - (w1 * p[2] - w2 * p[1])
            ref_v[i, 1] = -by - (w2 * p[0] - w0 * p[2])
            ref_v[i, 2] = -bz - (w0 * p[1] - w1 * p[0])
            continue
        target = (footholds[i, 0], footholds[i, 1], footholds[i, 2] - depth)
        start = (swing_start[i, 0], swing_start[i, 1], swing_start[i, 2])
        progress = (phase[i] - duty) / (1.0 - duty) if phase[i] >= duty else 0.0
        pwx, pwy, pwz, vwx, vwy, vwz, awx, awy, awz = swing_point(start, target, swing_T, swing_height, progress)
        ex, ey, ez = pwx - p_base[0], pwy - p_base[1], pwz - p_base[2]
        r0 = R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez
        r1 = R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez
        r2 = R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez
        ref_p[i, 0], ref_p[i, 1], ref_p[i, 2] = r0, r1, r2
        ex, ey, ez = vwx - vx, vwy - vy, vwz - vz
        ref_v[i, 0] = (R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez) - (w1 * r2 - w2 * r1)
        ref_v[i, 1] = (R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez) - (w2 * r0 - w0 * r2)
        ref_v[i, 2] = (R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez) - (w0 * r1 - w1 * r0)
        for j in range(3):
            ref_a[i, j] = R[0, j] * awx + R[1, j] * awy + R[2, j] * awz
    return ref_p, ref_v, ref_a


@jit
def leg_control_law(params, q, dq, stance, ref_p, ref_v, ref_a, grf, R, gains, feedforward, scale):
    """eq:leg_control for the four legs: joint torques (12,) (N m), clipped to ``scale`` times the
    torque limits, plus each joint's viscous damping times its velocity ``b_j dq_j`` (the params'
    ``DAMPING``; zero when ``LegControlConfig.damping_compensation`` is off): the law is written for
    an undamped joint, and a joint's damping (2 N m s/rad on Menagerie's Unitree legs, 20 N m at
    10 rad/s of swing) would otherwise brake every swing.

    Args:
        params: (4, N_PARAMS) leg parameter rows.  q, dq: leg joints (12,) (rad, rad/s).
        stance: (4,) bool.  ref_p, ref_v, ref_a: foot references in B (4, 3).
        grf: MPC ground reaction forces (4, 3), world (N); stance feed-forward ``J^T R^T (-f)``.
        R: estimated ``R_I_B`` (3, 3).
        gains: (4, 3) rows ``kp_stance, kd_stance, kp_swing, kd_swing`` (N/m, N s/m).
        feedforward: add eq:swing_leg_control's ``J^T Lambda (a - Jdot dq) + n`` for swing legs.
    """
    tau = np.empty(12)
    # gravity in B: R^T (0, 0, -GRAVITY)
    gx, gy, gz = -GRAVITY * R[2, 0], -GRAVITY * R[2, 1], -GRAVITY * R[2, 2]
    for i in range(4):
        prm = params[i]
        q0, q1, q2 = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        d0, d1, d2 = dq[3 * i], dq[3 * i + 1], dq[3 * i + 2]
        trig = joint_trig(q0, q1, q2)
        p, J = foot_kinematics_cs(prm, trig[0], trig[1], trig[2], trig[3], trig[4], trig[5])
        # foot velocity relative to the body, in B: J dq
        u0 = J[0] * d0 + J[1] * d1 + J[2] * d2
        u1 = J[3] * d0 + J[4] * d1 + J[5] * d2
        u2 = J[6] * d0 + J[7] * d1 + J[8] * d2
        if stance[i]:
            k = 0
            # R^T (-f_i), then J^T of it
            f0, f1, f2 = -grf[i, 0], -grf[i, 1], -grf[i, 2]
            h0 = R[0, 0] * f0 + R[1, 0] * f1 + R[2, 0] * f2
            h1 = R[0, 1] * f0 + R[1, 1] * f1 + R[2, 1] * f2
            h2 = R[0, 2] * f0 + R[1, 2] * f1 + R[2, 2] * f2
            ff0 = J[0] * h0 + J[3] * h1 + J[6] * h2
            ff1 = J[1] * h0 + J[4] * h1 + J[7] * h2
            ff2 = J[2] * h0 + J[5] * h1 + J[8] * h2
        else:
            k = 2
            if feedforward:
                ff0, ff1, ff2 = _swing_torque(prm, trig, J, (d0, d1, d2), (ref_a[i, 0], ref_a[i, 1], ref_a[i, 2]),
                                              (gx, gy, gz), 1e-6)
            else:
                ff0, ff1, ff2 = 0.0, 0.0, 0.0
        e0 = gains[k, 0] * (ref_p[i, 0] - p[0]) + gains[k + 1, 0] * (ref_v[i, 0] - u0)
        e1 = gains[k, 1] * (ref_p[i, 1] - p[1]) + gains[k + 1, 1] * (ref_v[i, 1] - u1)
        e2 = gains[k, 2] * (ref_p[i, 2] - p[2]) + gains[k + 1, 2] * (ref_v[i, 2] - u2)
        # + b dq: the torque the joint's own viscous damping takes from the motor (params' DAMPING)
        t0 = J[0] * e0 + J[3] * e1 + J[6] * e2 + ff0 + prm[DAMPING] * d0
        t1 = J[1] * e0 + J[4] * e1 + J[7] * e2 + ff1 + prm[DAMPING + 1] * d1
        t2 = J[2] * e0 + J[5] * e1 + J[8] * e2 + ff2 + prm[DAMPING + 2] * d2
        l0, l1, l2 = scale * prm[LIMITS], scale * prm[LIMITS + 1], scale * prm[LIMITS + 2]
        tau[3 * i] = min(max(t0, -l0), l0)
        tau[3 * i + 1] = min(max(t1, -l1), l1)
        tau[3 * i + 2] = min(max(t2, -l2), l2)
    return tau


class LegTickModel(NamedTuple):
    """The torque tick's constants for one gait (built once from the description and the config).

    Attributes:
        params: (4, N_PARAMS) leg parameter rows.  gains: (4, 3) rows ``kp_stance, kd_stance,
        kp_swing, kd_swing`` (N/m, N s/m).  duty: the gait's stance fraction.  swing_T: swing
        duration (s).  swing_height: apex of the swing (m).  depth: how far below its foothold a
        swing aims (m).  feedforward: add eq:swing_leg_control's feed-forward.  scale: fraction of
        the torque limits the torques are clipped to.
    """

    params: Array
    gains: Array
    duty: float
    swing_T: float
    swing_height: float
    depth: float
    feedforward: bool
    scale: float


class LegTickWork(NamedTuple):
    """What the torque tick writes in place: the world lift-off points ``swing_start`` (4, 3) (m),
    each written when its leg lifts off, and the last tick's stance flags ``was_stance`` (4,) bool."""

    swing_start: Array
    was_stance: Array


@jit
def torque_tick(model, q, dq, stance, R, p_base, v_base, w_body, grf, swing_start, footholds, phase):
    """``foot_references`` then ``leg_control_law``: one 500 Hz tick, joint torques (12,) (N m).

    ``model``: a :class:`LegTickModel`.  q, dq: leg joints (12,).  stance: (4,) bool.  R: ``R_I_B``
    (3, 3).  p_base, v_base: base position and velocity, world (3,).  w_body: body rate in B (3,).
    grf: MPC forces (4, 3), world (N).  swing_start, footholds: (4, 3), world (m).  phase: (4,).
    """
    ref_p, ref_v, ref_a = foot_references(q, stance, R, p_base, v_base, w_body, swing_start, footholds,
                                          phase, model.duty, model.swing_T, model.swing_height, model.depth,
                                          model.params)
    return leg_control_law(model.params, q, dq, stance, ref_p, ref_v, ref_a, grf, R, model.gains,
                           model.feedforward, model.scale)


@jit
def torque_tick_with_liftoff(model, work, q, dq, stance, R, p_base, v_base, w_body, grf, footholds, phase):
    """``torque_tick`` after recording lift-offs in ``work`` (:class:`LegTickWork`): a leg in
    ``was_stance`` and not in ``stance`` starts its swing at its current world foot position
    (written into ``swing_start``); ``was_stance`` is then set to ``stance``."""
    swing_start, was_stance = work.swing_start, work.was_stance
    for i in range(4):
        if was_stance[i] and not stance[i]:
            f, _ = foot_kinematics(model.params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
            for k in range(3):
                swing_start[i, k] = p_base[k] + R[k, 0] * f[0] + R[k, 1] * f[1] + R[k, 2] * f[2]
        was_stance[i] = stance[i]
    return torque_tick(model, q, dq, stance, R, p_base, v_base, w_body, grf, swing_start, footholds, phase)


@jit
def feet_in_world(params, q, p_base, R):
    """World foot centres (4, 3) (m): ``p + R p_i^B(q_i)``."""
    out = np.empty((4, 3))
    for i in range(4):
        f, _ = foot_kinematics(params[i], q[3 * i], q[3 * i + 1], q[3 * i + 2])
        for k in range(3):
            out[i, k] = p_base[k] + R[k, 0] * f[0] + R[k, 1] * f[1] + R[k, 2] * f[2]
    return out
