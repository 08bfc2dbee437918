"""Prescribed motion of the target's grasp point ``O_T`` in the world frame.

Two forms, both loadable from YAML or JSON (``quadtrack run ... --target FILE``):

* ``segments`` run in order from ``start: [x, y, z]`` (m).  Each segment is either
  ``{duration, velocity: [vx, vy, vz]}`` (m/s, constant velocity) or
  ``{duration, acceleration: [ax, ay, az], max_speed}`` (m/s^2; the velocity carried over from the
  previous segment grows along the acceleration until its component along that direction reaches
  ``max_speed`` m/s).  After the last segment the target keeps its final velocity.
* ``waypoints: [[t, x, y, z], ...]`` with strictly increasing ``t`` (s), linearly interpolated in
  time; the target stays at the first waypoint before it and at the last one after it.

Either form may add ``hidden: [[t0, t1], ...]`` (s, ``0 <= t0 < t1``): intervals during which the
target is occluded and the camera sees no target (``TargetMotion.hidden_at``); it keeps moving.
Either form may add ``yaw`` (rad, in [-pi, pi]): the target frame's fixed heading about the world z
axis; 0 has the feature board facing -x, toward a robot at the origin looking along +x.

The target translates only (the paper's assumption ``omega_T = 0``).
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from quadtrack.errors import ConfigError
from quadtrack.jit import jit


@dataclass(frozen=True)
class Segment:
    """One piece of a segmented motion.

    Attributes:
        duration: length of the segment (s), > 0.
        velocity: constant velocity (3,) (m/s), or ``None`` for an acceleration segment.
        acceleration: acceleration (3,) (m/s^2), or ``None`` for a constant-velocity segment.
        max_speed: cap (m/s) on the velocity component along the acceleration direction.
    """

    duration: float
    velocity: tuple[float, float, float] | None = None
    acceleration: tuple[float, float, float] | None = None
    max_speed: float | None = None


class TargetMotion:
    """Base class: position (3,) (m) and velocity (3,) (m/s) of the grasp point at time t (s).

    ``hidden``: the occluded intervals ``((t0, t1), ...)`` (s), closed at both ends.
    ``yaw``: the target frame's fixed heading about z (rad); 0 has the board facing -x."""

    hidden: tuple[tuple[float, float], ...] = ()
    yaw: float = 0.0

    def hidden_at(self, t: float) -> bool:
        """Whether the target is occluded at time ``t`` (s): the camera then sees no target."""
        return any(t0 <= t <= t1 for t0, t1 in self.hidden)

    def _hidden_dict(self) -> dict[str, Any]:
        """The optional keys shared by both forms (written only when set, so old files stay as they were)."""
        extra: dict[str, Any] = {"hidden": [list(h) for h in self.hidden]} if self.hidden else {}
        if self.yaw != 0.0:
            extra["yaw"] = self.yaw
        return extra

    def position(self, t: float) -> np.ndarray:
        raise NotImplementedError

    def velocity(self, t: float) -> np.ndarray:
        raise NotImplementedError

    def position_into(self, t: float, out: np.ndarray) -> None:
        """``out[:] = position(t)`` (the simulator moves the target's carrier at every physics step)."""
        out[:] = self.position(t)

    def to_dict(self) -> dict[str, Any]:
        """The motion as a re-loadable mapping (the ``--target FILE`` format)."""
        raise NotImplementedError


