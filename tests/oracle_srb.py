"""Test front doors of the SRB model and the MPC's reference: the state from plain arguments, the
reference from a command (the loop builds both in its compiled plan, ``plan_inputs``)."""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import GRAVITY
from quadtrack.locomotion.mpc_kernels import reference_kernel
from quadtrack.locomotion.mpc_problem import BodyCommand
from quadtrack.locomotion.srb_model import NX, com_state

Array = np.ndarray


def state_vector(rpy: Array, p: Array, omega_world: Array, v_world: Array, gravity: float = GRAVITY) -> Array:
    """``x`` (13,) from roll-pitch-yaw (rad), CoM position (m), world angular velocity (rad/s) and
    world CoM velocity (m/s): :func:`com_state` with the CoM at the frame's origin."""
    f = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731
    return com_state(f(rpy), f(p), f(v_world), np.eye(3), f(omega_world), np.zeros(3), float(gravity))


def reference_trajectory(x0: Array, command: BodyCommand, horizon: int, dt: float,
                         origin: Array | None = None) -> Array:
    """``X_ref`` (N, 13) integrated from the command, starting at ``origin = (x, y, yaw)`` (m, m, rad)
    — by default the current planar position and yaw of ``x0``.

    A caller that integrates its own reference origin from the command (and clamps it near the
    robot) gets integral action on the velocity error from the position weights.

    Roll is zero, pitch ``command.pitch``, height ``command.height``; step ``k`` (1..N) has yaw
    ``psi_0 + k dt r`` and planar velocity ``Rz(psi_k) [vx, vy]`` (sec:mpc: "the desired position and
    Euler angles can be obtained by integrating").
    """
    x0 = np.ascontiguousarray(x0, dtype=float)
    x_ref = np.empty((horizon, NX))
    has_origin = origin is not None
    ox = oy = oyaw = 0.0
    if has_origin:
        ox, oy, oyaw = float(origin[0]), float(origin[1]), float(origin[2])
    reference_kernel(x0, float(command.vx), float(command.vy), float(command.yaw_rate), float(command.height),
                     float(command.pitch), has_origin, ox, oy, oyaw, float(dt), x_ref)
    return x_ref
