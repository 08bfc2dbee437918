"""Latency-aware servoing: each image is used at the time it was exposed, and what it says is carried
forward to now with the robot's own motion.

A camera delivers a frame ``age = t_now - t_exp`` s after its exposure (33-66 ms on the realistic
profile, one to two servo periods).  Read as if it were current, the frame's rays are turned into
the world with the camera's attitude *now* (off by the body's turn since the exposure, ``omega age``)
and the features are compared with where the camera *is* (off by its travel, ``v_c age``): at
0.8 rad/s and 1 m/s, 66 ms is 3 degrees and 7 cm, fed back at 30 Hz as if they were errors.

The servo keeps the camera's estimated pose at its ticks (:class:`CameraPoseHistory`, from the base
estimator, never the simulator); a frame is then read with the pose of its exposure and carried
forward (:func:`carry_forward`)::

    Q_i^I(t_exp) = R_I_C(t_exp) s_i d_i                  feature point i from the camera, world axes
    Q_i^I(t_now) = Q_i^I(t_exp) - (c(t_now) - c(t_exp)) + v_T age
    s_i(t_now)   = R_I_C(t_now)^T Q_i^I(t_now) / |.|     the ray the camera would see now

with ``s_i`` the unit rays (camera frame), ``d_i`` each point's distance (the feature layout's range,
``servo.target_geometry``), ``c`` the camera centre (world, m) and ``v_T`` a target velocity
(world, m/s).  The servo carries the features with the robot's own motion alone (``v_T = 0``): the
target's motion is the track's, which fuses the exposure's fix at the exposure instant
(``TargetKalmanObserver.correct(fix, age=...)``), and the law's feed-forward; carried with the
track's velocity estimate the features took on its noise.  Jitter needs nothing more (each frame carries its
own exposure time); a dropped frame is a missing measurement (the servo's dropout bridge).
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

import numpy as np


class CameraPose(NamedTuple):
    """The camera at one instant, as the base estimator saw it.

    Attributes:
        t: time (s).  position: camera centre, world (3,) (m).  R_I_C: attitude (3, 3).
    """

    t: float
    position: np.ndarray
    R_I_C: np.ndarray


class CameraPoseHistory:
    """The camera's estimated poses over the last ``horizon`` s (at least one pose is kept).

    Args:
        horizon: how far back (s) an exposure may be looked up; older poses are forgotten.
    """

    def __init__(self, horizon: float = 0.5) -> None:
        self.horizon = float(horizon)
        self._poses: deque[CameraPose] = deque()

    def add(self, t: float, position: np.ndarray, R_I_C: np.ndarray) -> None:
        """Record the pose at ``t`` (s); times must not decrease (a repeated time replaces the pose)."""
        if self._poses and self._poses[-1].t >= t:
            self._poses.pop()
        self._poses.append(CameraPose(float(t), np.array(position, float), np.array(R_I_C, float)))
        while len(self._poses) > 1 and self._poses[0].t < t - self.horizon:
            self._poses.popleft()

    def at(self, t: float) -> CameraPose | None:
        """The pose recorded nearest to ``t`` (s) (the camera exposes at the servo's ticks, where the
        poses are recorded), or None with no pose within one servo period of it (an exposure from
        before the history)."""
        if not self._poses:
            return None
        best = min(self._poses, key=lambda p: abs(p.t - t))
        spacing = (self._poses[-1].t - self._poses[0].t) / max(len(self._poses) - 1, 1)
        return best if abs(best.t - t) <= max(spacing, 1e-9) else None

    def clear(self) -> None:
        self._poses.clear()


def carry_forward(rays_exp: np.ndarray, distances: np.ndarray, then: CameraPose, now: CameraPose,
                  v_target: np.ndarray) -> np.ndarray:
    """The unit rays (m, 3) (camera frame at ``now``) of feature points seen along ``rays_exp`` (m, 3)
    (unit, camera frame at ``then``) at ``distances`` (m,) (m) from the camera, after the camera moved
    from ``then`` to ``now`` and the target at ``v_target`` (3,) (m/s, world) (module docstring)."""
    age = now.t - then.t
    Q = (np.asarray(rays_exp, float) * np.asarray(distances, float)[:, None]) @ then.R_I_C.T
    Q = Q - (now.position - then.position) + np.asarray(v_target, float) * age
    rays = Q @ now.R_I_C
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)
