"""Recordings of a full-dynamics run that the field's viewers open: rerun (``.rrd``) and MCAP with
ROS 2 message schemas (``.mcap``, for Foxglove and ``ros2 bag``).

A recording is fed once per logged 30 Hz servo tick, ``on_tick(world, log, k, image)``: the
``MujocoWorld`` in the state of that tick (bodies, camera, ground truth), row ``k`` of the
``RunLog`` (sensors, servo, MPC, detected pixels) and the onboard image (``None`` when no image
was rendered and the recording does not want one).  The same writers serve ``quadtrack run
--record`` (fed live by the loop) and ``quadtrack export`` (fed from ``log.npz`` by
:mod:`quadtrack.experiments.recording.from_log`), so a recording made afterwards holds the same channels.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from quadtrack.errors import ConfigError

#: format -> file name in the run's directory
FORMATS = {"rrd": "recording.rrd", "mcap": "recording.mcap"}


def parse_formats(text: str) -> tuple[str, ...]:
    """``"rrd,mcap"`` -> ``("rrd", "mcap")``; an unknown or empty format is a ``ConfigError``."""
    formats = tuple(dict.fromkeys(f.strip() for f in text.split(",") if f.strip()))
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ConfigError(f"--record {text!r}: allowed formats are {', '.join(FORMATS)} (comma-separated)")
    return formats


class Recording:
    """The recordings of one run, fed together (see the module docstring).

    Args:
        formats: any of ``FORMATS``.
        out_dir: where ``recording.rrd`` / ``recording.mcap`` go.
        title: the run's name, shown by the viewers.
        config_json: the run's configuration (``config.json``'s text), kept in the MCAP metadata.
    """

    def __init__(self, formats: tuple[str, ...], out_dir: Path, title: str, config_json: str = "{}"):
        self.writers = []
        try:
            for fmt in formats:
                self.writers.append(_writer(fmt, out_dir / FORMATS[fmt], title, config_json))
        except ImportError as exc:
            raise ConfigError(f"recordings need the record extra: pip install -e '.[record]' ({exc.name} missing)"
                              ) from None
        #: whether the loop should render the onboard image when it has none (ground-truth features)
        self.wants_images = True

    def on_tick(self, world, log, k: int, image) -> None:
        """Row ``k`` of ``log`` (a ``RunLog``, whose rows may be streamed to disk but for the current
        ones, or a dict of whole channels) with ``world`` in that tick's state."""
        data = log.window() if hasattr(log, "window") else log
        for w in self.writers:
            with _naming(w.path):
                w.on_tick(world, data, k, image)

    def close(self) -> None:
        """Close every writer (all of them, even after one fails; the first error is raised)."""
        error = None
        for w in self.writers:
            try:
                with _naming(w.path):
                    w.close()
            except OSError as exc:
                error = error or exc
        if error is not None:
            raise error

    @property
    def paths(self) -> list[Path]:
        return [w.path for w in self.writers]


@contextmanager
def _naming(path: Path) -> Iterator[None]:
    """An ``OSError`` (a full disk) raised by a writer names its file (a buffered write's does not)."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


def _writer(fmt: str, path: Path, title: str, config_json: str):
    if fmt == "rrd":
        from quadtrack.experiments.recording.rerun_writer import RerunWriter

        return RerunWriter(path, title)
    from quadtrack.experiments.recording.mcap_writer import McapWriter

    return McapWriter(path, title, config_json)