class SegmentMotion(TargetMotion):
    """Segments run in order from a start point; see the module docstring."""

    def __init__(self, start: np.ndarray, segments: list[Segment],
                 hidden: tuple[tuple[float, float], ...] = ()):
        self.start = np.asarray(start, dtype=float)
        self.segments = list(segments)
        self.hidden = tuple((float(t0), float(t1)) for t0, t1 in hidden)
        # one closed form per segment (``_segment_at``), each starting from where the previous one ends
        t0, p, v = 0.0, self.start.copy(), np.zeros(3)
        rows = []
        for seg in self.segments:
            row = np.array(self._coefficients(seg, t0, p, v))
            rows.append(row)
            p, v = np.empty(3), np.empty(3)
            _segment_at(row, seg.duration, p, v)
            t0 += seg.duration
        # after the last segment: constant velocity from its end state
        rows.append(np.array([t0, *p.tolist(), *v.tolist(), 0.0, 0.0, 0.0, float("inf")]))
        self._coefficients_array = np.array(rows)   # (segments + 1, 11)

    def position_into(self, t: float, out: np.ndarray) -> None:
        _segment_state(float(t), self._coefficients_array, out, np.empty(3))

    @staticmethod
    def _coefficients(seg: Segment, t0: float, p: np.ndarray, v: np.ndarray) -> tuple[float, ...]:
        """``(t0, p0, v0, a, t_cap)`` of one segment starting at ``t0`` (s) in the state ``p, v``;
        ``t_cap`` (s) is when the velocity component along ``a`` reaches ``max_speed``."""
        if seg.velocity is not None:
            return (t0, *p.tolist(), *(float(x) for x in seg.velocity), 0.0, 0.0, 0.0, float("inf"))
        a = np.asarray(seg.acceleration, dtype=float)
        a_norm = float(np.linalg.norm(a))
        if a_norm == 0.0:
            return (t0, *p.tolist(), *v.tolist(), 0.0, 0.0, 0.0, float("inf"))
        cap = np.inf if seg.max_speed is None else seg.max_speed
        t_cap = max(0.0, (cap - float(v @ (a / a_norm))) / a_norm)
        return (t0, *p.tolist(), *v.tolist(), *a.tolist(), float(t_cap))

    def position(self, t: float) -> np.ndarray:
        out = np.empty(3)
        self.position_into(t, out)
        return out

    def velocity(self, t: float) -> np.ndarray:
        p, v = np.empty(3), np.empty(3)
        _segment_state(float(t), self._coefficients_array, p, v)
        return v

    def to_dict(self) -> dict[str, Any]:
        segs = []
        for s in self.segments:
            d: dict[str, Any] = {"duration": s.duration}
            if s.velocity is not None:
                d["velocity"] = list(s.velocity)
            else:
                d["acceleration"] = list(s.acceleration)
                if s.max_speed is not None:
                    d["max_speed"] = s.max_speed
            segs.append(d)
        return {"start": self.start.tolist(), "segments": segs} | self._hidden_dict()


class WaypointMotion(TargetMotion):
    """Linear interpolation of ``[t, x, y, z]`` waypoints."""

    def __init__(self, waypoints: np.ndarray, hidden: tuple[tuple[float, float], ...] = ()):
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.hidden = tuple((float(t0), float(t1)) for t0, t1 in hidden)
        self._times = self.waypoints[:, 0].tolist()
        self._points = self.waypoints[:, 1:].tolist()

    def position(self, t: float) -> np.ndarray:
        """``np.interp`` of each coordinate (held at the ends), in floats: the simulator asks at 1 kHz."""
        times, points = self._times, self._points
        i = bisect.bisect_right(times, t)
        if i == 0:
            return np.array(points[0])
        if i == len(times):
            return np.array(points[-1])
        t0, t1 = times[i - 1], times[i]
        u = (t - t0) / (t1 - t0)
        (x0, y0, z0), (x1, y1, z1) = points[i - 1], points[i]
        return np.array([x0 + u * (x1 - x0), y0 + u * (y1 - y0), z0 + u * (z1 - z0)])

    def velocity(self, t: float) -> np.ndarray:
        w = self.waypoints
        if len(w) < 2 or t < w[0, 0] or t >= w[-1, 0]:
            return np.zeros(3)
        i = int(np.searchsorted(w[:, 0], t, side="right")) - 1
        return (w[i + 1, 1:] - w[i, 1:]) / (w[i + 1, 0] - w[i, 0])

    def to_dict(self) -> dict[str, Any]:
        return {"waypoints": self.waypoints.tolist()} | self._hidden_dict()


#: Bounds that keep a motion's arithmetic finite: coordinates (m), speeds (m/s), accelerations
#: (m/s^2) and times (s) of any target a robot could follow.
MAX_COORDINATE = 1e4
MAX_SPEED = 100.0
MAX_ACCELERATION = 1e3
MAX_TIME = 1e9

_STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)
_Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
_Speed = Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED)]
_Acceleration = Annotated[float, Field(ge=-MAX_ACCELERATION, le=MAX_ACCELERATION)]
_Time = Annotated[float, Field(ge=-MAX_TIME, le=MAX_TIME)]


class _SegmentSpec(BaseModel):
    """One entry of ``segments`` (the file format; see the module docstring)."""

    model_config = _STRICT
    duration: Annotated[float, Field(gt=0, le=MAX_TIME)]
    velocity: tuple[_Speed, _Speed, _Speed] | None = None
    acceleration: tuple[_Acceleration, _Acceleration, _Acceleration] | None = None
    max_speed: Annotated[float, Field(ge=0, le=MAX_SPEED)] | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> _SegmentSpec:
        if (self.velocity is None) == (self.acceleration is None):
            raise ValueError("give exactly one of 'velocity' [m/s] or 'acceleration' [m/s^2]")
        if self.velocity is not None and self.max_speed is not None:
            raise ValueError("'max_speed' applies only to an 'acceleration' segment")
        return self


