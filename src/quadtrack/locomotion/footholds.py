"""Raibert-heuristic footholds with a capture-point velocity feedback (Raibert 1986; MIT Cheetah 3).

For a swinging leg that touches down in ``t_td`` (s), the foothold (world, m) is::

    p_f = p_hip(t_td) + (T_st / 2) v_cmd + k (v - v_cmd) + (h / (2 g)) (v x omega_cmd)

* ``p_hip(t_td)``: the shoulder (hip joint shifted out by the thigh offset) of the body predicted
  ``t_td`` ahead with the measured planar velocity ``v`` and the commanded yaw rate;
* ``(T_st / 2) v_cmd``: the neutral point, symmetric about the hip over the stance ``T_st``;
* ``k (v - v_cmd)``: the capture-point term, ``k = sqrt(h / g)`` for a linear inverted pendulum of
  height ``h``; it steps into a velocity error so the next stance corrects it;
* the last term shifts the feet outward in a turn (centripetal).

All velocities are world-frame and planar; the foothold height is the ground plus the foot radius
(the foot centre touches a flat ground at ``ground_height``).  Each term is capped so the foothold
stays within ``max_offset`` (m) of the hip (leg reach).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import rot_z

Array = np.ndarray


@dataclass(frozen=True)
class FootholdConfig:
    """Attributes:
        k_capture: gain ``k`` of the capture-point term (s); ``None`` uses ``sqrt(h / g)``.
        height: pendulum height ``h`` (m).
        gravity: (m/s^2).
        max_offset: largest planar distance of the foothold from the hip (m).
        ground_height: height of the flat ground (m).  foot_radius: (m).
        centripetal: include the turning term.
    """

    k_capture: float | None = None
    height: float = 0.40
    gravity: float = 9.81
    max_offset: float = 0.20
    ground_height: float = 0.0
    foot_radius: float = 0.0265
    centripetal: bool = True

    def __post_init__(self) -> None:
        require(self.height > 0 and self.gravity > 0, ConfigError, "foothold height and gravity must be > 0")
        require(self.k_capture is None or self.k_capture >= 0, ConfigError,
                f"capture-point gain must be >= 0 s, got {self.k_capture}")
        require(self.max_offset > 0, ConfigError, f"max_offset must be > 0 m, got {self.max_offset}")

    @property
    def k(self) -> float:
        return math.sqrt(self.height / self.gravity) if self.k_capture is None else self.k_capture


def raibert_footholds(
    p_body: Array,
    yaw: float,
    v_world: Array,
    v_cmd_world: Array,
    yaw_rate_cmd: float,
    shoulders_body: Array,
    time_to_touchdown: Array,
    stance_duration: float,
    config: FootholdConfig,
) -> Array:
    """Footholds (4, 3), world frame (m).

    Args:
        p_body: body frame origin, world (m), (3,).  yaw: heading (rad).
        v_world: measured base velocity, world (m/s), (3,) (only x, y used).
        v_cmd_world: commanded base velocity, world (m/s), (3,) or (2,).
        yaw_rate_cmd: commanded yaw rate (rad/s).
        shoulders_body: (4, 3) shoulder positions in the body frame (m) — hip joint plus thigh offset.
        time_to_touchdown: (4,) time until each leg lands (s).
        stance_duration: ``T_st`` (s).
    """
    v = np.array([v_world[0], v_world[1], 0.0])
    v_cmd = np.array([v_cmd_world[0], v_cmd_world[1], 0.0])
    omega_cmd = np.array([0.0, 0.0, yaw_rate_cmd])
    out = np.zeros((4, 3))
    for i in range(4):
        t_td = float(time_to_touchdown[i])
        yaw_td = yaw + yaw_rate_cmd * (t_td + 0.5 * stance_duration)
        hip = np.asarray(p_body, float) + v * t_td + rot_z(yaw_td) @ np.array(
            [shoulders_body[i][0], shoulders_body[i][1], 0.0])
        offset = 0.5 * stance_duration * v_cmd + config.k * (v - v_cmd)
        if config.centripetal:
            offset = offset + 0.5 * config.height / config.gravity * np.cross(v, omega_cmd)
        norm = float(np.linalg.norm(offset[:2]))
        if norm > config.max_offset:
            offset *= config.max_offset / norm
        out[i, :2] = hip[:2] + offset[:2]
        out[i, 2] = config.ground_height + config.foot_radius
    return out
