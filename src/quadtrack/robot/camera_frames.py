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


#: Pixel pitch (m) of the notional sensor; only the ratio to the focal length matters.
PIXEL_PITCH = 1e-5


def mujoco_fovy_deg(camera: CameraDescription) -> float:
    """MuJoCo's vertical field of view ``fovy`` (degrees) that gives focal length ``fy`` at ``height`` px."""
    return math.degrees(2.0 * math.atan(camera.height / (2.0 * camera.fy)))


def mujoco_principal_offset(camera: CameraDescription) -> tuple[float, float]:
    """MuJoCo's ``principalpixel`` (px), (2,), that puts the principal point at OpenCV's ``(cx, cy)``.

    OpenCV puts integer pixel coordinates at pixel centres, so the centre of a W x H image is at
    ``(W/2 - 1/2, H/2 - 1/2)``; a camera with MuJoCo's offset ``p`` renders its principal point
    at ``(W/2 - 1/2 - p_x, H/2 - 1/2 - p_y)`` (measured: ``tests/test_mujoco_model.py``).  With only
    ``fovy`` the nominal ``cx = 320, cy = 240`` would be off by half a pixel.
    """
    return (0.5 * camera.width - 0.5 - camera.cx, 0.5 * camera.height - 0.5 - camera.cy)


def mujoco_camera_attributes(camera: CameraDescription) -> str:
    """MJCF ``<camera>`` attributes for the pinhole intrinsics ``fx, fy, cx, cy`` at ``width x height``.

    MuJoCo derives the projection from ``sensorsize`` and ``focalpixel`` when they are given
    (``fovy`` is then ignored), which also allows ``fx != fy``.
    """
    px, py = mujoco_principal_offset(camera)
    return (f'resolution="{camera.width} {camera.height}" '
            f'sensorsize="{camera.width * PIXEL_PITCH:.9g} {camera.height * PIXEL_PITCH:.9g}" '
            f'focalpixel="{camera.fx:.9g} {camera.fy:.9g}" principalpixel="{px:.9g} {py:.9g}"')
