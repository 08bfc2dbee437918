"""What the MPC needs at each of its ticks, from the estimate, the gait and the command — in one
compiled call (``quadtrack.jit``), since at 100 Hz its two dozen small NumPy steps cost more than
the QP build.

For ``LocomotionController.update_mpc``:

* the slew-limited command ``(v_x, v_y, omega_z)`` (body frame), each component moving at most
  ``max_accel dt`` towards its target, zero while standing;
* the SRB state ``x_0`` (13,) at the whole robot's CoM (``srb_model.com_state``);
* the contact table (N, 4): the walking gait's (``gait.contact_table``), all stance before the walk;
* the Raibert footholds (``footholds.raibert_footholds``) with the time to each leg's next
  touchdown (``gait``);
* the lever-arm feet (N, 4, 3): where a foot is now until the table lifts it, then its foothold;
* the time until which the stance set cannot change (the gait's next phase boundary).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quadtrack.jit import jit
from quadtrack.locomotion.footholds import FootholdParams, raibert_footholds
from quadtrack.locomotion.gait import contact_table, phase_and_contact, time_to_next_switch, touchdown_times
from quadtrack.locomotion.leg_kernels import feet_in_world
from quadtrack.locomotion.srb_model import com_state

Array = np.ndarray


class PlanModel(NamedTuple):
    """The constants of ``plan_inputs`` (built from the description and the config; again when the
    arm's pose changes the CoM).

    Attributes:
        max_accel: slew limit of the command (m/s^2, rad/s^2).  stand_time: standing phase (s).
        com_body: the robot's CoM in B (m), (3,).  gravity: (m/s^2).
        leg_params: (4, N_PARAMS) leg parameter rows.
        t0, period, offsets, duty: the walking gait (s, s, (4,), stance fraction).
        horizon: MPC steps ``N``.  dt: MPC step (s).
        shoulders: (4, 3) shoulders in B (m).  stance_T: the walking gait's stance duration (s).
        footholds: the foothold law's :class:`footholds.FootholdParams`.
    """

    max_accel: float
    stand_time: float
    com_body: Array
    gravity: float
    leg_params: Array
    t0: float
    period: float
    offsets: Array
    duty: float
    horizon: int
    dt: float
    shoulders: Array
    stance_T: float
    footholds: FootholdParams


@jit
def plan_inputs(model, t, target, command_now, dt_cmd, position, velocity, R, rpy, omega_world, q_legs):
    """Returns ``(command (3,), x0 (13,), schedule (N, 4), footholds (4, 3), feet (N, 4, 3),
    stance_valid_until (s))``; see the module docstring.

    Args:
        model: :class:`PlanModel`.  t: controller time (s).  target: the commanded ``(v_x, v_y,
        omega_z)`` (3,).  command_now: the slew-limited command so far (3,).  dt_cmd: time since
        the last call (s).  position, velocity: the base estimate, world (3,).  R: ``R_I_B`` (3, 3).
        rpy: roll, pitch, yaw (3,).  omega_world: (3,).  q_legs: leg joints (12,).
    """
    m = model
    horizon, duty, period, offsets, t0, stand_time = m.horizon, m.duty, m.period, m.offsets, m.t0, m.stand_time
    standing = t < stand_time
    step = m.max_accel * dt_cmd
    cmd = np.empty(3)
    for i in range(3):
        cmd[i] = 0.0 if standing else command_now[i] + min(max(target[i] - command_now[i], -step), step)
    x0 = com_state(rpy, position, velocity, R, omega_world, m.com_body, m.gravity)
    # contact table: the walking gait's, all stance before the walk starts
    times = t + np.arange(horizon) * m.dt
    schedule = contact_table(t, t0, period, offsets, duty, horizon, m.dt)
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
        phase_and_contact(t, t0, period, offsets, duty, phase, contact)
        td = touchdown_times(phase, contact, duty, period)
        valid_until = t + time_to_next_switch(phase, duty, period)
    yaw = rpy[2]
    c, s = math.cos(yaw), math.sin(yaw)
    v_cmd = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1], 0.0])
    footholds = raibert_footholds(position, yaw, velocity, v_cmd, cmd[2], m.shoulders, td, m.stance_T, m.footholds)
    now = feet_in_world(m.leg_params, q_legs, position, R)
    feet = np.empty((horizon, 4, 3))
    for i in range(4):
        lifted = False
        for k in range(horizon):
            lifted = lifted or not schedule[k, i]
            for j in range(3):
                feet[k, i, j] = footholds[i, j] if lifted else now[i, j]
    return cmd, x0, schedule, footholds, feet, valid_until
