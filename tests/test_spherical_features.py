"""Finite-difference checks of eq:KinematicSphere and eq:ho_dot, and the properties of L."""

import numpy as np
import pytest

from oracle_spherical import centroid_rate, sphere_point_rate
from quadtrack.errors import FeatureError
from quadtrack.geometry import exp_so3
from quadtrack.robot.description import CameraDescription
from quadtrack.vision.camera import PinholeCamera
from quadtrack.vision.spherical_features import centroid, interaction_matrix, spherical_projection


def _moving_points(rng):
    """Target points in the world, a camera pose and velocities (all at t = 0)."""
    P = rng.normal(size=(4, 3)) * 0.1 + np.array([0.0, 0.0, 1.0])
    v_T = rng.normal(size=3) * 0.3
    v_c = rng.normal(size=3) * 0.3  # camera velocity in the camera frame
    omega = rng.normal(size=3) * 0.5  # camera angular velocity in the camera frame
    return P, v_T, v_c, omega


def _points_in_camera(P, v_T, v_c, omega, t):
    """Q(t) = R_C_I(t) (P + v_T t - p_c(t)); the camera starts at the world origin aligned with it.

    For small t with constant body-frame rates, R_I_C(t) = exp([omega] t) and
    p_c(t) ~ integral of R_I_C v_c; second order in t is enough for a central difference.
    """
    R_I_C = exp_so3(omega * t)
    p_c = v_c * t + 0.5 * np.cross(omega, v_c) * t**2
    return (P + v_T * t - p_c) @ R_I_C


def test_kinematic_sphere_matches_finite_difference(rng):
    for _ in range(5):
        P, v_T, v_c, omega = _moving_points(rng)
        h = 1e-6
        s_p = spherical_projection(_points_in_camera(P, v_T, v_c, omega, h))
        s_m = spherical_projection(_points_in_camera(P, v_T, v_c, omega, -h))
        numeric = (s_p - s_m) / (2 * h)
        # v_T expressed in the camera frame at t = 0 is v_T itself (frames aligned)
        analytic = sphere_point_rate(P, omega, v_c, v_T)
        np.testing.assert_allclose(analytic, numeric, atol=1e-7)


def test_centroid_rate_matches_finite_difference(rng):
    for _ in range(5):
        P, v_T, v_c, omega = _moving_points(rng)
        h = 1e-6
        hp = centroid(spherical_projection(_points_in_camera(P, v_T, v_c, omega, h)))
        hm = centroid(spherical_projection(_points_in_camera(P, v_T, v_c, omega, -h)))
        np.testing.assert_allclose(centroid_rate(P, omega, v_c, v_T), (hp - hm) / (2 * h), atol=1e-7)


def test_interaction_matrix_positive_definite_for_two_or_more_points(rng):
    for m in (2, 3, 4, 8):
        for _ in range(10):
            P = rng.normal(size=(m, 3)) * 0.2 + [0, 0, 1.0]
            L = interaction_matrix(P)
            np.testing.assert_allclose(L, L.T, atol=1e-14)
            assert np.linalg.eigvalsh(L).min() > 0


def test_interaction_matrix_of_one_point_is_singular_along_its_ray():
    P = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 4.0]])  # two points on the same ray
    L = interaction_matrix(P)
    assert abs(L[2, 2]) < 1e-15  # no information along the common ray: needs distinct directions


def test_too_few_or_bad_points_are_typed_errors():
    with pytest.raises(FeatureError, match="at least 2"):
        interaction_matrix(np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(FeatureError, match="NaN"):
        spherical_projection(np.array([[0.0, np.nan, 1.0], [0, 0, 1.0]]))
    with pytest.raises(FeatureError, match="at least 2"):
        centroid(np.zeros((1, 3)))


def test_pixels_to_sphere_round_trip(rng):
    cam = PinholeCamera(CameraDescription())
    Q = rng.uniform([-0.3, -0.2, 0.5], [0.3, 0.2, 2.0], size=(10, 3))
    pixels = cam.project(Q)
    np.testing.assert_allclose(cam.pixels_to_sphere(pixels), spherical_projection(Q), atol=1e-12)
    assert np.all(cam.in_image(cam.project(np.array([[0.0, 0.0, 1.0]]))))


def test_camera_rejects_points_behind_and_nan():
    cam = PinholeCamera(CameraDescription())
    with pytest.raises(FeatureError, match="behind"):
        cam.project(np.array([[0.0, 0.0, -1.0]]))
    with pytest.raises(FeatureError, match="NaN"):
        cam.pixels_to_sphere(np.array([[np.nan, 1.0]]))
    with pytest.raises(FeatureError, match="shape"):
        cam.pixels_to_sphere(np.zeros((3, 3)))


def test_field_of_view_is_d435i_like():
    desc = CameraDescription()
    assert 68 < np.degrees(desc.horizontal_fov) < 70
    assert 54 < np.degrees(desc.vertical_fov) < 56
