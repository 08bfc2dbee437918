"""Writing simulation images: side-by-side composition, PNG stills and MP4 videos (imageio-ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError


def side_by_side(*images: np.ndarray, gap: int = 4) -> np.ndarray:
    """Images (h_i, w_i, 3) uint8 placed left to right on a white canvas, tops aligned."""
    height = max(im.shape[0] for im in images)
    width = sum(im.shape[1] for im in images) + gap * (len(images) - 1)
    canvas = np.full((height, width, 3), 255, np.uint8)
    x = 0
    for im in images:
        canvas[: im.shape[0], x: x + im.shape[1]] = im
        x += im.shape[1] + gap
    return canvas


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB image (h, w, 3) uint8 as PNG, creating parent folders."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path


class VideoWriter:
    """Append RGB frames (h, w, 3) uint8 of a fixed size to an H.264 MP4 file.

    Frame sizes are padded to even numbers (yuv420p needs them).  Use as a context manager.

    Args:
        path: output file, e.g. ``run/video.mp4``.
        fps: frames per second of the video (the rate at which the caller appends frames).
    """

    def __init__(self, path: str | Path, fps: float = 30.0):
        if not fps > 0:
            raise ConfigError(f"video fps must be > 0, got {fps}")
        import imageio.v2 as imageio

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7,
                                          pixelformat="yuv420p", macro_block_size=1)
        self.frames = 0

    def append(self, frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if h % 2 or w % 2:
            frame = np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        self._writer.append_data(np.ascontiguousarray(frame))
        self.frames += 1

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
