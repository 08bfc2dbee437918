"""The standing height a robot's legs give when its mapping file names none.

The reference robot (``robot.scaling.REFERENCE_ROBOT``, the Aliengo-class ``aliengo-kinova``)
stands at 0.40 m with its legs stretched to :data:`REFERENCE_EXTENSION` of their length; a robot
of other legs stands as stretched (dynamic similarity's ``lam h_0``, with its own thigh-joint
height and foot radius).  Apart from ``robot.scaling`` so that reading a model
(``robot.model_reading``) needs no built-in robot.
"""

from __future__ import annotations

import numpy as np

#: :func:`leg_extension` of the reference robot's legs at its 0.40 m standing height
#: (``tests/test_robot_check.py`` derives it again from the built-in robot).
REFERENCE_EXTENSION = 0.747


def _leg_lengths(chains) -> np.ndarray:
    """Each leg's thigh-joint-to-knee plus knee-to-foot length (m), (4,)."""
    return np.array([float(np.linalg.norm(np.subtract(c.anchors[2], c.anchors[1]))
                           + np.linalg.norm(np.subtract(c.foot, c.anchors[2]))) for c in chains])


def leg_extension(chains, height: float) -> float:
    """How far the legs stand stretched at base height ``height`` (m), (-): the mean over the legs of
    the thigh joint's height over the foot centre, ``z_thigh + height - r``, over the leg length ``L``
    (``z_thigh`` the thigh joint's z in the body frame, ``r`` the foot radius); 1 is a straight leg."""
    drop = np.array([float(c.anchors[1][2]) + height - float(c.foot_radius) for c in chains])
    return float(np.mean(drop / _leg_lengths(chains)))


def derived_standing_height(chains, extension: float | None = None) -> float:
    """The derived standing height (m) of the base body's origin for four leg chains: the legs
    stretched as far as the reference robot's at its standing height (``e = leg_extension``, about
    0.75 for the 0.40 m Aliengo-class robot; or ``extension``), ``h = mean_k(e L_k - z_thigh,k + r_k)``.
    It is dynamic similarity's ``lam h_0`` with the robot's own thigh-joint height and foot radius in
    place of scaled ones; for the reference robot it is its own standing height."""
    if extension is None:
        extension = REFERENCE_EXTENSION
    h = extension * _leg_lengths(chains) - np.array([float(c.anchors[1][2]) - float(c.foot_radius) for c in chains])
    return float(np.mean(h))