class _Hidden(BaseModel):
    """``hidden: [[t0, t1], ...]`` (s), each with ``0 <= t0 < t1``, for either form."""

    model_config = _STRICT
    hidden: list[tuple[Annotated[float, Field(ge=0, le=MAX_TIME)], Annotated[float, Field(ge=0, le=MAX_TIME)]]] = []

    @model_validator(mode="after")
    def _ordered(self) -> _Hidden:
        for i, (t0, t1) in enumerate(self.hidden):
            if not t0 < t1:
                raise ValueError(f"hidden[{i}] must satisfy 0 <= t0 < t1 (s), got {[t0, t1]}")
        return self

    yaw: Annotated[float, Field(ge=-math.pi, le=math.pi)] = 0.0


class _SegmentsSpec(_Hidden):
    """``{start, segments}``."""

    start: tuple[_Coordinate, _Coordinate, _Coordinate]
    segments: Annotated[list[_SegmentSpec], Field(min_length=1)]


class _WaypointsSpec(_Hidden):
    """``{waypoints: [[t, x, y, z], ...]}``."""

    waypoints: Annotated[list[tuple[_Time, _Coordinate, _Coordinate, _Coordinate]], Field(min_length=1)]

    @model_validator(mode="after")
    def _increasing(self) -> _WaypointsSpec:
        times = [w[0] for w in self.waypoints]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("waypoint times must be strictly increasing")
        return self


def motion_from_dict(spec: Any, source: str = "target") -> TargetMotion:
    """Build a motion from a parsed mapping; errors name the offending field and what is allowed."""
    from quadtrack.validation import check_plain_data, format_validation_error

    if not isinstance(spec, dict):
        raise ConfigError(f"{source}: the top level must be a mapping with 'segments' or 'waypoints'")
    has_seg, has_wp = "segments" in spec, "waypoints" in spec
    if has_seg == has_wp:
        raise ConfigError(f"{source}: give exactly one of 'segments' (with 'start') or 'waypoints'")
    check_plain_data(spec, source)
    model = _SegmentsSpec if has_seg else _WaypointsSpec
    try:
        # through JSON: strict types, and JSON arrays for the tuples
        parsed = model.model_validate_json(json.dumps(spec, allow_nan=True))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, model)) from None
    hidden = tuple(parsed.hidden)
    if isinstance(parsed, _WaypointsSpec):
        motion: TargetMotion = WaypointMotion(np.array(parsed.waypoints, dtype=float), hidden)
    else:
        segments = [Segment(s.duration, velocity=s.velocity, acceleration=s.acceleration, max_speed=s.max_speed)
                    for s in parsed.segments]
        motion = SegmentMotion(np.array(parsed.start), segments, hidden)
    motion.yaw = float(parsed.yaw)
    return motion


def shifted_motion(spec: dict[str, Any], delta) -> dict[str, Any]:
    """The motion ``spec`` (plain data, either form) moved by ``delta`` (m), (3,): its start or every
    waypoint; velocities, timing, occlusions and heading unchanged.  Any zero component leaves that
    coordinate exactly as given."""
    d = [float(v) for v in delta]
    out = dict(spec)
    if "waypoints" in spec:
        out["waypoints"] = [[w[0], *(c + dc if dc else c for c, dc in zip(w[1:], d, strict=True))]
                            for w in spec["waypoints"]]
    else:
        out["start"] = [c + dc if dc else c for c, dc in zip(spec["start"], d, strict=True)]
    return out


def load_motion(path: str | Path) -> TargetMotion:
    """Read a motion from a ``.yaml``/``.yml`` or ``.json`` file."""
    from quadtrack.validation import read_data_file

    try:
        return motion_from_dict(read_data_file(path, "target file"))
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if str(path) in message else f"{message} (in {path})") from None


@jit
def _segment_at(c, tau, p, v):
    """Position ``p`` and velocity ``v`` (3,) ``tau`` s into the segment of coefficients
    ``c = (t0, p0, v0, a, t_cap)`` (11,): with ``t_a = min(tau, t_cap)``,
    ``p = p0 + v0 t_a + a t_a^2 / 2 + (v0 + a t_a) (tau - t_a)``, ``v = v0 + a t_a``."""
    ta = min(tau, c[10])
    rest = tau - ta
    for k in range(3):
        v0, a = c[4 + k], c[7 + k]
        p[k] = c[1 + k] + v0 * ta + a * 0.5 * ta * ta + (v0 + a * ta) * rest
        v[k] = v0 + a * ta


@jit
def _segment_state(t, coefficients, p, v):
    """``SegmentMotion``'s position and velocity at ``t`` (s), into ``p`` and ``v``: the row of the
    segment that contains ``t`` (the first before it starts), ``_segment_at`` from its start."""
    i = np.searchsorted(coefficients[:, 0], t, side="right") - 1
    i = min(max(i, 0), coefficients.shape[0] - 1)
    c = coefficients[i]
    _segment_at(c, max(t - c[0], 0.0), p, v)
