"""Spherical image features: projection, centroid ``h`` and interaction matrix ``L``.

Equations (paper labels):

* eq:SphericalProjection  ``s_i = q_i / |q_i| = Q_i / |Q_i|``
* eq:ho                   ``h = (1/m) sum s_i``,  ``L = (1/m) sum pi_i / |Q_i|``, ``pi_i = I - s_i s_i^T``

(eq:KinematicSphere and eq:ho_dot, the rates these obey, are the tests' oracles:
``tests/oracle_spherical.py``.)

``L`` needs the depths ``|Q_i|``; the controller computes it only for the virtual points of the arm
(whose depths follow from kinematics).  The target's ``h_o`` needs image rays only.
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.errors import FeatureError
from quadtrack.jit import jit

#: The fewest points for which L is positive definite (paper, after eq:ho_ho_dot).
MIN_POINTS = 2


def spherical_projection(points: np.ndarray) -> np.ndarray:
    """Unit vectors ``s_i`` (m, 3) of points or normalized-plane rays (m, 3) — eq:SphericalProjection."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise FeatureError(f"points must have shape (m, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise FeatureError("feature points contain NaN or inf")
    norms = np.linalg.norm(points, axis=1, keepdims=True)
    if np.any(norms < 1e-12):
        raise FeatureError("a feature point coincides with the camera centre")
    return points / norms


def centroid(s: np.ndarray) -> np.ndarray:
    """Spherical centroid ``h = (1/m) sum s_i`` (3,) of unit vectors (m, 3) — eq:ho / eq:ht."""
    s = np.asarray(s, dtype=float)
    if s.ndim != 2 or s.shape[1] != 3 or len(s) < MIN_POINTS:
        raise FeatureError(f"need at least {MIN_POINTS} feature points of shape (m, 3), got {s.shape}")
    return s.mean(axis=0)


def interaction_matrix(points: np.ndarray) -> np.ndarray:
    """``L = (1/m) sum (I - s_i s_i^T) / |Q_i|`` (3, 3) in 1/m from 3-D points Q_i (m, 3) — eq:ho."""
    points = np.asarray(points, dtype=float)
    s = spherical_projection(points)  # refuses a bad shape, NaN and a point at the centre
    if len(s) < MIN_POINTS:
        raise FeatureError(f"need at least {MIN_POINTS} feature points, got {len(s)}")
    return point_features(np.ascontiguousarray(points))[1]


@jit
def point_features(Q):
    """``(h, L, r, S, ok)`` of 3-D points ``Q`` (m, 3) in the camera frame, m — eq:SphericalProjection
    and eq:ho, compiled (the servo's virtual camera evaluates it every 30 Hz tick): the centroid ``h``
    (3,), the interaction matrix ``L = (1/m) sum (I - s_i s_i^T) / r_i`` (3, 3) in 1/m, the depths
    ``r_i = |Q_i|`` (m,) and the rays ``S`` (m, 3).  ``ok`` is False when a point lies within 1 um
    of the centre (its depth is then clamped to 1 um); the checked entry is :func:`interaction_matrix`."""
    m = Q.shape[0]
    r = np.empty(m)
    S = np.empty((m, 3))
    h = np.zeros(3)
    ok = True
    for i in range(m):
        r[i] = math.sqrt(Q[i, 0] ** 2 + Q[i, 1] ** 2 + Q[i, 2] ** 2)
        if r[i] < 1e-6:
            ok = False
            r[i] = 1e-6
        for k in range(3):
            S[i, k] = Q[i, k] / r[i]
            h[k] += S[i, k] / m
    L = np.zeros((3, 3))
    for i in range(m):
        for a in range(3):
            for b in range(3):
                L[a, b] += ((1.0 if a == b else 0.0) - S[i, a] * S[i, b]) / (r[i] * m)
    return h, L, r, S, ok
