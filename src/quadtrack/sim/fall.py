"""The one definition of a fall, relative to the robot's own standing height.

A legged robot has fallen when its base is far below the height it stands at, or when its body is
tipped so far that its legs can no longer hold it up.  Both limits are relative, so the same rule
holds for a 0.27 m Go2-class robot and a 0.55 m B1-class one:

* height: the base body's origin below ``height_fraction * h_0``, with ``h_0`` the robot's standing
  height (``RobotDescription.nominal_height``) above the ground (z = 0);
* tilt: the angle between the body's z axis and the world's, ``acos(R_I_B[2, 2])``, above
  ``max_tilt``.  For ZYX Euler angles ``R_I_B[2, 2] = cos(pitch) cos(roll)``.

The fall is judged on the simulator's ground truth (the experiment's measurement, never the
controller's input).  It is apart from the runner's safe stop (``sim.runner``), which latches on the
controller's own estimate (tilt, non-finite values, exceptions, failing QPs) and is counted on its
own: a safe stop that leaves the robot standing is not a fall, and a robot that falls without a
latched stop has still fallen.

``height_fraction = 0.5``: a walking robot's posture keeps its base above 0.8 of its standing height
(the behaviours' crouch is 0.08 m of 0.40 m), while a robot collapsed on the ground lies lower (a
Go2-class robot slumped on its side after a tilt stop: 0.12 of 0.32 m, 0.37 of it; the project's
former fixed 0.15 m was 0.375 of the Aliengo-class robot's 0.40 m and missed that one).
``max_tilt = 0.8`` rad (46 degrees) lies beyond any pose a trotting robot recovers from and beyond
the safe stop's 0.7 rad, so a robot caught by the safe stop and still standing is not counted fallen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require


@dataclass(frozen=True)
class FallRule:
    """Attributes:
        height_fraction: the base below this fraction of the standing height is a fall (-), in (0, 1).
        max_tilt: the body's z axis more than this from the vertical is a fall (rad), in (0, pi).
    """

    height_fraction: float = 0.5
    max_tilt: float = 0.8

    def __post_init__(self) -> None:
        require(0.0 < self.height_fraction < 1.0, ConfigError,
                f"fall.height_fraction must lie in (0, 1), got {self.height_fraction}")
        require(0.0 < self.max_tilt < math.pi, ConfigError,
                f"fall.max_tilt must lie in (0, pi) rad, got {self.max_tilt}")

    def min_height(self, standing_height: float) -> float:
        """The base height (m) below which a robot standing at ``standing_height`` (m) has fallen."""
        return self.height_fraction * float(standing_height)


def body_up_z(rpy) -> np.ndarray:
    """``R_I_B[2, 2] = cos(roll) cos(pitch)``, the cosine of the tilt, from roll-pitch-yaw (rad),
    (3,) or (n, 3); shape () or (n,)."""
    rpy = np.asarray(rpy, float)
    return np.cos(rpy[..., 0]) * np.cos(rpy[..., 1])


def fallen(height, up_z, standing_height: float, rule: FallRule | None = None):
    """Whether the robot has fallen (see the module docstring).

    Args:
        height: base body origin above the ground (m), a scalar or (n,).
        up_z: ``R_I_B[2, 2]``, the world z component of the body's z axis (-), same shape.
        standing_height: the robot's standing height (m).
        rule: the limits (default :class:`FallRule`).

    Returns:
        a bool for scalars, else a bool array (n,): fallen at each instant.
    """
    rule = rule or FallRule()
    h = np.asarray(height, float)
    c = np.clip(np.asarray(up_z, float), -1.0, 1.0)
    out = (h < rule.min_height(standing_height)) | (c < math.cos(rule.max_tilt))
    return bool(out) if out.ndim == 0 else out


def ever_fallen(height, up_z, standing_height: float, rule: FallRule | None = None) -> bool:
    """Whether the robot fell at any instant of a time series (n,) (:func:`fallen`)."""
    return bool(np.any(fallen(np.atleast_1d(height), np.atleast_1d(up_z), standing_height, rule)))
