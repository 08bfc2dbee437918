"""Per-leg kinematics and fixed-base dynamics: the controller's own leg model.

Geometry (``robot.description.LegDescription``; body frame B, leg ``i`` with side signs
``(s_x, s_y) = LEG_SIDES[i]``)::

    o_0 = (s_x hip_x, s_y hip_y, 0)                      hip abduction joint, axis x_B
    o_1 = o_0 + Rx(q_0) (0, s_y d, 0)                     thigh joint, axis Rx(q_0) y
    o_2 = o_1 + Rx(q_0) Ry(q_1) (0, 0, -l_1)              knee, same axis
    p   = o_2 + Rx(q_0) Ry(q_1 + q_2) (0, 0, -l_2)        foot (sphere) centre

Foot Jacobian ``J = dp/dq`` (3, 3) is analytic: column ``j`` is ``a_j x (p - o_j)``.

Dynamics: each leg is treated as a fixed-base 3-link chain on the body (the paper's
eq:swing_leg_control is written in B and neglects the base motion), so

    M(q) qdd + n(q, qd) = tau,   M = sum_k m_k Jv_k^T Jv_k + Jw_k^T R_k I_k R_k^T Jw_k + diag(armature)
    n = C(q, qd) qd + G(q),      G = -sum_k m_k Jv_k^T g_B

with ``Jv_k, Jw_k`` the Jacobians of link ``k``'s CoM and ``g_B`` gravity in B (from the estimated
attitude).  ``n`` comes from recursive Newton-Euler with zero joint acceleration.  Mass properties
are the description's (front-right values; the other legs mirror y, and the rear hips mirror x —
the same rule as ``robot.mjcf``).

This model, not a MuJoCo model, is the controller's: it is fed the estimated state only, costs no
simulator handle, and is checked against MuJoCo's own fixed-base dynamics in the tests.
"""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import rot_x, rot_y
from quadtrack.robot.description import LEG_SIDES, LegDescription

Array = np.ndarray
_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])


