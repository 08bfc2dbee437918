"""Shared plain types: what the layers hand each other (no behaviour).

* the sensor readings a ``Robot`` delivers (``sim.robot_interface``; a hardware driver would deliver
  the same): :class:`ImuReading`, :class:`JointReading`, :class:`CameraFrame`;
* the estimated base state the servo is given: :class:`BaseState`;
* the target's feature layout, which both the virtual points of the servo and the marker board of
  the simulated target are built from: :func:`feature_layout`, :data:`FEATURE_OFFSETS`.

Joint order: 12 leg joints in ``LEG_NAMES`` order (FR, FL, RR, RL) with (hip, thigh, calf) per leg,
then the arm's joints 1..6 (the DH joint variables of ``ArmKinematics``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

#: Side of the square of the four feature points (m) and how far its centre sits below the grasp
#: point (m): the paper's markers 0.15 m below the target.
FEATURE_SIDE = 0.2
FEATURE_DROP = 0.15


def feature_layout(side: float = FEATURE_SIDE, drop: float = FEATURE_DROP) -> np.ndarray:
    """The four feature points relative to the grasp point, (4, 3) in m, target frame (world-aligned).

    Corners of a square of side ``side`` in the target's y-z plane, centred ``drop`` below the grasp
    point, in the order seen by a robot looking along +x: top-left, top-right, bottom-right,
    bottom-left (image right is -y, image up is +z).
    """
    h, c = 0.5 * side, -drop
    return np.array([[0.0, h, c + h], [0.0, -h, c + h], [0.0, -h, c - h], [0.0, h, c - h]])


#: The project's feature layout (:func:`feature_layout` of the defaults), (4, 3) in m from the grasp point.
FEATURE_OFFSETS: tuple[tuple[float, float, float], ...] = tuple(tuple(map(float, p)) for p in feature_layout())


class ImuReading(NamedTuple):
    """One IMU sample at the base (an immutable record: a named tuple, cheap at 400 Hz).

    Attributes:
        t: time of the sample (s).
        gyro: angular velocity in the IMU (= body) frame (rad/s), (3,).
        accel: specific force in the body frame (m/s^2), (3,); about ``+9.81 z_B`` at rest.
        quat: orientation ``R_I_B`` as a unit quaternion (w, x, y, z), (4,), from an IMU that reports
            one (an AHRS); ``None`` from a 6-axis IMU, whose attitude the controller estimates.
    """

    t: float
    gyro: np.ndarray
    accel: np.ndarray
    quat: np.ndarray | None



class JointReading(NamedTuple):
    """Joint encoders (an immutable record: a named tuple, cheap at 500 Hz).

    Attributes:
        t: time (s).
        q_legs, dq_legs: leg joint angles (rad) and rates (rad/s), (12,).
        q_arm, dq_arm: arm joint angles (rad) and rates (rad/s), (dof,).
        gripper_opening: distance between the fingers (m).
    """

    t: float
    q_legs: np.ndarray
    dq_legs: np.ndarray
    q_arm: np.ndarray
    dq_arm: np.ndarray
    gripper_opening: float



@dataclass(frozen=True)
class CameraFrame:
    """One onboard RGB image.

    Attributes:
        t: time at which the image was exposed (s) — earlier than delivery when there is latency.
        image: RGB pixels (height, width, 3) uint8, row 0 at the top.
    """

    t: float
    image: np.ndarray


@dataclass(frozen=True)
class FeatureFrame:
    """The feature points a detector found in one image (a camera node's ``/camera/features``).

    Attributes:
        t: time at which the image was exposed (s).
        pixels: the points' pixel coordinates (u, v) (n, 2), in the detector's order; None: no
            detection in that image.
    """

    t: float
    pixels: np.ndarray | None


@dataclass(frozen=True)
class BaseState:
    """Estimated base state fed to the servo.

    Attributes:
        R_I_B: base orientation (3, 3).  omega_B: angular velocity in the body frame (3,) (rad/s).
        v_B: linear velocity of the body origin in the world frame (3,) (m/s).
        p_B: position of the body origin in the world frame (3,) (m), when the estimator has one.
    """

    R_I_B: np.ndarray
    omega_B: np.ndarray
    v_B: np.ndarray
    p_B: np.ndarray | None = None
