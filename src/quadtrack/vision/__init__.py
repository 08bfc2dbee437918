"""Camera model, spherical image features and feature detectors: the names the loop uses."""

from quadtrack.vision.camera import PinholeCamera
from quadtrack.vision.detectors import FeatureDetector, make_detector
from quadtrack.vision.spherical_features import centroid, spherical_projection

__all__ = ["FeatureDetector", "PinholeCamera", "centroid", "make_detector", "spherical_projection"]
