"""The shared plain types: the feature layout written once, and the readings' fields."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadtrack.state import FEATURE_DROP, FEATURE_OFFSETS, FEATURE_SIDE, feature_layout


def test_the_layout_is_a_square_of_the_given_side_centred_below_the_grasp_point():
    F = feature_layout(0.3, 0.2)
    assert F.shape == (4, 3)
    np.testing.assert_allclose(F[:, 0], 0.0)
    np.testing.assert_allclose(F.mean(axis=0), [0.0, 0.0, -0.2], atol=1e-15)
    sides = np.linalg.norm(np.roll(F, -1, axis=0) - F, axis=1)
    np.testing.assert_allclose(sides, 0.3, rtol=1e-14)
    # seen from -x (image right is -y, up is +z): top-left, top-right, bottom-right, bottom-left
    assert F[0, 1] > 0 > F[1, 1] and F[0, 2] == F[1, 2] > F[2, 2] == F[3, 2]


def test_the_virtual_points_and_the_simulated_board_come_from_the_one_layout():
    from quadtrack.servo.virtual_camera import VirtualPointsConfig
    from quadtrack.sim.target_scene import feature_offsets
    from quadtrack.sim.world_config import WorldConfig

    world = WorldConfig()
    assert (world.feature_side, world.feature_drop) == (FEATURE_SIDE, FEATURE_DROP)
    np.testing.assert_array_equal(feature_offsets(world), np.asarray(FEATURE_OFFSETS))
    np.testing.assert_array_equal(np.asarray(VirtualPointsConfig().offsets), np.asarray(FEATURE_OFFSETS))
    # a board of another side moves its markers with it
    wide = dataclasses.replace(world, feature_side=0.3, marker_side=0.05)
    np.testing.assert_array_equal(feature_offsets(wide), feature_layout(0.3, FEATURE_DROP))


@pytest.mark.parametrize("name", ["ImuReading", "JointReading", "CameraFrame", "BaseState"])
def test_the_readings_are_plain_records_without_behaviour(name):
    import quadtrack.state as S

    cls = getattr(S, name)
    methods = {k for k, v in vars(cls).items() if callable(v) and not k.startswith("_")}
    assert methods <= {"count", "index"}, methods  # a NamedTuple's own, nothing added
