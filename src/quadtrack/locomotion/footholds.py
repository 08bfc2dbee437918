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
    # the offset from the hip is the same for every leg
    offset = 0.5 * stance_duration * v_cmd + config.k * (v - v_cmd)
    if config.centripetal:
        # v x (0, 0, omega_cmd), written out
        offset = offset + 0.5 * config.height / config.gravity * np.array(
            [v[1] * yaw_rate_cmd, -v[0] * yaw_rate_cmd, 0.0])
    norm = math.sqrt(offset[0] * offset[0] + offset[1] * offset[1])
    if norm > config.max_offset:
        offset *= config.max_offset / norm
    # the four hips at touchdown: p + v t_td + Rz(yaw_td) (s_x, s_y, 0)
    t_td = np.asarray(time_to_touchdown, float)
    yaw_td = yaw + yaw_rate_cmd * (t_td + 0.5 * stance_duration)
    c, s = np.cos(yaw_td), np.sin(yaw_td)
    sh = np.asarray(shoulders_body, float)
    p = np.asarray(p_body, float)
    out = np.empty((4, 3))
    out[:, 0] = (p[0] + v[0] * t_td + (c * sh[:, 0] - s * sh[:, 1])) + offset[0]
    out[:, 1] = (p[1] + v[1] * t_td + (s * sh[:, 0] + c * sh[:, 1])) + offset[1]
    out[:, 2] = config.ground_height + config.foot_radius
    return out
