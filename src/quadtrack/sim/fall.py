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

``height_fraction = 0.4``, ``max_tilt = 0.75`` rad (43 degrees), from what the Menagerie robots did:
a Go2-class robot slumped on the ground after a tilt stop lay at 0.12 m of its 0.32 m (0.37) with
0.76 rad of roll — a fall, which the project's former fixed 0.15 m missed — while one crouched to
0.153 m (0.48) and walked on at 0.28 rad of pitch, not a fall.  A walking robot's posture keeps its
base above 0.8 of its standing height (the behaviours' crouch is 0.08 m of 0.40 m), and the safe
stop latches at 0.7 rad of estimated tilt, below this one.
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

    height_fraction: float = 0.4
    max_tilt: float = 0.75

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


def fallen_now(ground_truth, standing_height: float, rule: FallRule | None = None) -> bool:
    """Whether the simulated robot has fallen at this instant, from the world's ground truth
    (``base_position()``, ``base_rotation()``; :func:`fallen`): what every run judges a fall by."""
    return fallen(ground_truth.base_position()[2], ground_truth.base_rotation()[2, 2], standing_height, rule)


def ever_fallen(height, up_z, standing_height: float, rule: FallRule | None = None) -> bool:
    """Whether the robot fell at any instant of a time series (n,) (:func:`fallen`)."""
    return bool(np.any(fallen(np.atleast_1d(height), np.atleast_1d(up_z), standing_height, rule)))
