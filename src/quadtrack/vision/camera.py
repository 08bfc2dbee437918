"""Pinhole camera model: pixel <-> normalized image plane <-> unit sphere (eq:SphericalProjection).

Frames: the camera frame ``C`` has z along the optical axis, x right, y down (OpenCV), so a pixel
``(u, v)`` maps to the normalized-plane point ``q = ((u - cx)/fx, (v - cy)/fy, 1)``.
"""

from __future__ import annotations

import numpy as np

from quadtrack.errors import FeatureError
from quadtrack.robot.description import CameraDescription


class PinholeCamera:
    """Intrinsics ``K`` of a distortion-free pinhole camera.

    Attributes:
        K: intrinsic matrix (3, 3) in px.
        width, height: image size (px).
    """

    def __init__(self, desc: CameraDescription):
        self.desc = desc
        self.width, self.height = desc.width, desc.height
        self.K = np.array([[desc.fx, 0.0, desc.cx], [0.0, desc.fy, desc.cy], [0.0, 0.0, 1.0]])

    def pixels_to_normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Normalized-plane points ``q_oi = K^-1 [u, v, 1]`` (m, 3) of pixels (m, 2)."""
        pixels = np.asarray(pixels, dtype=float)
        if pixels.ndim != 2 or pixels.shape[1] != 2:
            raise FeatureError(f"pixels must have shape (m, 2), got {pixels.shape}")
        if not np.all(np.isfinite(pixels)):
            raise FeatureError("pixel coordinates contain NaN or inf")
        q = np.ones((len(pixels), 3))
        q[:, 0] = (pixels[:, 0] - self.desc.cx) / self.desc.fx
        q[:, 1] = (pixels[:, 1] - self.desc.cy) / self.desc.fy
        return q

    def pixels_to_sphere(self, pixels: np.ndarray) -> np.ndarray:
        """Unit-sphere points ``s_oi = q_oi / |q_oi|`` (m, 3) of pixels (m, 2) — eq:SphericalProjection."""
        q = self.pixels_to_normalized(pixels)
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    def project(self, points_c: np.ndarray) -> np.ndarray:
        """Pixels (m, 2) of 3-D points (m, 3) in the camera frame; points must lie in front (z > 0)."""
        points_c = np.asarray(points_c, dtype=float)
        if not np.all(np.isfinite(points_c)):
            raise FeatureError("3-D points contain NaN or inf")
        if np.any(points_c[:, 2] <= 1e-9):
            raise FeatureError("cannot project points behind the camera (z <= 0 in the camera frame)")
        uvw = points_c @ self.K.T
        return uvw[:, :2] / uvw[:, 2:3]

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask (m,) of pixels inside the image, at least ``margin`` px from its border."""
        u, v = pixels[:, 0], pixels[:, 1]
        return (u >= margin) & (u <= self.width - 1 - margin) & (v >= margin) & (v <= self.height - 1 - margin)