def cross3(a: Array, b: Array) -> Array:
    """``a x b`` of two (3,) vectors; ``np.cross`` costs about 30x more on one pair, and the torque
    loop calls this thousands of times per simulated second."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class LegModel:
    """Kinematics and dynamics of leg ``index`` (``LEG_NAMES`` order) in the body frame."""

    def __init__(self, leg: LegDescription, index: int) -> None:
        self.leg = leg
        self.index = index
        sx, sy = LEG_SIDES[index]
        self.sx, self.sy = sx, sy
        self.hip = np.array([sx * leg.hip_x, sy * leg.hip_y, 0.0])
        self.shoulder = self.hip + np.array([0.0, sy * leg.thigh_offset, 0.0])
        self._d = np.array([0.0, sy * leg.thigh_offset, 0.0])
        self._l1 = np.array([0.0, 0.0, -leg.thigh_length])
        self._l2 = np.array([0.0, 0.0, -leg.calf_length])

        def mirrored(link, flip_x):
            cx, cy, cz = link.com
            return np.array([sx * cx if flip_x else cx, -sy * cy, cz]), np.diag(link.inertia), link.mass

        self._links = [mirrored(leg.hip, True), mirrored(leg.thigh, False), mirrored(leg.calf, False)]
        self._armature = np.array([leg.hip_joint.armature, leg.thigh_joint.armature, leg.calf_joint.armature])
        self._cache_key: tuple[float, float, float] | None = None
        self._cache = None
        self._foot_key: tuple[float, float, float] | None = None
        self._foot_cache: tuple[Array, Array] | None = None
        self.torque_limits = np.array([leg.hip_joint.torque_limit, leg.thigh_joint.torque_limit,
                                       leg.calf_joint.torque_limit])

    # ---------------------------------------------------------------- kinematics
    def _frames(self, q: Array):
        # the torque loop asks for FK, J, M and n at the same q: compute the frames once
        key = (float(q[0]), float(q[1]), float(q[2]))
        if key == self._cache_key:
            return self._cache
        self._cache_key = key
        self._cache = self._compute_frames(q)
        return self._cache

    def _compute_frames(self, q: Array):
        R0 = rot_x(q[0])
        R1 = R0 @ rot_y(q[1])
        R2 = R0 @ rot_y(q[1] + q[2])
        o0 = self.hip
        o1 = o0 + R0 @ self._d
        o2 = o1 + R1 @ self._l1
        p = o2 + R2 @ self._l2
        a1 = R0 @ _EY
        return (R0, R1, R2), (o0, o1, o2), (_EX, a1, a1), p

    def _foot(self, q: Array) -> tuple[Array, Array]:
        # closed form of the chain above: in the abduction frame the foot is
        # (x, y0, z0) = (-l1 s1 - l2 s12, s_y d, -l1 c1 - l2 c12), then rotated by Rx(q0)
        q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
        key = (q0, q1, q2)
        if key == self._foot_key:
            return self._foot_cache
        l1, l2 = self.leg.thigh_length, self.leg.calf_length
        c0, s0 = np.cos(q0), np.sin(q0)
        c1, s1 = np.cos(q1), np.sin(q1)
        c12, s12 = np.cos(q1 + q2), np.sin(q1 + q2)
        x = -l1 * s1 - l2 * s12
        y0 = float(self._d[1])
        z0 = -l1 * c1 - l2 * c12
        p = self.hip + np.array([x, c0 * y0 - s0 * z0, s0 * y0 + c0 * z0])
        J = np.array([
            [0.0, z0, -l2 * c12],
            [-s0 * y0 - c0 * z0, s0 * x, -s0 * l2 * s12],
            [c0 * y0 - s0 * z0, -c0 * x, c0 * l2 * s12],
        ])
        self._foot_key, self._foot_cache = key, (p, J)
        return p, J

    def forward(self, q: Array) -> Array:
        """Foot centre in B (m), (3,)."""
        return self._foot(q)[0]

    def jacobian(self, q: Array) -> Array:
        """Foot Jacobian ``dp/dq`` in B (3, 3) (m/rad); column ``j`` equals ``a_j x (p - o_j)``."""
        return self._foot(q)[1]

    def foot_velocity(self, q: Array, dq: Array) -> Array:
        """Foot velocity relative to the body, in B (m/s), (3,): ``J dq``."""
        return self.jacobian(q) @ np.asarray(dq, float)

    def calf_angular_velocity(self, q: Array, dq: Array) -> Array:
        """Angular velocity of the calf (and foot sphere) relative to the body, in B (rad/s), (3,)."""
        # axes: x_B for the abduction, Rx(q0) y_B = (0, cos q0, sin q0) for thigh and knee
        w = float(dq[1] + dq[2])
        return np.array([float(dq[0]), np.cos(q[0]) * w, np.sin(q[0]) * w])

    def jacobian_dot_qdot(self, q: Array, dq: Array, eps: float = 1e-6) -> Array:
        """``Jdot dq`` (3,) (m/s^2): the derivative of ``J`` along ``dq``, by central differences."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        n = float(np.linalg.norm(dq))
        if n < 1e-12:
            return np.zeros(3)
        h = eps / n
        return (self.jacobian(q + h * dq) - self.jacobian(q - h * dq)) @ dq / (2.0 * h)

    def inverse(self, p: Array, q_guess: Array | None = None, iterations: int = 50) -> Array:
        """Joint angles (3,) placing the foot centre at ``p`` (B, m) by damped Newton steps (knee back)."""
        p = np.asarray(p, float)
        q = np.array([0.0, 0.8, -1.6]) if q_guess is None else np.array(q_guess, float)
        for _ in range(iterations):
            e = p - self.forward(q)
            if np.linalg.norm(e) < 1e-10:
                break
            J = self.jacobian(q)
            q = q + np.linalg.solve(J.T @ J + 1e-6 * np.eye(3), J.T @ e)
        return q

    # ---------------------------------------------------------------- dynamics
    def _link_jacobians(self, q: Array):
        rots, origins, axes, _ = self._frames(q)
        out = []
        for k, (com, inertia, mass) in enumerate(self._links):
            c = origins[k] + rots[k] @ com
            Jv = np.zeros((3, 3))
            Jw = np.zeros((3, 3))
            for j in range(k + 1):
                Jv[:, j] = cross3(axes[j], c - origins[j])
                Jw[:, j] = axes[j]
            out.append((Jv, Jw, rots[k] @ inertia @ rots[k].T, mass))
        return out

    def mass_moment(self, q: Array) -> Array:
        """``sum_k m_k c_k`` (3,) (kg m): the first mass moment of the leg's links in B."""
        rots, origins, _, _ = self._frames(np.asarray(q, float))
        return sum(m * (origins[k] + rots[k] @ com) for k, (com, _I, m) in enumerate(self._links))

    def mass_matrix(self, q: Array) -> Array:
        """Joint-space inertia ``M(q)`` (3, 3) (kg m^2), armature included."""
        M = np.diag(self._armature)
        for Jv, Jw, I_B, m in self._link_jacobians(np.asarray(q, float)):
            M = M + m * Jv.T @ Jv + Jw.T @ I_B @ Jw
        return M

    def gravity_torque(self, q: Array, gravity_body: Array) -> Array:
        """``G(q)`` (3,) (N m) for gravity ``gravity_body`` (m/s^2) in B (e.g. ``R_I_B^T (0, 0, -9.81)``)."""
        G = np.zeros(3)
        for Jv, _Jw, _I, m in self._link_jacobians(np.asarray(q, float)):
            G -= m * Jv.T @ np.asarray(gravity_body, float)
        return G

    def coriolis(self, q: Array, dq: Array) -> Array:
        """``C(q, dq) dq`` (3,) (N m): velocity-product torques (RNEA without gravity)."""
        return self._rnea(np.asarray(q, float), np.asarray(dq, float), np.zeros(3))

    def nonlinear(self, q: Array, dq: Array, gravity_body: Array) -> Array:
        """``n = C dq + G`` (3,) (N m) of eq:swing_leg_control, by recursive Newton-Euler with zero
        joint acceleration."""
        return self._rnea(np.asarray(q, float), np.asarray(dq, float), np.asarray(gravity_body, float))

    def _rnea(self, q: Array, dq: Array, gravity_body: Array) -> Array:
        # Newton-Euler in body coordinates; a base acceleration of -g stands in for gravity.
        rots, origins, axes, _ = self._frames(q)
        w = np.zeros(3)
        dw = np.zeros(3)
        acc = -gravity_body
        o_prev = origins[0]
        forces, moments, arms = [], [], []
        for k, (com, inertia, mass) in enumerate(self._links):
            o = origins[k]
            r = o - o_prev
            acc = acc + cross3(dw, r) + cross3(w, cross3(w, r))  # joint origin k
            wk = w + axes[k] * dq[k]
            dw = dw + cross3(w, axes[k] * dq[k])
            w = wk
            rc = rots[k] @ com
            a_c = acc + cross3(dw, rc) + cross3(w, cross3(w, rc))
            I_B = rots[k] @ inertia @ rots[k].T
            forces.append(mass * a_c)
            moments.append(I_B @ dw + cross3(w, I_B @ w))
            arms.append(rc)
            o_prev = o
        tau = np.zeros(3)
        f_next = np.zeros(3)
        n_next = np.zeros(3)
        for k in (2, 1, 0):
            # moment about joint origin k of everything outboard of it
            r_next = (origins[k + 1] - origins[k]) if k < 2 else np.zeros(3)
            n_k = moments[k] + cross3(arms[k], forces[k]) + n_next + cross3(r_next, f_next)
            f_next = forces[k] + f_next
            n_next = n_k
            tau[k] = float(axes[k] @ n_k)
        return tau

    def operational_inertia(self, q: Array, damping: float = 1e-6) -> Array:
        """``Lambda = (J M^-1 J^T)^-1`` (3, 3) (kg), regularised near singular (straight-leg) poses."""
        J = self.jacobian(q)
        inv = J @ np.linalg.solve(self.mass_matrix(q), J.T)
        return np.linalg.inv(inv + damping * np.eye(3))


def make_leg_models(leg: LegDescription) -> list[LegModel]:
    """The four legs in ``LEG_NAMES`` order."""
    return [LegModel(leg, i) for i in range(4)]
