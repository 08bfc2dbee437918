"""What both recording formats read from a tick: the model's bodies and geometry, the camera, the
image points of the centroids, path decimation.  Frames: world (z up), MuJoCo quaternions
(w, x, y, z), the camera in OpenCV axes (x right, y down, z along the optical axis)."""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import matrix_to_quat
from quadtrack.vision.camera import PinholeCamera

#: points kept per second of a drawn path (the log has 30): a path is re-sent every tick, so its
#: size grows with the square of the run's length
PATH_RATE_HZ = 10.0


def body_names(model) -> list[str]:
    """Names of the model's bodies 1.. (body 0 is the world); an unnamed body is ``body_<id>``."""
    return [model.body(b).name or f"body_{b}" for b in range(model.nbody)]


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion(s) as (x, y, z, w), the order rerun and ROS use."""
    q = np.asarray(quat_wxyz, float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def matrix_to_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) as an (x, y, z, w) unit quaternion."""
    return xyzw(matrix_to_quat(np.asarray(R, float)))


def centroid_pixel(camera: PinholeCamera, h: np.ndarray) -> np.ndarray | None:
    """Pixel (2,) where the direction of centroid ``h`` (camera frame) meets the image, or None
    (NaN while the target is lost, or a direction behind the camera)."""
    h = np.asarray(h, float)
    if not np.all(np.isfinite(h)) or h[2] <= 1e-9:
        return None
    return camera.project(h[None, :])[0]


def detected_pixels(log: dict, k: int) -> np.ndarray | None:
    """The detected feature pixels (m, 2) of row ``k``, or None without a detection."""
    px = log["pixels"][k].reshape(-1, 2)
    return None if not np.all(np.isfinite(px)) else px


class PathTrace:
    """A channel's path (n, 3) up to row ``k``: every ``30 / PATH_RATE_HZ``-th row and row ``k``
    itself, built one row at a time (rows ``0, 1, 2, ...`` in order), so that it needs only the
    current row and the one before (a run's log streams older rows to disk)."""

    def __init__(self, name: str):
        self.name = name
        self._kept: list[np.ndarray] = []
        self._step = 1

    def update(self, log, k: int) -> np.ndarray:
        """The path at row ``k`` of ``log`` (the previous call was for row ``k - 1``)."""
        point = np.array(log[self.name][k], float)
        if k == 0:
            self._kept = []
        elif k == 1:
            self._step = max(1, int(round(1.0 / (PATH_RATE_HZ * (log["t"][1] - log["t"][0])))))
        if k % self._step == 0:
            self._kept.append(point)
            return np.array(self._kept)
        return np.array([*self._kept, point])


def velocity(log: dict, name: str, k: int) -> np.ndarray:
    """Backward difference of channel ``name`` (3,) at row ``k`` (units per s); zero at row 0."""
    if k == 0:
        return np.zeros(3)
    return (log[name][k] - log[name][k - 1]) / (log["t"][k] - log["t"][k - 1])
