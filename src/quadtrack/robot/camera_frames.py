"""The one conversion between our camera frame (OpenCV) and MuJoCo's camera frame.

Our camera frame C: z along the optical axis, x right, y down (ARCHITECTURE.md).  A MuJoCo camera
looks along its local -z with y up and x right (frame M).  Both share x, so
``R_C_M = diag(1, -1, -1)`` — its own inverse.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.robot.description import CameraDescription

#: ``R_C_M``: maps MuJoCo-camera coordinates to OpenCV-camera coordinates (and back: it is an involution).
R_OPENCV_MUJOCO = np.diag([1.0, -1.0, -1.0])


def mujoco_from_opencv(R_X_C: np.ndarray) -> np.ndarray:
    """Orientation ``R_X_M`` (3, 3) of the MuJoCo camera frame given the OpenCV one ``R_X_C`` (3, 3)."""
    return np.asarray(R_X_C) @ R_OPENCV_MUJOCO


def opencv_from_mujoco(R_X_M: np.ndarray) -> np.ndarray:
    """Orientation ``R_X_C`` (3, 3) of the OpenCV camera frame given the MuJoCo one ``R_X_M`` (3, 3)."""
    return np.asarray(R_X_M) @ R_OPENCV_MUJOCO


def mujoco_fovy_deg(camera: CameraDescription) -> float:
    """MuJoCo's vertical field of view ``fovy`` (degrees) that gives focal length ``fy`` at ``height`` px.

    MuJoCo renders square pixels with the principal point at the image centre, so ``fx`` must equal
    ``fy`` and ``(cx, cy)`` the centre for the rendered image to match the pinhole model exactly.
    """
    return math.degrees(2.0 * math.atan(camera.height / (2.0 * camera.fy)))
