"""The camera-rate visual servo: pixels -> sphere -> e -> observer -> reference law (30 Hz).

Data flow (ARCHITECTURE.md)::

    pixels -> s_oi -> h_o;   q_arm, R_I_B -> virtual camera -> h_t, L_t, A;   e = h_o - h_t
    h_o, Omega_c, v_c, L_t -> observer -> v_T^c;   e, v_T^c -> reference law -> v_B^d, q_arm_dot^d

The controller is a pure function of its measurements and its own state: image features, the
estimated base state and the arm encoders.  It never sees the target's depth or the simulator.

Beside the observer that feeds the law, the servo keeps a *target track*
(``servo.target_kalman``): the target's position relative to the camera from the feature layout's
range, filtered with the camera's own motion.  With ``observer="kalman"`` its velocity is the law's
feed-forward; with any observer it is what the behaviours (``servo.behaviours``) approach, follow
and predict.  It never changes the commands of the paper's observers.

A measurement without a usable feature set (no detection, too few points, NaN, points that do not
project) is first a *dropout*: for up to ``max_dropout`` s after the last good measurement the servo
coasts on its last command and keeps the observer's state (one missed frame must not restart the
velocity estimate).  After that it is a *lost target*: the commands are zero body velocity and zero
arm velocity, the observer restarts at the next valid measurement, and the output says so.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from quadtrack.errors import ConfigError, FeatureError
from quadtrack.geometry import rot_y, skew
from quadtrack.servo.exposure import CameraPose, CameraPoseHistory, carry_forward
from quadtrack.servo.reference_law import ReferenceCommand, ReferenceLaw, ReferenceLawConfig
from quadtrack.servo.states import LOST, TRACKING
from quadtrack.servo.super_twisting_observer import StoConfig, VelocityObserver, make_observer
from quadtrack.servo.target_geometry import TargetFix, layout_fix, point_distances
from quadtrack.servo.target_kalman import KalmanObserverConfig, TargetKalmanObserver
from quadtrack.servo.virtual_camera import VirtualCamera
from quadtrack.state import BaseState
from quadtrack.vision.camera import PinholeCamera
from quadtrack.vision.spherical_features import centroid


@dataclass(frozen=True)
class IbvsConfig:
    """Configuration of the visual servo.

    Attributes:
        observer: ``"sto"`` (the paper), ``"none"`` (the woSTO baseline) or ``"kalman"`` (the target
            track's velocity, ``servo.target_kalman``).
        sto: observer gains and discretisation.
        kalman: noise model of the target track.
        track_timeout: a track predicted for longer than this (s) without a fix restarts at the next.
        law: gains and limits of the reference law.
        warmup: time (s) during which the observer runs but the commands stay zero.
        max_dropout: how long (s) missing features are bridged by the last command before the
            target counts as lost (0 = lost at the first missing frame).
        virtual_camera: express ``h_t`` (and ``L_t``, ``A``) in the virtual camera ``C'`` (the paper,
            eq:visual_manipulator).  ``False`` is the *no virtual camera* ablation: the virtual points
            are taken as the real, trotting camera sees them (``R_C'_C = I``, the base's roll and pitch
            not removed); the law is otherwise the same.
        latency_compensation: read each frame with the camera's pose at its exposure and carry it
            forward to now (``servo.exposure``).  ``False`` is the ablation that reads a late frame
            as if it were current, and what a run with the paper's observers resolves to.
    """

    observer: str = "sto"
    sto: StoConfig = field(default_factory=StoConfig)
    kalman: KalmanObserverConfig = field(default_factory=KalmanObserverConfig)
    track_timeout: float = 3.0
    law: ReferenceLawConfig = field(default_factory=ReferenceLawConfig)
    warmup: float = 0.0
    max_dropout: float = 0.2
    virtual_camera: bool = True
    latency_compensation: bool = True

    def __post_init__(self) -> None:
        for name in ("virtual_camera", "latency_compensation"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"ibvs.{name} must be true or false, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class IbvsOutput:
    """One servo step.

    Attributes:
        command: body and arm velocity references.
        lost: the target was not usable at this step.
        reason: why it was lost ('' otherwise).
        e, h_o, h_t: visual error and centroids in the camera frame (3,) (NaN when lost).
        v_T_hat_c: observed target velocity in the camera frame (3,) (m/s).
        v_T_hat_world: the same in the world frame (3,) (m/s).
        L_t: interaction matrix of the virtual points (3, 3).
        coasting: the features were missing and the last command is held (a dropout, not a loss).
        state: the behaviour (an index into ``servo.behaviours.BEHAVIOURS``).
        posture: body height offset (m) and pitch (rad) the behaviours command (zero in the paper's law).
    """

    command: ReferenceCommand
    lost: bool
    reason: str
    e: np.ndarray
    h_o: np.ndarray
    h_t: np.ndarray
    v_T_hat_c: np.ndarray
    v_T_hat_world: np.ndarray
    L_t: np.ndarray
    coasting: bool = False
    state: int = TRACKING
    posture: tuple[float, float] = (0.0, 0.0)


class IbvsController:
    """Spherical IBVS with a super-twisting velocity observer (or without: woSTO, or the target track)."""

    def __init__(self, camera: PinholeCamera, virtual_camera: VirtualCamera, q_ready: np.ndarray,
                 config: IbvsConfig | None = None):
        self.config = config or IbvsConfig()
        self.camera = camera
        self.virtual = virtual_camera
        self.q_ready = np.asarray(q_ready, dtype=float)
        use_track = self.config.observer == "kalman"
        self.observer: VelocityObserver | None = None if use_track else make_observer(self.config.observer,
                                                                                      self.config.sto)
        offsets = virtual_camera.offsets
        self.track = TargetKalmanObserver(self.config.kalman, float(np.ptp(offsets[:, 2])))
        self.law = ReferenceLaw(self.config.law)
        self.n_points = len(virtual_camera.offsets)
        self._needs_reset = True
        self._last: IbvsOutput | None = None
        self._p_e_ready = virtual_camera.arm.forward(self.q_ready)[0]
        self._last_valid_t = -np.inf
        self._last_track_t: float | None = None
        #: the camera's estimated poses at the servo's ticks: where each frame was exposed from
        self.poses = CameraPoseHistory()
        #: the target frame's heading (rad) from the latest fix, or None
        self.target_heading: float | None = None

    def _lost(self, reason: str, dof: int) -> IbvsOutput:
        self._needs_reset = True
        self._last = None
        self.law.reset()
        nan3 = np.full(3, np.nan)
        cmd = ReferenceCommand(v_B=np.zeros(3), omega_B=np.zeros(3), q_arm_dot=np.zeros(dof), arm_active=False)
        v_hat = self.track.velocity if self.config.observer == "kalman" and self.track.initialized else np.zeros(3)
        return IbvsOutput(cmd, True, reason, nan3, nan3, nan3, np.zeros(3), v_hat, np.full((3, 3), np.nan),
                          state=LOST)

    def target_centroid(self, pixels: np.ndarray | None) -> np.ndarray:
        """``h_o`` (3,) from detected pixels (m, 2); raises FeatureError if they are unusable."""
        return centroid(self.target_rays(pixels))

    def target_rays(self, pixels: np.ndarray | None) -> np.ndarray:
        """The detected points on the unit sphere, camera frame (m, 3); raises FeatureError if unusable."""
        if pixels is None:
            raise FeatureError("no detection")
        pixels = np.asarray(pixels, dtype=float)
        if pixels.ndim != 2 or pixels.shape != (self.n_points, 2):
            raise FeatureError(f"need all {self.n_points} feature points as (m, 2) pixels, got shape {pixels.shape}")
        return self.camera.pixels_to_sphere(pixels)

    def camera_motion(self, base: BaseState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R_I_C, omega_c, v_c_world)``: camera attitude (3, 3), angular velocity in C (3,) (rad/s)
        and the velocity of its centre in the world frame (3,) (m/s), from the base state."""
        R_B_C = self.virtual.R_B_C
        omega_c = R_B_C.T @ base.omega_B
        v_c_world = base.v_B + base.R_I_B @ (skew(base.omega_B) @ self.virtual.t_B_c)
        return base.R_I_B @ R_B_C, omega_c, v_c_world

    def _update_track(self, t: float, fix: TargetFix | None, v_c_world: np.ndarray, age: float = 0.0) -> None:
        """Predict the target track to ``t`` and fuse ``fix``, if any, exposed ``age`` s before ``t``
        (``servo.target_kalman``, ``servo.exposure``)."""
        dt = None if self._last_track_t is None else t - self._last_track_t
        self.target_heading = None if fix is None else fix.heading
        if fix is not None and (not self.track.initialized or dt is None
                                or t - self._last_valid_t > self.config.track_timeout):
            self.track.reset(fix)
        elif self.track.initialized and dt is not None:
            self.track.predict(dt, v_c_world, decay=fix is None)
            if fix is not None:
                self.track.correct(fix, age)
        self._last_track_t = t

    def _exposure_pose(self, t: float, exposed_at: float | None, now: CameraPose | None) -> CameraPose | None:
        """The camera's pose when the frame was exposed, or None when the frame is current (no latency)
        or its exposure is not in the history (the frame is then read as current)."""
        if now is None or exposed_at is None or not exposed_at < t - 1e-9 or not self.config.latency_compensation:
            return None
        return self.poses.at(exposed_at)

    def _measure(self, t: float, rays_exp: np.ndarray, then: CameraPose | None, now: CameraPose | None,
                 R_I_C: np.ndarray, v_c_world: np.ndarray) -> np.ndarray:
        """Update the track with the frame's rays (camera frame at the exposure) and return the rays
        carried forward to ``t`` (camera frame now) (m, 3) (``servo.exposure``)."""
        offsets = self.virtual.offsets
        if then is None:
            self._update_track(t, layout_fix(rays_exp @ R_I_C.T, offsets), v_c_world)
            return rays_exp
        rays_world = rays_exp @ then.R_I_C.T
        fix = layout_fix(rays_world, offsets)
        if fix is not None:  # seen from the exposure's camera centre, relative to the present one
            p_rel = fix.p_rel + then.position - now.position
            fix = fix._replace(p_rel=p_rel, range_h=float(np.hypot(p_rel[0], p_rel[1])),
                               ray=p_rel / max(float(np.linalg.norm(p_rel)), 1e-9))
        self._update_track(t, fix, v_c_world, age=t - then.t)
        distances = point_distances(rays_world, offsets)
        if distances is None:  # no range: the camera's turn alone is undone
            return rays_world @ now.R_I_C
        # the robot's own motion only: the target's is the track's (fused at the exposure) and the
        # law's feed-forward; carried with the track's velocity the features took on its noise
        # (a random-smooth trial: distance 0.039 m against 0.023 m without any compensation)
        return carry_forward(rays_exp, distances, then, now, np.zeros(3))

    def _virtual_attitude(self, R_I_B: np.ndarray, reference_pitch: float) -> np.ndarray:
        """The base attitude the virtual camera removes roll and pitch from (3, 3).

        The virtual camera levels the camera about the commanded attitude ``Rz(yaw) Ry(reference_pitch)``.
        Without it (``virtual_camera=False``) the measured attitude is taken to be the commanded one,
        ``Ry(reference_pitch)``: ``R_C'_C = I``, so ``Q'_ti = Q_ti``, the points in the real camera
        frame.  A commanded pitch still turns the arm-base offsets (the target stands upright; that
        is the layout, not the virtual camera)."""
        if self.config.virtual_camera:
            return R_I_B
        return rot_y(reference_pitch)

    def step(self, t: float, dt: float, pixels: np.ndarray | None, base: BaseState, q_arm: np.ndarray,
             reference_pitch: float = 0.0, ready_shift: float = 0.0, exposed_at: float | None = None) -> IbvsOutput:
        """One servo update at time ``t`` (s) after ``dt`` (s) since the last one.

        ``exposed_at`` (s) is when the frame of ``pixels`` was exposed (None: now).  A frame older than
        ``t`` is read with the camera's pose at its exposure and carried forward to ``t`` with the
        robot's estimated motion and the target track's velocity (``servo.exposure``); the base
        state must then carry its position (``base.p_B``).

        ``reference_pitch`` (rad) is the body pitch the behaviours command: the virtual camera removes
        the base's roll and pitch about that attitude (zero: the paper's level virtual camera).
        ``ready_shift`` (m) moves the position the arm centering returns the end effector to forward
        along the body's x axis, so that the body stands further back (a high target stays in view)."""
        q_arm = np.asarray(q_arm, dtype=float)
        R_I_C, omega_c, v_c_world = self.camera_motion(base)
        now = None
        if base.p_B is not None:
            now = CameraPose(t, np.asarray(base.p_B, float) + base.R_I_B @ self.virtual.t_B_c, R_I_C)
            self.poses.add(now.t, now.position, now.R_I_C)
        try:
            rays_c = self.target_rays(pixels)
        except FeatureError as exc:
            self._update_track(t, None, v_c_world)
            if self._last is not None and t - self._last_valid_t <= self.config.max_dropout:
                return dataclasses.replace(self._last, coasting=True, reason=str(exc))
            return self._lost(str(exc), len(q_arm))
        rays_c = self._measure(t, rays_c, self._exposure_pose(t, exposed_at, now), now, R_I_C, v_c_world)
        h_o = centroid(rays_c)
        vf = self.virtual.features(q_arm, self._virtual_attitude(base.R_I_B, reference_pitch), reference_pitch)
        e = h_o - vf.h_t
        v_c = R_I_C.T @ v_c_world
        if self._needs_reset:
            if self.observer is not None:
                self.observer.reset(h_o)
            self._needs_reset = False
        if self.observer is None:
            v_T_c = R_I_C.T @ self.track.velocity
        else:
            v_T_c = self.observer.update(h_o, omega_c, v_c, vf.L_t, dt)
        reach = float(np.linalg.norm(vf.p_e))
        ee_offset_B = self.virtual.arm.R_B_S @ (vf.p_e - self._p_e_ready)
        ee_offset_B[0] -= ready_shift
        cmd = self.law.compute(e, v_T_c, vf.L_t, vf.A, R_I_C, base.R_I_B, base.omega_B, self.virtual.t_B_c,
                               q_arm, self.q_ready, reach, ee_offset_B)
        if t < self.config.warmup:
            cmd = ReferenceCommand(np.zeros(3), np.zeros(3), np.zeros(len(q_arm)), False)
        self._last = IbvsOutput(cmd, False, "", e, h_o, vf.h_t, v_T_c, R_I_C @ v_T_c, vf.L_t)
        self._last_valid_t = t
        return self._last

