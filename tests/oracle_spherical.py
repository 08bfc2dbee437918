"""Oracles of the spherical features' rates (the paper's eq:KinematicSphere and eq:ho_dot), in
NumPy: what the observer's and the servo's tests compare the compiled loop with.

* eq:KinematicSphere  ``s_i_dot = -[Omega_c]x s_i - pi_i / r_i (v_c - v_T)``, ``pi_i = I - s_i s_i^T``
* eq:ho_dot           ``h_dot = -[Omega_c]x h - L (v_c - v_T)``
"""

from __future__ import annotations

import numpy as np

from quadtrack.geometry import skew
from quadtrack.vision.spherical_features import centroid, interaction_matrix, spherical_projection


def sphere_point_rate(points: np.ndarray, omega_c: np.ndarray, v_c: np.ndarray, v_t: np.ndarray) -> np.ndarray:
    """``s_i_dot`` (m, 3) of points Q_i (m, 3) moving at ``v_t`` seen by a camera moving at
    ``(v_c, omega_c)``, all in the camera frame — eq:KinematicSphere."""
    s = spherical_projection(points)
    r = np.linalg.norm(points, axis=1)
    rot = -(s @ skew(omega_c).T)
    dv = np.asarray(v_c) - np.asarray(v_t)
    trans = -(dv[None, :] - (s @ dv)[:, None] * s) / r[:, None]
    return rot + trans


def centroid_rate(points: np.ndarray, omega_c: np.ndarray, v_c: np.ndarray, v_t: np.ndarray) -> np.ndarray:
    """``h_dot = -[Omega_c]x h - L (v_c - v_T)`` (3,) — eq:ho_dot."""
    h = centroid(spherical_projection(points))
    return -skew(omega_c) @ h - interaction_matrix(points) @ (np.asarray(v_c) - np.asarray(v_t))
