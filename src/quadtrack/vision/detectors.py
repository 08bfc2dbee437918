"""Feature detectors: camera image -> the target's feature points q_oi in pixels.

Two paths, as the paper:

* **markers** (the paper's simulation): ArUco markers with ids 0..m-1 on the target; feature point
  k is the centre of marker k (where its refined corners' diagonals cross), so the points come in
  the order of the feature layout (``quadtrack.state.feature_layout``).
* **bbox** (the paper's YOLO path): any detector that returns bounding boxes plugs in through
  :class:`BoxDetector`; the four corners of the best box (top-left, top-right, bottom-right,
  bottom-left) are the feature points.  :class:`ColorBoxDetector` works in the simulated scene
  with no weights; :class:`YoloBoxDetector` adapts a YOLO model file that the user supplies
  (the ``yolo`` extra; nothing is downloaded at run time).

A detector returns ``None`` when it cannot give every feature point; the servo then reports a lost
target (never a partial, biased centroid).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError


class FeatureDetector(ABC):
    """Image (h, w, 3) uint8 RGB -> feature pixels (m, 2) in layout order, or None."""

    n_points: int

    @abstractmethod
    def detect(self, image: np.ndarray) -> np.ndarray | None: ...


def is_rgb_image(image) -> bool:
    """Whether ``image`` is what the detectors take: an (h, w, 3) uint8 RGB array (a corrupt camera
    frame — another type, NaN pixels — is not)."""
    return isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


def _check_image(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if not is_rgb_image(image):
        raise ConfigError(f"images must be (h, w, 3) uint8 RGB, got {image.shape} {image.dtype}")
    return image


class ArucoFeatureDetector(FeatureDetector):
    """Feature points from ArUco markers ``ids`` (sub-pixel corner refinement), in id order.

    Without a board layout, feature point k is the centre of marker k and every marker must be
    seen.  With the layout (``centres``, ``marker_side``), the corners of all the markers that are
    seen fix the board plane's homography, which gives the image of every feature point — so a
    marker hidden by the gripper, or cut by the image border, no longer loses the target.  That
    uses the board's known planar layout only, never its depth.

    Args:
        ids: marker ids, one per feature point, in layout order.
        dictionary: an OpenCV predefined dictionary name.
        centres: the feature points' coordinates in the board plane (m, 2) in m (any 2-D frame of
            the plane whose first axis points to the image's right and second up, e.g. (y, z) of the
            target frame seen from -x).
        marker_side: the side of each marker's black square (m).
        min_markers: how many markers must be seen to use the homography.
        single_marker_px: a single marker whose sides are at least this long (px) is enough on its
            own (close up, its four refined corners fix the plane well; far away they do not).
    """

    def __init__(self, ids: tuple[int, ...] = (0, 1, 2, 3), dictionary: str = "DICT_4X4_50",
                 centres: np.ndarray | None = None, marker_side: float | None = None, min_markers: int = 2,
                 single_marker_px: float = 60.0):
        import cv2

        if not hasattr(cv2.aruco, dictionary):
            raise ConfigError(f"unknown ArUco dictionary {dictionary!r}; e.g. 'DICT_4X4_50'")
        self.ids = tuple(int(i) for i in ids)
        self.n_points = len(self.ids)
        if (centres is None) != (marker_side is None):
            raise ConfigError("give both the board layout 'centres' and 'marker_side', or neither")
        self.centres = None if centres is None else np.asarray(centres, dtype=float).reshape(self.n_points, 2)
        self.marker_side = marker_side
        self.min_markers = min_markers
        self.single_marker_px = single_marker_px
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._cv2 = cv2
        self._detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)),
                                                 params)

    def marker_detections(self, image: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """Every detected marker, an id possibly more than once: (id, corners (4, 2) px, OpenCV order)."""
        gray = self._cv2.cvtColor(_check_image(image), self._cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is None:
            return []
        return [(int(i), c.reshape(4, 2).astype(float)) for i, c in zip(np.ravel(ids), corners, strict=True)]

    def marker_corners(self, image: np.ndarray) -> dict[int, np.ndarray]:
        """Detected markers: id -> corners (4, 2) px in OpenCV order (of an id seen twice, the last)."""
        return dict(self.marker_detections(image))

    def _board_corners(self, k: int) -> np.ndarray:
        """Marker k's corners in the board plane, in OpenCV order (top-left, top-right, ...)."""
        h = 0.5 * self.marker_side
        return self.centres[k] + np.array([[-h, h], [h, h], [h, -h], [-h, -h]])

    def detect(self, image: np.ndarray) -> np.ndarray | None:
        detections = [(i, c) for i, c in self.marker_detections(image) if i in self.ids]
        found = dict(detections)
        if len(found) < len(detections):
            # an id of the target seen twice: an outlier (another board, a reflection, a print).  With
            # the layout, keep the markers that agree on one board-plane homography (RANSAC)
            found = self._consistent(detections)
            if found is None:
                return None
        seen = [k for k, i in enumerate(self.ids) if i in found]
        if len(seen) == self.n_points and self.centres is None:
            return np.array([marker_centre(found[i]) for i in self.ids])
        if self.centres is None or not seen:
            return None
        if len(seen) < self.min_markers:
            c = found[self.ids[seen[0]]]
            if len(seen) > 1 or np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).min() < self.single_marker_px:
                return None
        board = np.vstack([self._board_corners(k) for k in seen])
        pixels = np.vstack([found[self.ids[k]] for k in seen])
        H, _ = self._cv2.findHomography(board, pixels, 0)
        if H is None:
            return None
        uvw = np.column_stack([self.centres, np.ones(self.n_points)]) @ H.T
        return uvw[:, :2] / uvw[:, 2:3]

    def _consistent(self, detections: list[tuple[int, np.ndarray]], tol_px: float = 3.0) -> dict | None:
        """Of ``detections`` with repeated ids, the markers whose four corners are all inliers of the
        board homography RANSAC finds; ``None`` when that leaves an id twice or there is no layout."""
        if self.centres is None:
            return None
        k_of = {i: k for k, i in enumerate(self.ids)}
        board = np.vstack([self._board_corners(k_of[i]) for i, _ in detections])
        pixels = np.vstack([c for _, c in detections])
        H, mask = self._cv2.findHomography(board, pixels, self._cv2.RANSAC, tol_px)
        if H is None:
            return None
        inlier = np.asarray(mask, bool).reshape(-1, 4).all(axis=1)
        kept = [d for d, ok in zip(detections, inlier, strict=True) if ok]
        found = dict(kept)
        return found if len(found) == len(kept) and found else None


