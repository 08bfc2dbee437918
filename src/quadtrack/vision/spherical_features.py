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

import numpy as np

from quadtrack.errors import FeatureError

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


def projector(s: np.ndarray) -> np.ndarray:
    """Tangent-plane projector ``pi_s = I - s s^T`` (3, 3) of a unit vector s (3,)."""
    return np.eye(3) - np.outer(s, s)


def centroid(s: np.ndarray) -> np.ndarray:
    """Spherical centroid ``h = (1/m) sum s_i`` (3,) of unit vectors (m, 3) — eq:ho / eq:ht."""
    s = np.asarray(s, dtype=float)
    if s.ndim != 2 or s.shape[1] != 3 or len(s) < MIN_POINTS:
        raise FeatureError(f"need at least {MIN_POINTS} feature points of shape (m, 3), got {s.shape}")
    return s.mean(axis=0)


def interaction_matrix(points: np.ndarray) -> np.ndarray:
    """``L = (1/m) sum (I - s_i s_i^T) / |Q_i|`` (3, 3) in 1/m from 3-D points Q_i (m, 3) — eq:ho."""
    points = np.asarray(points, dtype=float)
    s = spherical_projection(points)
    if len(s) < MIN_POINTS:
        raise FeatureError(f"need at least {MIN_POINTS} feature points, got {len(s)}")
    r = np.linalg.norm(points, axis=1)
    outer = np.einsum("mi,mj->mij", s, s)
    return ((np.eye(3)[None] - outer) / r[:, None, None]).mean(axis=0)
