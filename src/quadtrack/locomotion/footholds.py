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
from typing import NamedTuple

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.geometry import GRAVITY
from quadtrack.jit import jit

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
    gravity: float = GRAVITY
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

    def params(self) -> FootholdParams:
        """The record :func:`raibert_footholds` takes."""
        return FootholdParams(k=float(self.k),
                              turn_gain=0.5 * self.height / self.gravity if self.centripetal else 0.0,
                              max_offset=float(self.max_offset), z=float(self.ground_height + self.foot_radius))


class FootholdParams(NamedTuple):
    """The foothold law's constants (``FootholdConfig.params``): capture gain ``k`` (s), turning
    gain ``turn_gain = h / (2 g)`` (s^2; 0 without the turning term), ``max_offset`` (m) and the
    foothold height ``z`` (m, ground plus foot radius)."""

    k: float
    turn_gain: float
    max_offset: float
    z: float


@jit
def raibert_footholds(p_body, yaw, v_world, v_cmd_world, yaw_rate_cmd, shoulders_body, time_to_touchdown,
                      stance_duration, params):
    """Footholds (4, 3), world frame (m), by the module docstring's law.

    Args:
        p_body: body frame origin, world (m), (3,).  yaw: heading (rad).
        v_world: measured base velocity, world (m/s), (3,) (only x, y used).
        v_cmd_world: commanded base velocity, world (m/s), (3,) or (2,).
        yaw_rate_cmd: commanded yaw rate (rad/s).
        shoulders_body: (4, 3) shoulder positions in the body frame (m) — hip joint plus thigh offset.
        time_to_touchdown: (4,) time until each leg lands (s).
        stance_duration: ``T_st`` (s).  params: :class:`FootholdParams`.
    """
    # the offset from the hip is the same for every leg
    k, turn_gain, max_offset = params.k, params.turn_gain, params.max_offset
    vx, vy = v_world[0], v_world[1]
    cx, cy = v_cmd_world[0], v_cmd_world[1]
    ox = 0.5 * stance_duration * cx + k * (vx - cx) + turn_gain * vy * yaw_rate_cmd     # v x (0, 0, omega_cmd)
    oy = 0.5 * stance_duration * cy + k * (vy - cy) - turn_gain * vx * yaw_rate_cmd
    norm = math.sqrt(ox * ox + oy * oy)
    if norm > max_offset:
        ox, oy = ox * max_offset / norm, oy * max_offset / norm
    # the four hips at touchdown: p + v t_td + Rz(yaw_td) (s_x, s_y, 0)
    out = np.empty((4, 3))
    for i in range(4):
        t_td = time_to_touchdown[i]
        yaw_td = yaw + yaw_rate_cmd * (t_td + 0.5 * stance_duration)
        c, s = math.cos(yaw_td), math.sin(yaw_td)
        out[i, 0] = (p_body[0] + vx * t_td + (c * shoulders_body[i, 0] - s * shoulders_body[i, 1])) + ox
        out[i, 1] = (p_body[1] + vy * t_td + (s * shoulders_body[i, 0] + c * shoulders_body[i, 1])) + oy
        out[i, 2] = params.z
    return out
