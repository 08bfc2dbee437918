"""What a recording keeps (``config.recording``): the onboard camera's rate and JPEG quality in
``recording.mcap``, and the MCAP chunks' compression.

Why 10 Hz and uncompressed chunks by default (docs/recordings.md has the measurement): the camera
frames are JPEGs, already compressed, and they are most of a recording's bytes.  A chunk
compressor (zstd, LZ4) over them wins only the redundancy between consecutive frames, which depends
on how much the view changes (a still robot at the start compresses several times better than a
walking one), so a compressed file grows faster than its run.  Uncompressed, the file is the
messages' bytes, which grow with the run; at a viewer's 10 Hz the frames no longer dominate, and
the file is no larger than a zstd one at the camera's full 30 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ConfigError, require

COMPRESSIONS = ("none", "lz4", "zstd")


@dataclass(frozen=True)
class RecordingConfig:
    """Attributes:
        image_rate: onboard images (and their ``CameraInfo``) per second of simulated time (Hz), at
            most the camera's rate: an image is kept at the first camera tick at or after each
            ``1 / image_rate`` s.
        jpeg_quality: JPEG quality of the kept images, in [1, 100].
        compression: the MCAP chunks' compression, one of ``COMPRESSIONS``.
    """

    image_rate: float = 10.0
    jpeg_quality: int = 85
    compression: str = "none"

    def __post_init__(self) -> None:
        require(0.0 < self.image_rate <= 1000.0, ConfigError,
                f"recording.image_rate must lie in (0, 1000] Hz, got {self.image_rate}")
        require(1 <= self.jpeg_quality <= 100, ConfigError,
                f"recording.jpeg_quality must lie in [1, 100], got {self.jpeg_quality}")
        require(self.compression in COMPRESSIONS, ConfigError,
                f"recording.compression {self.compression!r}: allowed {', '.join(COMPRESSIONS)}")
