"""What the MPC needs at each of its ticks, from the estimate, the gait and the command — in one
compiled call (``quadtrack.jit``), since at 100 Hz its two dozen small NumPy steps cost more than
the QP build.

For ``LocomotionController.update_mpc``:

* the slew-limited command ``(v_x, v_y, omega_z)`` (body frame), each component moving at most
  ``max_accel dt`` towards its target, zero while standing;
* the SRB state ``x_0`` (13,) (``srb_model.state_vector``) at the whole robot's CoM:
  ``c = p + R c_B``, ``c_dot = v + omega x (R c_B)``;
* the contact table (N, 4): the walking gait's flags at ``t + k dt``, all stance before the walk;
* the Raibert footholds (``footholds``) with the time to each leg's next touchdown (``gait``);
* the lever-arm feet (N, 4, 3): where a foot is now until the table lifts it, then its foothold;
* the time until which the stance set cannot change (the gait's next phase boundary).
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.jit import jit
from quadtrack.locomotion.footholds import raibert_footholds_kernel
from quadtrack.locomotion.gait import (
    contacts_at_kernel,
    next_touchdown_kernel,
    phase_and_contact_kernel,
    time_to_next_switch_kernel,
)
from quadtrack.locomotion.leg_kernels import feet_in_world


@jit
def plan_inputs(t, target, command_now, dt_cmd, max_accel, stand_time, position, velocity, R, rpy, omega_world,
                com_body, gravity, q_legs, leg_params, t0, period, offsets, duty, horizon, dt, shoulders, stance_T,
                k_capture, turn_gain, max_offset, foot_z):
    """Returns ``(command (3,), x0 (13,), schedule (N, 4), footholds (4, 3), feet (N, 4, 3),
    stance_valid_until (s))``; see the module docstring."""
    standing = t < stand_time
    step = max_accel * dt_cmd
    cmd = np.empty(3)
    for i in range(3):
        cmd[i] = 0.0 if standing else command_now[i] + min(max(target[i] - command_now[i], -step), step)
    # SRB state at the CoM
    x0 = np.empty(13)
    rc = np.empty(3)
    for i in range(3):
        rc[i] = R[i, 0] * com_body[0] + R[i, 1] * com_body[1] + R[i, 2] * com_body[2]
    w = omega_world
    x0[0:3] = rpy
    for i in range(3):
        x0[3 + i] = position[i] + rc[i]
        x0[6 + i] = w[i]
    x0[9] = velocity[0] + (w[1] * rc[2] - w[2] * rc[1])
    x0[10] = velocity[1] + (w[2] * rc[0] - w[0] * rc[2])
    x0[11] = velocity[2] + (w[0] * rc[1] - w[1] * rc[0])
    x0[12] = gravity
    # contact table: the walking gait's, all stance before the walk starts
    times = t + np.arange(horizon) * dt
    schedule = np.ones((horizon, 4), dtype=np.bool_) if duty >= 1.0 else contacts_at_kernel(times, t0, period, offsets,
                                                                                        duty)
    for k in range(horizon):
        if times[k] < stand_time:
            schedule[k, :] = True
    if duty >= 1.0:    # a walking gait that never lifts a foot
        td = np.zeros(4)
        valid_until = stand_time if standing else np.inf
    elif standing:
        td = np.zeros(4)
        valid_until = stand_time
    else:
        phase, contact = np.empty(4), np.empty(4, dtype=np.bool_)
        phase_and_contact_kernel(t, t0, period, offsets, duty, phase, contact)
        td = next_touchdown_kernel(phase, contact, duty, period)
        valid_until = t + time_to_next_switch_kernel(phase, duty, period)
    yaw = rpy[2]
    c, s = math.cos(yaw), math.sin(yaw)
    v_cmd = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1], 0.0])
    footholds = raibert_footholds_kernel(position, yaw, velocity, v_cmd, cmd[2], shoulders, td, stance_T, k_capture,
                                         turn_gain, max_offset, foot_z)
    now = feet_in_world(leg_params, q_legs, position, R)
    feet = np.empty((horizon, 4, 3))
    for i in range(4):
        lifted = False
        for k in range(horizon):
            lifted = lifted or not schedule[k, i]
            for j in range(3):
                feet[k, i, j] = footholds[i, j] if lifted else now[i, j]
    return cmd, x0, schedule, footholds, feet, valid_until
