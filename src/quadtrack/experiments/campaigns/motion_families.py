"""Random target motions across the envelope a user may bring (issue 9), drawn by family.

The envelope (world frame; the robot starts at the origin facing +x, its camera ``CAMERA_XY``
ahead of the body origin, about 0.6 m behind the grasp point of the paper's start ``TARGET_START``):

* grasp-point height ``Z_MIN``-``Z_MAX`` = 0.25-0.85 m above the ground;
* start ``RANGE_MIN``-``RANGE_MAX`` = 0.8-3.0 m from the camera (horizontal range) within
  ``BEARING_MAX`` = +-30 deg of the heading, or out of view (aside or behind);
* horizontal speed <= ``V_H_MAX`` = 0.6 m/s in any direction, vertical <= ``V_Z_MAX`` = 0.1 m/s,
  acceleration (norm of the 3-D vector) <= ``A_MAX`` = 0.3 m/s^2, path radius >= ``R_MIN`` = 0.4 m;
* stops, starts and reversals; the target leaves the view (fast sideways, or ``hidden`` for at
  most ``HIDDEN_MAX`` = 2 s) and comes back.

Every motion is integrated by one path integrator (:func:`integrate`) from *legs*: a goal signed
speed along the path's heading reached at a bounded tangential acceleration, a signed curvature
and a goal vertical speed.  The integrator keeps the whole path inside the envelope by
construction: the normal acceleration ``s^2 kappa`` is capped at ``A_N_MAX`` (the curvature gives
way, so the radius only grows), the tangential one takes what is left of the horizontal budget
``A_H`` (``sqrt(a_t^2 + a_n^2) <= A_H``), the vertical acceleration is at most ``A_V``
(``sqrt(A_H^2 + A_V^2) < A_MAX``), and the climb brakes in time to stay inside the height band.
Every target starts at rest (its velocity is continuous from ``t = 0``).  A drawn motion is
written as ``waypoints`` at ``SAMPLE_RATE`` (50 Hz) in the ``--target FILE`` format (plus
``hidden``, and ``yaw``: the board faces the camera's start position), so a trial's ``config.json``
replays it exactly.

Families (``FAMILIES``; trial ``i`` of a sweep draws family ``i mod 9``):

* ``line``: from rest to a constant speed (0.1-0.6 m/s) in any direction.
* ``accelerate``: accelerates at 0.05-0.25 m/s^2 to 0.3-0.6 m/s, cruises, slows to 0-0.2 m/s.
* ``curve``: a circle, or arcs of alternating sense (S-curves), of radius 0.42-2 m.
* ``stop-and-go``: goes, stops, reverses, stops and goes again.
* ``random-smooth``: speed, curvature and climb rate are each a sum of three random sines.
* ``height-change``: climbs and descends between random heights across the band, drifting slowly.
* ``leave-and-return``: either hidden for 0.5-2 s while moving slowly, or runs 1.5-2.2 m sideways
  at up to 0.6 m/s out of the view, waits and runs back.
* ``far-start``: starts 2-3 m ahead, static or walking at up to 0.3 m/s.
* ``out-of-view``: starts aside or behind (55-180 deg off the heading), static or at up to 0.2 m/s.

The grasp benchmark (``grasp-motions``) draws starts over the whole range and height band and a
line at 0-0.3 m/s in any direction, to be grasped.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadtrack.robot.description import RobotDescription

Z_MIN, Z_MAX = 0.25, 0.85
RANGE_MIN, RANGE_MAX = 0.8, 3.0
BEARING_MAX = math.radians(30.0)
V_H_MAX, V_Z_MAX, A_MAX, R_MIN = 0.6, 0.1, 0.3, 0.4
HIDDEN_MAX = 2.0
#: the generator's budgets, inside the envelope: horizontal (tangential and normal together),
#: normal alone, vertical (m/s^2); the smallest radius it asks for (m)
A_H, A_N_MAX, A_V = 0.25, 0.2, 0.1
R_DRAW_MIN = 0.42
#: waypoint rate (Hz) and integration step (s)
SAMPLE_RATE = 50.0
_SUBSTEPS = 5
#: the camera's ground-plane position (m): ranges and bearings are measured from it
CAMERA_XY = tuple(RobotDescription().camera.mount_position[:2])

FAMILIES: tuple[str, ...] = ("line", "accelerate", "curve", "stop-and-go", "random-smooth", "height-change",
                             "leave-and-return", "far-start", "out-of-view")
#: simulated time (s) per trial: long enough to acquire, converge and judge the tracking
DURATIONS: dict[str, float] = {f: 25.0 for f in FAMILIES} | {"far-start": 30.0, "out-of-view": 30.0}
GRASP_DURATION = 30.0


@dataclass(frozen=True)
class Leg:
    """One piece of a drawn path.

    Attributes:
        duration: how long the leg's goals hold (s).
        speed: goal signed speed along the path heading (m/s), reached at ``accel``.
        accel: tangential acceleration toward ``speed`` (m/s^2), at most what the curve leaves.
        curvature: signed curvature of the path (1/m, positive turns left).
        climb: goal vertical speed (m/s), reached at ``A_V``.
    """

    duration: float
    speed: float = 0.0
    accel: float = A_H
    curvature: float = 0.0
    climb: float = 0.0


@dataclass(frozen=True)
class DrawnMotion:
    """A drawn target motion: its family, the ``--target FILE`` mapping and the trial length (s)."""

    family: str
    spec: dict
    duration: float


def integrate(start: np.ndarray, heading: float, legs: list[Leg], duration: float) -> np.ndarray:
    """Waypoints ``(n, 4)`` ``[t, x, y, z]`` at ``SAMPLE_RATE`` over ``[0, duration]`` of the path
    that starts at rest at ``start`` (3,) (m) heading ``heading`` (rad) and follows ``legs`` (the
    last one holds to the end).  Per step ``dt``, with signed speed ``s`` and heading ``psi``:
    ``kappa = sign(k) min(|k|, A_N_MAX / s^2)``, ``s += clip(goal - s, +-min(accel,
    sqrt(A_H^2 - (s^2 kappa)^2)) dt)``, ``psi += s kappa dt``, ``v_z += clip(goal_z - v_z, +-A_V dt)``
    (the goal set to 0 when the braking distance ``v_z^2 / 2 A_V`` reaches the band's edge), then
    ``p += (s cos psi, s sin psi, v_z) dt``."""
    dt = 1.0 / (SAMPLE_RATE * _SUBSTEPS)
    n = int(math.floor(duration * SAMPLE_RATE + 1e-9)) + 1
    ends = np.cumsum([leg.duration for leg in legs])
    x, y, z = (float(c) for c in start)
    psi, s, vz = float(heading), 0.0, 0.0
    out = np.empty((n, 4))
    out[0] = (0.0, x, y, z)
    i_leg = 0
    for k in range(1, n):
        for j in range(_SUBSTEPS):
            t = ((k - 1) * _SUBSTEPS + j) * dt
            while i_leg < len(legs) - 1 and t >= ends[i_leg]:
                i_leg += 1
            leg = legs[i_leg]
            kappa = leg.curvature
            if s * s * abs(kappa) > A_N_MAX:
                kappa = math.copysign(A_N_MAX / (s * s), kappa)
            a_n = s * s * abs(kappa)
            a_t = min(leg.accel, math.sqrt(max(A_H * A_H - a_n * a_n, 0.0)))
            goal = min(max(leg.speed, -V_H_MAX), V_H_MAX)
            s += min(max(goal - s, -a_t * dt), a_t * dt)
            goal_z = min(max(leg.climb, -V_Z_MAX), V_Z_MAX)
            brake = vz * vz / (2.0 * A_V) + abs(vz) * dt + 1e-3  # distance to stop, with a margin
            if (vz > 0 or goal_z > 0) and z + brake >= Z_MAX:
                goal_z = min(goal_z, 0.0)
            if (vz < 0 or goal_z < 0) and z - brake <= Z_MIN:
                goal_z = max(goal_z, 0.0)
            vz += min(max(goal_z - vz, -A_V * dt), A_V * dt)
            psi += s * kappa * dt
            x += s * math.cos(psi) * dt
            y += s * math.sin(psi) * dt
            z += vz * dt
        out[k] = (k / SAMPLE_RATE, x, y, z)
    return out


def _spec(waypoints: np.ndarray, hidden: list[list[float]] | None = None) -> dict:
    """The ``--target FILE`` mapping; the board faces the camera's start position (``yaw`` is the
    start's bearing from it: 0 faces -x)."""
    spec: dict = {"waypoints": np.round(waypoints, 9).tolist()}
    yaw = round(math.atan2(waypoints[0, 2] - CAMERA_XY[1], waypoints[0, 1] - CAMERA_XY[0]), 6)
    yaw = min(max(yaw, -math.pi), math.pi)  # rounding must not leave [-pi, pi]
    if yaw != 0.0:
        spec["yaw"] = yaw
    if hidden:
        spec["hidden"] = [[round(a, 3), round(b, 3)] for a, b in hidden]
    return spec


def _ahead(rng: np.random.Generator, r_lo: float, r_hi: float, bearing: float = BEARING_MAX) -> np.ndarray:
    """A start ``r_lo``-``r_hi`` m from the camera within +-``bearing`` of +x, at a height in the band."""
    r, theta = rng.uniform(r_lo, r_hi), rng.uniform(-bearing, bearing)
    return np.array([CAMERA_XY[0] + r * math.cos(theta), CAMERA_XY[1] + r * math.sin(theta),
                     rng.uniform(Z_MIN, Z_MAX)])


def _hold(rng: np.random.Generator) -> Leg:
    """A short rest before the target sets off (0-1 s)."""
    return Leg(rng.uniform(0.0, 1.0) + 1e-3)


def _line(rng, T):
    return _ahead(rng, RANGE_MIN, 1.6), rng.uniform(0, 2 * math.pi), [
        _hold(rng), Leg(T, speed=rng.uniform(0.1, V_H_MAX), accel=rng.uniform(0.1, A_H))], None


def _accelerate(rng, T):
    s1, s2 = rng.uniform(0.3, V_H_MAX), rng.uniform(0.0, 0.2)
    a1, a2 = rng.uniform(0.05, A_H), rng.uniform(0.05, A_H)
    ramp = s1 / a1
    legs = [_hold(rng), Leg(ramp + rng.uniform(2.0, 6.0), speed=s1, accel=a1), Leg(T, speed=s2, accel=a2)]
    return _ahead(rng, RANGE_MIN, 1.6), rng.uniform(0, 2 * math.pi), legs, None


def _radius(rng) -> float:
    """0.42-2 m, drawn toward the tight end."""
    return R_DRAW_MIN + (2.0 - R_DRAW_MIN) * rng.uniform() ** 2


def _arc_speed(rng, radius: float) -> float:
    return rng.uniform(0.1, min(V_H_MAX, math.sqrt(A_N_MAX * radius)))


def _curve(rng, T):
    legs = [_hold(rng)]
    if rng.uniform() < 0.4:  # a circle, round and round
        R = _radius(rng)
        legs.append(Leg(T, speed=_arc_speed(rng, R), accel=rng.uniform(0.1, A_H),
                        curvature=rng.choice([-1.0, 1.0]) / R))
    else:  # arcs of alternating sense, joined by short straights
        sense, t = rng.choice([-1.0, 1.0]), 0.0
        legs.append(Leg(rng.uniform(1.0, 3.0), speed=rng.uniform(0.1, 0.4), accel=rng.uniform(0.1, A_H)))
        while t < T:
            R = _radius(rng)
            v = _arc_speed(rng, R)
            arc = rng.uniform(math.pi / 2, 2 * math.pi) * R / v
            legs.append(Leg(arc, speed=v, accel=rng.uniform(0.1, A_H), curvature=sense / R))
            legs.append(Leg(rng.uniform(0.0, 1.5), speed=v, accel=rng.uniform(0.1, A_H)))
            sense, t = -sense, t + arc + legs[-1].duration
    return _ahead(rng, RANGE_MIN, 1.6), rng.uniform(0, 2 * math.pi), legs, None


def _stop_and_go(rng, T):
    a = rng.uniform(0.1, A_H)
    v1, v2, v3 = (rng.uniform(0.2, V_H_MAX) for _ in range(3))
    legs = [_hold(rng),
            Leg(v1 / a + rng.uniform(1.0, 4.0), speed=v1, accel=a),
            Leg(v1 / a + rng.uniform(0.5, 3.0), speed=0.0, accel=a),      # stop and wait
            Leg(v2 / a + rng.uniform(1.0, 3.0), speed=-v2, accel=a),      # reverse
            Leg(v2 / a + rng.uniform(0.5, 3.0), speed=0.0, accel=a),
            Leg(T, speed=v3, accel=a)]                                     # and go again
    return _ahead(rng, RANGE_MIN, 1.6), rng.uniform(0, 2 * math.pi), legs, None


def _sines(rng, mean: float, amplitude: float, w_lo: float, w_hi: float) -> Callable[[float], float]:
    """``mean + sum of three sines`` with random amplitudes (summing to ``amplitude``), rates
    ``w_lo``-``w_hi`` rad/s and phases."""
    parts = rng.dirichlet(np.ones(3)) * amplitude
    w, phase = rng.uniform(w_lo, w_hi, 3), rng.uniform(0, 2 * math.pi, 3)
    return lambda t: mean + float(np.sum(parts * np.sin(w * t + phase)))


def _random_smooth(rng, T):
    speed = _sines(rng, rng.uniform(0.0, 0.3), rng.uniform(0.1, 0.35), 0.2, 0.9)
    curvature = _sines(rng, 0.0, rng.uniform(0.3, 1.0 / R_DRAW_MIN), 0.1, 0.6)
    climb = _sines(rng, 0.0, rng.uniform(0.0, V_Z_MAX), 0.2, 0.8)
    step = 0.25
    legs = [_hold(rng)]
    legs += [Leg(step, speed=speed(t), accel=A_H, curvature=float(np.clip(curvature(t), -1 / R_DRAW_MIN,
                                                                            1 / R_DRAW_MIN)), climb=climb(t))
             for t in np.arange(0.0, T, step)]
    return _ahead(rng, RANGE_MIN, 1.6), rng.uniform(0, 2 * math.pi), legs, None


def _height_change(rng, T):
    start = _ahead(rng, RANGE_MIN, 1.6)
    drift = Leg(0.0, speed=rng.uniform(0.0, 0.3), accel=rng.uniform(0.05, 0.2))
    legs, t, z = [_hold(rng)], 0.0, float(start[2])
    while t < T:
        z_next = rng.uniform(Z_MIN + 0.02, Z_MAX - 0.02)
        vz = rng.uniform(0.05, V_Z_MAX)
        climb = abs(z_next - z) / vz
        hold = rng.uniform(0.5, 3.0)
        legs.append(Leg(climb, speed=drift.speed, accel=drift.accel, climb=math.copysign(vz, z_next - z)))
        legs.append(Leg(hold, speed=drift.speed, accel=drift.accel))
        t, z = t + climb + hold, z_next
    return start, rng.uniform(0, 2 * math.pi), legs, None


def _leave_and_return(rng, T):
    start = _ahead(rng, RANGE_MIN, 1.5)
    if rng.uniform() < 0.5:  # hidden for 0.5-2 s while moving slowly
        t0, d = rng.uniform(6.0, 14.0), rng.uniform(0.5, HIDDEN_MAX)
        legs = [_hold(rng), Leg(T, speed=rng.uniform(0.0, 0.3), accel=rng.uniform(0.05, A_H),
                                curvature=rng.uniform(-1.0, 1.0))]
        return start, rng.uniform(0, 2 * math.pi), legs, [[t0, t0 + d]]
    # sideways out of the view at up to 0.6 m/s, a wait, and back
    bearing = math.atan2(start[1] - CAMERA_XY[1], start[0] - CAMERA_XY[0])
    heading = bearing + rng.choice([-1.0, 1.0]) * math.pi / 2
    v = rng.uniform(0.45, V_H_MAX)
    ramp = v / A_H
    run = max(rng.uniform(1.5, 2.2) - v * ramp, 0.0) / v  # cruise time for 1.5-2.2 m in all
    legs = [Leg(rng.uniform(4.0, 8.0)),                   # let the robot converge first
            Leg(ramp + run, speed=v), Leg(ramp + rng.uniform(1.0, 3.0), speed=0.0),
            Leg(ramp + run, speed=-v), Leg(T, speed=0.0)]
    return start, heading, legs, None


def _far_start(rng, T):
    return _ahead(rng, 2.0, RANGE_MAX), rng.uniform(0, 2 * math.pi), [
        _hold(rng), Leg(T, speed=rng.choice([0.0, rng.uniform(0.0, 0.3)]), accel=rng.uniform(0.05, A_H))], None


def _out_of_view(rng, T):
    r = rng.uniform(1.0, 2.0)
    theta = rng.choice([-1.0, 1.0]) * rng.uniform(math.radians(55.0), math.pi)
    start = np.array([CAMERA_XY[0] + r * math.cos(theta), CAMERA_XY[1] + r * math.sin(theta),
                      rng.uniform(Z_MIN, Z_MAX)])
    return start, rng.uniform(0, 2 * math.pi), [
        _hold(rng), Leg(T, speed=rng.choice([0.0, rng.uniform(0.0, 0.2)]), accel=rng.uniform(0.05, A_H))], None


_DRAW = {"line": _line, "accelerate": _accelerate, "curve": _curve, "stop-and-go": _stop_and_go,
         "random-smooth": _random_smooth, "height-change": _height_change, "leave-and-return": _leave_and_return,
         "far-start": _far_start, "out-of-view": _out_of_view}


def draw_motion(family: str, rng: np.random.Generator, duration: float | None = None) -> DrawnMotion:
    """A random motion of ``family`` from ``rng``, ``duration`` s long (default ``DURATIONS``)."""
    T = DURATIONS[family] if duration is None else duration
    start, heading, legs, hidden = _DRAW[family](rng, T)
    return DrawnMotion(family, _spec(integrate(start, heading, legs, T), hidden), T)


def draw_grasp_motion(rng: np.random.Generator, duration: float | None = None) -> DrawnMotion:
    """A grasp trial: a start over the whole range and height band, a line at 0-0.3 m/s."""
    T = GRASP_DURATION if duration is None else duration
    start = _ahead(rng, RANGE_MIN, RANGE_MAX)
    legs = [_hold(rng), Leg(T, speed=rng.uniform(0.0, 0.3), accel=rng.uniform(0.05, A_H))]
    return DrawnMotion("grasp", _spec(integrate(start, rng.uniform(0, 2 * math.pi), legs, T)), T)


def trial_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of trial ``index`` of a sweep with seed ``seed``: its own stream."""
    return np.random.default_rng([seed, index])


def motion_trial(seed: int, index: int) -> DrawnMotion:
    """Trial ``index`` of ``quadtrack sweep motions --seed seed``: family ``index mod 9``."""
    return draw_motion(FAMILIES[index % len(FAMILIES)], trial_rng(seed, index))