def marker_centre(corners: np.ndarray) -> np.ndarray:
    """Image of a square's centre (2,) px: the intersection of its diagonals, which perspective
    preserves (the mean of the four corners does not)."""
    p0, p1, p2, p3 = np.asarray(corners, dtype=float)
    d1, d2 = p2 - p0, p3 - p1
    A = np.column_stack([d1, -d2])
    if abs(np.linalg.det(A)) < 1e-9:
        return corners.mean(axis=0)
    s, _ = np.linalg.solve(A, p1 - p0)
    return p0 + s * d1


@dataclass(frozen=True)
class Box:
    """An axis-aligned detection box in pixels: ``(x0, y0)`` top-left, ``(x1, y1)`` bottom-right."""

    x0: float
    y0: float
    x1: float
    y1: float
    score: float = 1.0
    label: str = "object"

    def corners(self) -> np.ndarray:
        """Top-left, top-right, bottom-right, bottom-left corners (4, 2) px."""
        return np.array([[self.x0, self.y0], [self.x1, self.y0], [self.x1, self.y1], [self.x0, self.y1]])


class BoxDetector(ABC):
    """Anything that finds boxes in an RGB image."""

    @abstractmethod
    def boxes(self, image: np.ndarray) -> list[Box]: ...


class BoundingBoxFeatures(FeatureDetector):
    """Feature points = corners of the highest-scoring box (optionally of one label)."""

    n_points = 4

    def __init__(self, detector: BoxDetector, label: str | None = None, min_score: float = 0.25):
        self.detector = detector
        self.label = label
        self.min_score = min_score

    def detect(self, image: np.ndarray) -> np.ndarray | None:
        boxes = [b for b in self.detector.boxes(_check_image(image))
                 if b.score >= self.min_score and (self.label is None or b.label == self.label)]
        if not boxes:
            return None
        return max(boxes, key=lambda b: b.score).corners()


