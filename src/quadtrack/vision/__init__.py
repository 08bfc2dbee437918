"""Camera model, spherical image features and feature detectors."""

from quadtrack.vision.camera import PinholeCamera
from quadtrack.vision.detectors import (
    ArucoFeatureDetector,
    BoundingBoxFeatures,
    Box,
    BoxDetector,
    ColorBoxDetector,
    FeatureDetector,
    YoloBoxDetector,
    make_detector,
)
from quadtrack.vision.spherical_features import (
    centroid,
    centroid_rate,
    interaction_matrix,
    projector,
    sphere_point_rate,
    spherical_projection,
)

__all__ = [
    "ArucoFeatureDetector", "BoundingBoxFeatures", "Box", "BoxDetector", "ColorBoxDetector", "FeatureDetector",
    "PinholeCamera", "YoloBoxDetector", "centroid", "centroid_rate", "interaction_matrix", "make_detector",
    "projector", "sphere_point_rate", "spherical_projection",
]
