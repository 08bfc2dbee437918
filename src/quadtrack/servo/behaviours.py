"""The behaviours around the paper's servo law, one explicit state machine (ARCHITECTURE.md).

States, in the order of their codes in the run log's ``state`` channel:

* ``searching``: no target in view and nothing left to predict: go back to where the target was
  last seen, then scan (below).
* ``approaching``: the target is seen but far: walk toward it at a bounded speed, the arm ready.
* ``tracking``: the paper's law (eq:desired_traj) with the target in view.
* ``grasping``: the gripper has been told to close; the servo keeps tracking.
* ``lost``: the target left the view: follow its prediction from the last estimate for a bounded time.

The search remembers where the target was last seen in the world frame: the camera's estimated
position (the base estimator's, never the simulator's) plus the track's relative position at the
last frame with features.  It first walks back to where the whole layout was in view, ``track_range``
from that point on the line of sight, facing it (within ``return_tolerance``; at most
``return_timeout`` s: a stumble or a prediction that ran on carries the robot away from a target
that did not move).  A target never seen yet (nothing to walk back to) is first looked for up and
down where the robot stands (``search_look_time``: half of it at the nose-up scan pitch, half at the
nose-down one), which finds a target just above or below the view ahead (a high or low target).
Then it scans: whole turns in place at
``search_yaw_rate``, toward the side the point lies on, each turn at the next camera pitch of
:meth:`Supervisor.scan_pitches` (level, nose up, nose down).  Coverage: one turn images every
azimuth (a frame every ``search_yaw_rate / 30`` rad, far below the camera's ~69 degree width) over
the vertical field of view about that turn's pitch; the pitches are spaced by less than the vertical
field of view (~55 degrees), so after ``len(scan_pitches)`` turns every direction between the
lowest and the highest band has been in the image at least once, and the pattern repeats.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.geometry import rot_z, yaw_of, yaw_only
from quadtrack.servo.ibvs_controller import IbvsController, IbvsOutput
from quadtrack.servo.reference_law import ReferenceCommand
from quadtrack.servo.states import APPROACHING, BEHAVIOURS, GRASPING, LOST, SEARCHING, TRACKING
from quadtrack.state import BaseState

__all__ = ["BEHAVIOURS", "BehaviourConfig", "Supervisor", "SEARCHING", "APPROACHING", "TRACKING", "GRASPING",
           "LOST"]



@dataclass(frozen=True)
class BehaviourConfig:
    """Thresholds, gains and limits of the behaviours.

    Attributes:
        approach_range: horizontal camera-to-target distance (m) beyond which a tracked target is
            approached again.
        track_range, track_bearing: an approach hands over to the paper's law once the target is
            within ``track_range`` (m) of the camera and ``track_bearing`` (rad) of the arm's heading;
            tracking goes back to approaching beyond ``approach_range`` or twice ``track_bearing``.
        approach_gain: rate (1/s) at which an approach or a prediction closes the distance to the
            stand-off: where the camera is when the ready end effector holds the target, in front of
            the target (along its heading, so that the board is seen face on).
        predict_time: how long (s) a lost target is followed on its prediction before searching.
        yaw_gain: rate (1/s) at which the body turns: toward the target's bearing from the arm base
            while approaching or predicting, to the target's own heading (facing it) while tracking.
        search_yaw_rate: turning rate (rad/s) while searching.
        search_look_time: how long (s) the search for a target never seen looks up, then down, before
            its first turn (0: no look).
        return_tolerance: the search's walk back ends within this distance (m) of the point
            ``track_range`` from the last-seen position (and facing it within half ``track_bearing``).
        return_timeout: longest walk back (s) before the scan.
        max_forward, max_backward, max_lateral: limits of the body-frame velocity command (m/s).
        max_yaw_rate: limit of the yaw-rate command (rad/s).
        height_gain, pitch_gain: body height offset (m per m) and pitch (rad per m) per metre of the
            target's height above the ready end effector's.
        height_range: (min, max) body height offset (m).
        max_pitch: nose-up pitch limit (rad).  max_pitch_down: nose-down limit (rad), smaller: with
            the nose down the trot's pitch oscillates more and the SRB model's small-angle
            linearisation is worse; the camera's tilt already looks down.
        reach_gain, max_reach_shift: for a target above the ready end effector the body stands back
            by ``reach_gain`` per metre of height, up to ``max_reach_shift`` (m), the arm reaching
            forward to keep the grasp point, so that the target stays in the camera's view.
        posture_rate: slew limit of the height offset (m/s).  pitch_rate: slew limit of the pitch (rad/s).
    """

    approach_range: float = 1.1
    track_range: float = 0.7
    track_bearing: float = 0.35
    approach_gain: float = 1.2
    predict_time: float = 2.5
    yaw_gain: float = 1.5
    search_yaw_rate: float = 0.7
    search_look_time: float = 2.4
    max_forward: float = 1.0
    max_backward: float = 0.75
    max_lateral: float = 0.75
    max_yaw_rate: float = 0.8
    height_gain: float = 0.3
    pitch_gain: float = 1.1
    height_range: tuple[float, float] = (-0.08, 0.05)
    max_pitch: float = 0.3
    max_pitch_down: float = 0.22
    reach_gain: float = 0.4
    max_reach_shift: float = 0.12
    posture_rate: float = 0.1
    pitch_rate: float = 0.4
    return_tolerance: float = 0.15
    return_timeout: float = 4.0

    def __post_init__(self) -> None:
        for name in ("approach_range", "track_range", "track_bearing", "approach_gain", "predict_time", "yaw_gain",
                     "search_yaw_rate",
                     "max_forward", "max_backward", "max_lateral", "max_yaw_rate", "max_pitch", "max_pitch_down",
                     "posture_rate",
                     "pitch_rate", "return_tolerance"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"behaviours {name} must be > 0, got {getattr(self, name)}")
        for name in ("return_timeout", "search_look_time"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"behaviours {name} must be >= 0 s, got {getattr(self, name)}")
        if not self.track_range < self.approach_range:
            raise ConfigError(f"behaviours track_range must be below approach_range ({self.approach_range} m), "
                              f"got {self.track_range}")
        lo, hi = self.height_range
        if not lo <= 0.0 <= hi:
            raise ConfigError(f"behaviours height_range must contain 0, got {self.height_range}")
        object.__setattr__(self, "height_range", (float(lo), float(hi)))


class Supervisor:
    """The state machine around the visual servo (module docstring).

    Args:
        ibvs: the paper's servo (its target track gives range, bearing and height).
        config: the behaviours' thresholds.
        nominal_height: the body's standing height (m).
    """

    def __init__(self, ibvs: IbvsController, config: BehaviourConfig | None = None, nominal_height: float = 0.40):
        self.ibvs = ibvs
        self.config = config or BehaviourConfig()
        virtual = ibvs.virtual
        p_ready_S = virtual.arm.forward(ibvs.q_ready)[0]
        p_ready_B = virtual.arm.R_B_S @ p_ready_S + virtual.arm.t_B_S
        self.t_B_c = virtual.t_B_c
        self.t_B_S = virtual.arm.t_B_S
        #: where the target sits from the camera, body axes, when the ready end effector holds it (m)
        self.standoff_B = p_ready_B - self.t_B_c
        #: height of the ready end effector above the ground at the nominal stance (m)
        self.ready_height = nominal_height + float(p_ready_B[2])
        self.state = SEARCHING
        self.search_start: float | None = None
        self.last_seen_t: float | None = None
        self.last_bearing = 0.0
        self.height_offset = 0.0
        self.pitch = 0.0
        self.reach_shift = 0.0
        #: the target's heading (rad), the latest the layout measured
        self.target_heading = 0.0
        #: where the target was last seen, world frame (m), (3,): the estimated camera position plus
        #: the track's relative position at the last frame with features; None before the first
        self.last_seen_world: np.ndarray | None = None
        #: the search's walk back has ended (reached, or timed out) in the present search
        self._returned = False
        #: when the present search's scan began (s), and its sense of turning (+1 left, -1 right)
        self._scan_start: float | None = None
        self._scan_direction = 1.0
        self._look_time = 0.0

    # ----------------------------------------------------------------------------- geometry
    def _target_in_body(self, R_I_B: np.ndarray) -> np.ndarray:
        """The track's grasp point in the body frame (3,) (m), heading-only rotation."""
        return yaw_only(R_I_B).T @ self.ibvs.track.position + self.t_B_c

    def _bearing(self, p_B: np.ndarray) -> float:
        """Bearing (rad) of the body-frame point from the arm base, about z (positive: to the left)."""
        return math.atan2(p_B[1] - self.t_B_S[1], p_B[0] - self.t_B_S[0])

    # ----------------------------------------------------------------------------- commands
    def _limit(self, v_world: np.ndarray, yaw_rate: float, R_I_B: np.ndarray) -> tuple[np.ndarray, float]:
        """Clip the planar velocity in the body frame and the yaw rate to the robot's limits."""
        c = self.config
        Rz = yaw_only(R_I_B)
        vx, vy, _ = Rz.T @ v_world
        v_body = np.array([min(max(vx, -c.max_backward), c.max_forward), min(max(vy, -c.max_lateral), c.max_lateral),
                           0.0])
        return Rz @ v_body, min(max(yaw_rate, -c.max_yaw_rate), c.max_yaw_rate)

    def _follow(self) -> np.ndarray:
        """World velocity (3,) (m/s) that carries the camera to the stand-off in front of the track: the
        target's own velocity plus ``approach_gain`` times the remaining planar distance."""
        standoff = np.array([self.standoff_B[0] + self.reach_shift, self.standoff_B[1], 0.0])
        gap = self.ibvs.track.position - rot_z(self.target_heading) @ standoff
        v = self.config.approach_gain * gap + self.ibvs.track.velocity
        return np.array([v[0], v[1], 0.0])

    def scan_pitches(self) -> tuple[float, ...]:
        """The body pitches (rad; ZYX, positive nose down) of the scan's successive turns: level, nose
        up, nose down (module docstring)."""
        c = self.config
        return (0.0, -c.max_pitch, c.max_pitch_down)

    def _slew_posture(self, dt: float, target_height: float | None, scan_pitch: float | None) -> None:
        """Move the posture toward the target's height (or the scan's pitch) within the slew limits."""
        c = self.config
        want_h, want_p = 0.0, 0.0
        if scan_pitch is not None:
            want_p = scan_pitch
        elif target_height is not None:
            dz = target_height - self.ready_height
            want_h = min(max(c.height_gain * dz, c.height_range[0]), c.height_range[1])
            want_p = min(max(-c.pitch_gain * dz, -c.max_pitch), c.max_pitch_down)
            want_s = min(max(c.reach_gain * dz, 0.0), c.max_reach_shift)
            step_s = c.posture_rate * dt
            self.reach_shift += min(max(want_s - self.reach_shift, -step_s), step_s)
        step_h, step_p = c.posture_rate * dt, c.pitch_rate * dt
        self.height_offset += min(max(want_h - self.height_offset, -step_h), step_h)
        self.pitch += min(max(want_p - self.pitch, -step_p), step_p)

    # ----------------------------------------------------------------------------- the machine
    def step(self, t: float, dt: float, pixels: np.ndarray | None, base: BaseState, q_arm: np.ndarray,
             grasping: bool = False, exposed_at: float | None = None) -> IbvsOutput:
        """One 30 Hz update: the servo's output with the behaviour's commands, state and posture
        (``exposed_at``: when the frame of ``pixels`` was exposed, ``IbvsController.step``)."""
        out = self.ibvs.step(t, dt, pixels, base, q_arm, reference_pitch=self.pitch, ready_shift=self.reach_shift,
                             exposed_at=exposed_at)
        R = base.R_I_B
        seen = not out.lost and not out.coasting
        have_track, p_B = self._observe(t, seen, R)
        self.state = self._next_state(t, out.lost, grasping, have_track)
        camera_world = self._remember(t, seen, base)
        search = self._search(t, R, camera_world) if self.state == SEARCHING else None
        self._slew_posture(dt, self._target_height(have_track, base), None if search is None else search[2])
        cmd = self._command(out.command, q_arm, search, self._yaw_rate(R, p_B), R)
        v_hat = self.ibvs.track.velocity if have_track else out.v_T_hat_world
        if self.ibvs.observer is not None:
            v_hat = out.v_T_hat_world
        return dataclasses.replace(out, command=cmd, state=self.state, posture=(self.height_offset, self.pitch),
                                   v_T_hat_world=v_hat)

    def _observe(self, t: float, seen: bool, R_I_B: np.ndarray) -> tuple[bool, np.ndarray | None]:
        """``(have_track, target in the body (3,) or None)`` of this tick; a seen target renews
        ``last_seen_t`` and the bearing."""
        if seen:
            self.last_seen_t = t
        have_track = self.ibvs.track.initialized and self.last_seen_t is not None
        p_B = self._target_in_body(R_I_B) if have_track else None
        if p_B is not None:
            self.last_bearing = self._bearing(p_B)
        return have_track, p_B

    def _next_state(self, t: float, lost: bool, grasping: bool, have_track: bool) -> int:
        """The behaviour after this tick (module docstring): lost or searching without a detection,
        grasping on request, else tracking near and ahead, approaching otherwise (with hysteresis)."""
        c = self.config
        if lost:
            recent = have_track and t - self.last_seen_t <= c.predict_time
            return LOST if recent else SEARCHING
        if grasping:
            return GRASPING
        track = self.ibvs.track
        range_h = float(np.hypot(*track.position[:2]))
        bearing = abs(self.last_bearing)
        if self.state == TRACKING:
            leave = range_h > c.approach_range or bearing > 2.0 * c.track_bearing
            return APPROACHING if leave else TRACKING
        near = range_h <= c.track_range and bearing <= c.track_bearing
        return TRACKING if near else APPROACHING

    def _remember(self, t: float, seen: bool, base: BaseState) -> np.ndarray | None:
        """The search's clock (reset outside a search, started at its first tick) and the world
        point where the target was last seen; returns the camera's world position (3,) or None."""
        if self.state != SEARCHING:
            self.search_start, self._scan_start, self._returned = None, None, False
        elif self.search_start is None:
            self.search_start = t
        R = base.R_I_B
        camera_world = None if base.p_B is None else np.asarray(base.p_B, float) + R @ self.t_B_c
        if seen and camera_world is not None and self.ibvs.track.initialized:
            self.last_seen_world = camera_world + self.ibvs.track.position
        return camera_world

    def _target_height(self, have_track: bool, base: BaseState) -> float | None:
        """The tracked target's height above the ground (m), or None when there is none to keep in view."""
        if not (have_track and base.p_B is not None and self.state != SEARCHING):
            return None
        camera_height = float(base.p_B[2] + (base.R_I_B @ self.t_B_c)[2])
        return camera_height + float(self.ibvs.track.position[2])

    def _yaw_rate(self, R_I_B: np.ndarray, p_B: np.ndarray | None) -> float:
        """Turn toward the target's bearing; near it (tracking, grasping) to the board's heading."""
        c = self.config
        yaw_rate = c.yaw_gain * self.last_bearing if p_B is not None else 0.0
        heading = self.ibvs.target_heading
        if heading is not None:
            self.target_heading = heading
        if self.state in (TRACKING, GRASPING) and heading is not None:
            # near the target, face it: the virtual points (fixed to the arm base) then have the
            # board's attitude, and the gripper meets the object square on
            yaw = yaw_of(R_I_B)
            yaw_rate = c.yaw_gain * ((heading - yaw + math.pi) % (2 * math.pi) - math.pi)
        return yaw_rate

    def _command(self, cmd: ReferenceCommand, q_arm: np.ndarray, search, yaw_rate: float,
                 R_I_B: np.ndarray) -> ReferenceCommand:
        """The state's command: the search's or the follow's walk with the arm back at ready, or the
        paper's law (tracking, grasping); limited in speed and yaw rate."""
        dof = len(q_arm)
        if self.state == SEARCHING:
            v, yaw_rate, _ = search
            cmd = ReferenceCommand(v, np.zeros(3), self._ready(q_arm), False)
        elif self.state in (LOST, APPROACHING):
            v = self._follow()
            cmd = ReferenceCommand(v, np.zeros(3), self._ready(q_arm) if dof else np.zeros(0), False)
        v_B, yaw_rate = self._limit(cmd.v_B, yaw_rate, R_I_B)
        return ReferenceCommand(v_B, np.array([0.0, 0.0, yaw_rate]), cmd.q_arm_dot, cmd.arm_active)

    def _search(self, t: float, R_I_B: np.ndarray, camera_world: np.ndarray | None
                ) -> tuple[np.ndarray, float, float | None]:
        """The search's ``(world velocity (3,) (m/s), yaw rate (rad/s), scan pitch (rad) or None)``:
        the walk back to the last-seen position, then the scan (module docstring)."""
        c = self.config
        p_B = None
        if self.last_seen_world is not None and camera_world is not None:
            # the remembered point in the body frame (heading only), as _target_in_body
            p_B = yaw_only(R_I_B).T @ (self.last_seen_world - camera_world) + self.t_B_c
            self.last_bearing = self._bearing(p_B)
        if not self._returned and p_B is not None and t - self.search_start < c.return_timeout:
            # to where the whole layout was in view: track_range from the point, on the line of sight
            gap = self.last_seen_world - camera_world
            gap[2] = 0.0
            d = float(np.hypot(gap[0], gap[1]))
            gap *= 1.0 - c.track_range / max(d, 1e-9)
            facing = abs(self.last_bearing) <= 0.5 * c.track_bearing
            if float(np.hypot(gap[0], gap[1])) > c.return_tolerance or not facing:
                return c.approach_gain * gap, c.yaw_gain * self.last_bearing, None
        if not self._returned:
            # the turn's sense is fixed at the scan's start: toward the side the point lies on
            self._returned, self._scan_start = True, t
            self._scan_direction = 1.0 if self.last_bearing >= 0 else -1.0
            self._look_time = c.search_look_time if self.last_seen_world is None else 0.0
        levels = self.scan_pitches()
        since = t - self._scan_start
        if since < self._look_time:  # look up, then down, before turning
            return np.zeros(3), 0.0, levels[1] if since < 0.5 * self._look_time else levels[2]
        turn = int((since - self._look_time) * c.search_yaw_rate / (2.0 * math.pi))
        return np.zeros(3), self._scan_direction * c.search_yaw_rate, levels[turn % len(levels)]

    def _ready(self, q_arm: np.ndarray) -> np.ndarray:
        """Arm joint rates (dof,) (rad/s) back to the ready pose: the reference law's idle arm."""
        return self.ibvs.law.arm_velocity(None, None, np.asarray(q_arm, dtype=float), self.ibvs.q_ready, False)
