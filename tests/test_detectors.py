"""Detections in rendered images match the true projection of the target's features."""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.errors import ConfigError  # noqa: E402
from quadtrack.experiments.run.scenarios import get_scenario  # noqa: E402
from quadtrack.vision.camera import PinholeCamera  # noqa: E402
from quadtrack.vision.detectors import BoundingBoxFeatures, Box, BoxDetector, make_detector, marker_centre  # noqa: E402


def _world(kind):
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.world_config import WorldConfig

    return MujocoWorld(get_scenario("static").motion, world=WorldConfig(target_kind=kind))


def _project(world, points):
    p_c, R_I_C = world.ground_truth.camera_pose()
    return PinholeCamera(world.desc.camera).project((points - p_c) @ R_I_C)


def test_marker_centres_match_the_projection_of_the_feature_points():
    with _world("markers") as world:
        pixels = make_detector("markers").detect(world.render_onboard())
        assert pixels is not None and pixels.shape == (4, 2)
        truth = _project(world, world.ground_truth.feature_points())
        assert np.abs(pixels - truth).max() < 1.5


def test_board_homography_recovers_a_hidden_marker():
    from quadtrack.sim.target_scene import feature_offsets

    with _world("markers") as world:
        image = world.render_onboard()
        truth = _project(world, world.ground_truth.feature_points())
        F = feature_offsets(world.world)
        det = make_detector("markers", centres=np.column_stack([-F[:, 1], F[:, 2]]),
                            marker_side=world.world.marker_side)
        u, v = truth[1].astype(int)
        image[v - 25:v + 25, u - 25:u + 25] = 0  # the gripper hides marker 1
        assert make_detector("markers").detect(image) is None  # centres alone: target lost
        pixels = det.detect(image)
        assert pixels is not None and np.abs(pixels - truth).max() < 1.5


def test_one_large_marker_is_enough_close_up():
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import Segment, SegmentMotion
    from quadtrack.sim.target_scene import feature_offsets

    close = SegmentMotion((0.72, 0.0, 0.57), [Segment(1e4, velocity=(0.0, 0.0, 0.0))])
    with MujocoWorld(close) as world:
        image = world.render_onboard()
        truth = _project(world, world.ground_truth.feature_points())
        F = feature_offsets(world.world)
        det = make_detector("markers", centres=np.column_stack([-F[:, 1], F[:, 2]]),
                            marker_side=world.world.marker_side)
        for k in (0, 1, 3):  # only marker 2 remains, as when the board overfills the view
            u, v = truth[k].astype(int)
            image[max(v - 45, 0):v + 45, max(u - 45, 0):u + 45] = 255
        assert sorted(det.marker_corners(image)) == [2]
        pixels = det.detect(image)
        assert pixels is not None and np.abs(pixels - truth).max() < 3.0


def test_bounding_box_corners_enclose_the_object_face():
    from quadtrack.sim.target_scene import board_side

    with _world("object") as world:
        pixels = make_detector("bbox").detect(world.render_onboard())
        assert pixels is not None
        B, drop = board_side(world.world), world.world.feature_drop
        face = np.array([[0, B / 2, -drop + B / 2], [0, -B / 2, -drop + B / 2],
                         [0, -B / 2, -drop - B / 2], [0, B / 2, -drop - B / 2]])
        truth = _project(world, world.ground_truth.target_position() + face)
        # the detected box is the axis-aligned box of the face's (trapezoidal) projection
        assert abs(pixels[0, 0] - truth[:, 0].min()) < 1.5 and abs(pixels[1, 0] - truth[:, 0].max()) < 1.5
        assert abs(pixels[2, 1] - truth[:, 1].max()) < 1.5  # bottom edge (the top may hide behind the gripper)


def test_no_markers_in_an_empty_image_means_no_detection():
    assert make_detector("markers").detect(np.full((480, 640, 3), 128, np.uint8)) is None
    assert make_detector("bbox").detect(np.full((480, 640, 3), 128, np.uint8)) is None


def test_marker_centre_is_perspective_exact():
    # a square seen in perspective: the mean of its corners is not the image of its centre
    K = np.array([[460.0, 0, 320], [0, 460, 240], [0, 0, 1]])
    corners3d = np.array([[-0.1, -0.1, 1.0], [0.1, -0.1, 1.4], [0.1, 0.1, 1.4], [-0.1, 0.1, 1.0]])
    uv = corners3d @ K.T
    uv = uv[:, :2] / uv[:, 2:]
    c = K @ corners3d.mean(axis=0)
    np.testing.assert_allclose(marker_centre(uv), c[:2] / c[2], atol=1e-9)
    assert np.abs(uv.mean(axis=0) - c[:2] / c[2]).max() > 1.0


def test_bbox_features_take_the_best_box_of_the_label():
    class Fixed(BoxDetector):
        def boxes(self, image):
            return [Box(0, 0, 10, 10, 0.9, "cup"), Box(5, 5, 50, 60, 0.8, "teddy bear"), Box(1, 1, 2, 2, 0.1)]

    img = np.zeros((8, 8, 3), np.uint8)
    np.testing.assert_allclose(BoundingBoxFeatures(Fixed(), label="teddy bear").detect(img),
                               [[5, 5], [50, 5], [50, 60], [5, 60]])
    assert BoundingBoxFeatures(Fixed(), label="dog").detect(img) is None


def test_bad_detector_input():
    with pytest.raises(ConfigError, match="allowed"):
        make_detector("sift")
    with pytest.raises(ConfigError, match="uint8"):
        make_detector("markers").detect(np.zeros((4, 4)))
    from quadtrack.vision.detectors import YoloBoxDetector

    with pytest.raises(ConfigError, match="not found"):
        YoloBoxDetector("/nonexistent/yolo.pt")