class ColorBoxDetector(BoxDetector):
    """The box around the largest blob of one hue — a built-in detector that needs no weights.

    Defaults pick the red front face of the simulated household box.  Hue in OpenCV units (0..180).

    Args:
        hue_ranges: one or more ``(low, high)`` hue intervals.
        min_saturation, min_value: HSV thresholds (0..255).
        min_area: smallest blob (px^2).
        close_px: size of the morphological closing that merges the face's printed patterns.
    """

    def __init__(self, hue_ranges: tuple[tuple[int, int], ...] = ((0, 8), (172, 180)), min_saturation: int = 120,
                 min_value: int = 60, min_area: float = 200.0, close_px: int = 15):
        import cv2

        self._cv2 = cv2
        self.hue_ranges = hue_ranges
        self.min_saturation, self.min_value = min_saturation, min_value
        self.min_area = min_area
        self._kernel = np.ones((close_px, close_px), np.uint8)

    def mask(self, image: np.ndarray) -> np.ndarray:
        cv2 = self._cv2
        hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        mask = np.zeros(hsv.shape[:2], np.uint8)
        for lo, hi in self.hue_ranges:
            mask |= cv2.inRange(hsv, (lo, self.min_saturation, self.min_value), (hi, 255, 255))
        return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._kernel)

    def boxes(self, image: np.ndarray) -> list[Box]:
        cv2 = self._cv2
        contours, _ = cv2.findContours(self.mask(_check_image(image)), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        out = []
        for c in contours:
            area = cv2.contourArea(c)
            if area < self.min_area:
                continue
            x, y, w, h = cv2.boundingRect(c)
            # cv2.boundingRect is inclusive of its last pixel row/column; corners at pixel edges
            out.append(Box(x - 0.5, y - 0.5, x + w - 0.5, y + h - 0.5, score=float(area), label="object"))
        return out


class YoloBoxDetector(BoxDetector):
    """Adapter for an Ultralytics YOLO model file the user supplies (``pip install 'quadtrack[yolo]'``).

    Args:
        weights: path to a local ``.pt``/``.onnx`` file; it is never downloaded.
        label: class name to keep (e.g. ``"teddy bear"``), or None for all.
    """

    def __init__(self, weights: str | Path, label: str | None = None, confidence: float = 0.25):
        path = Path(weights)
        if not path.is_file():
            raise ConfigError(f"YOLO weights {path} not found; give a local model file (nothing is downloaded)")
        try:
            from ultralytics import YOLO
        except ImportError:
            raise ConfigError("the YOLO adapter needs the 'yolo' extra: pip install 'quadtrack[yolo]'") from None
        self.model = YOLO(str(path))
        self.label = label
        self.confidence = confidence

    def boxes(self, image: np.ndarray) -> list[Box]:  # pragma: no cover - needs user weights
        result = self.model.predict(image, conf=self.confidence, verbose=False)[0]
        names = result.names
        out = []
        for xyxy, score, cls in zip(result.boxes.xyxy.cpu().numpy(), result.boxes.conf.cpu().numpy(),
                                    result.boxes.cls.cpu().numpy(), strict=True):
            name = names[int(cls)]
            if self.label is None or name == self.label:
                out.append(Box(*map(float, xyxy), score=float(score), label=name))
        return out


def make_detector(kind: str, centres: np.ndarray | None = None, marker_side: float | None = None) -> FeatureDetector:
    """``"markers"`` -> :class:`ArucoFeatureDetector` (with the board layout when given);
    ``"bbox"`` -> corners of a :class:`ColorBoxDetector` box."""
    if kind == "markers":
        n = 4 if centres is None else len(centres)
        return ArucoFeatureDetector(tuple(range(n)), centres=centres, marker_side=marker_side)
    if kind == "bbox":
        return BoundingBoxFeatures(ColorBoxDetector())
    raise ConfigError(f"unknown detector {kind!r}; allowed: 'markers', 'bbox'")
