"""Kalman observer of the target's motion from image fixes (``--observer kalman``, beyond the paper).

The super-twisting observer (eq:STO) sees the target only through the centroid ``h_o``, whose
sensitivity to the target's depth is weak, and it substitutes ``L_t`` for the unknown ``L_o``; its
estimate along the optical axis lags by seconds.  This observer uses the range that the feature
layout gives (``servo.target_geometry``) and filters the target's relative position with a
constant-acceleration model driven by the camera's own velocity::

    p_dot = v_T - v_c          p: grasp point minus camera centre, world axes (m)
    v_T_dot = a_T              v_T: target velocity, world frame (m/s)
    a_T_dot = w                a_T: target acceleration (m/s^2); w: white jerk, density q_jerk

``v_c`` is the camera's world velocity from the base estimator, so the robot's own motion is never
taken for the target's.  The measurement is the fix ``p_rel`` with a covariance elongated along the
ray: lateral noise ``sigma_angle d``, range noise ``sigma_angle d^2 / h`` (``h`` the layout's
vertical extent), the error of a range from a small angle.  Fixes whose Mahalanobis distance
exceeds ``gate`` are rejected as outliers; after ``max_rejections`` in a row the filter restarts.

While the target is out of view :meth:`predict` carries the estimate forward; its acceleration
decays with time constant ``accel_decay`` so that a prediction does not run away.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.servo.target_geometry import TargetFix


@dataclass(frozen=True)
class KalmanObserverConfig:
    """Noise model of the target Kalman observer.

    Attributes:
        q_jerk: spectral density of the target's jerk (m^2/s^5).
        q_camera_velocity: spectral density (m^2/s) of the error of the camera's estimated velocity.
        sigma_angle: angular noise of one feature's ray (rad).
        accel_decay: time constant (s) of the acceleration's decay during a prediction.
        gate: Mahalanobis distance squared beyond which a fix is an outlier (chi^2, 3 dof).
        max_rejections: consecutive rejected fixes after which the filter restarts from the fix.
        initial_speed: standard deviation (m/s) of the target's velocity at a (re)start.
        initial_accel: standard deviation (m/s^2) of its acceleration at a (re)start.
    """

    q_jerk: float = 0.3
    q_camera_velocity: float = 4e-4
    sigma_angle: float = 1.5e-3
    accel_decay: float = 1.0
    gate: float = 25.0
    max_rejections: int = 5
    initial_speed: float = 0.6
    initial_accel: float = 0.3

    def __post_init__(self) -> None:
        for name in ("q_jerk", "q_camera_velocity", "sigma_angle", "accel_decay", "gate", "initial_speed",
                     "initial_accel"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"kalman observer {name} must be > 0, got {getattr(self, name)}")
        if self.max_rejections < 1:
            raise ConfigError(f"kalman observer max_rejections must be >= 1, got {self.max_rejections}")


@functools.lru_cache(maxsize=64)
def _transition(dt: float, q_jerk: float, q_camera_velocity: float) -> tuple[np.ndarray, np.ndarray]:
    """``F = kron(f, I3)`` and ``Q = kron(q_a, I3)`` (9, 9) of the per-axis constant-acceleration model
    over ``dt`` s, with jerk noise ``q_jerk`` (m^2/s^5) and the camera velocity's noise on the position
    (computed once per step length: the servo's rate is fixed; read-only arrays)."""
    f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    qa = q_jerk * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                            [dt**3 / 6, dt**2 / 2, dt]])
    qa[0, 0] += q_camera_velocity * dt
    I3 = np.eye(3)
    F, Q = np.kron(f, I3), np.kron(qa, I3)
    F.flags.writeable = Q.flags.writeable = False
    return F, Q


_I3, _I9 = np.eye(3), np.eye(9)
_I3.flags.writeable = _I9.flags.writeable = False


@functools.lru_cache(maxsize=64)
def _measurement_matrix(age: float) -> np.ndarray:
    """``H = [I, -age I, age^2/2 I]`` (3, 9) of a fix exposed ``age`` s ago (read-only; the ages a
    camera's fixed latency gives repeat)."""
    H = np.hstack([_I3, -age * _I3, 0.5 * age * age * _I3])
    H.flags.writeable = False
    return H


class TargetKalmanObserver:
    """State ``x = (p, v_T, a_T)`` (9,) and covariance ``P`` (9, 9); see the module docstring."""

    name = "kalman"

    def __init__(self, config: KalmanObserverConfig | None = None, layout_height: float = 0.2):
        self.config = config or KalmanObserverConfig()
        if not layout_height > 0:
            raise ConfigError(f"feature layout vertical extent must be > 0 m, got {layout_height}")
        self.layout_height = float(layout_height)
        self.x = np.zeros(9)
        self.P = np.eye(9)
        self.initialized = False
        self.rejections = 0

    # ----------------------------------------------------------------------------- model
    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``F`` (9, 9) and ``Q`` (9, 9) of one step of ``dt`` s (per-axis constant acceleration)."""
        return _transition(float(dt), float(self.config.q_jerk), float(self.config.q_camera_velocity))

    def _measurement_covariance(self, fix: TargetFix) -> np.ndarray:
        x, y, z = fix.p_rel.tolist()
        d = max(math.sqrt(x * x + y * y + z * z), 0.05)
        s = self.config.sigma_angle
        lateral, radial = (s * d) ** 2, (s * d * d / self.layout_height) ** 2
        return lateral * _I3 + (radial - lateral) * np.outer(fix.ray, fix.ray)

    # ----------------------------------------------------------------------------- interface
    def reset(self, fix: TargetFix) -> None:
        """Restart at the fix with the target at rest, its motion uncertain by the initial deviations."""
        c = self.config
        self.x = np.zeros(9)
        self.x[:3] = fix.p_rel
        self.P = np.zeros((9, 9))
        self.P[:3, :3] = self._measurement_covariance(fix)
        self.P[3:6, 3:6] = c.initial_speed**2 * np.eye(3)
        self.P[6:, 6:] = c.initial_accel**2 * np.eye(3)
        self.initialized = True
        self.rejections = 0

    def predict(self, dt: float, v_c_world: np.ndarray, decay: bool = False) -> None:
        """Carry the state ``dt`` s forward with the camera moving at ``v_c_world`` (3,) (m/s).
        ``decay`` (out of view) lets the acceleration relax toward zero."""
        F, Q = self._transition(dt)
        self.x = F @ self.x
        self.x[:3] -= np.asarray(v_c_world, dtype=float) * dt
        if decay:
            self.x[6:] *= math.exp(-dt / self.config.accel_decay)
        self.P = F @ self.P @ F.T + Q

    def correct(self, fix: TargetFix, age: float = 0.0) -> bool:
        """Fuse one fix; returns False when it was rejected as an outlier (the state is unchanged).

        A fix exposed ``age`` s ago (a camera's latency) is fused at its exposure: ``fix.p_rel`` must
        then be the grasp point relative to where the camera is *now* as seen at the exposure,
        ``p_rel(t_exp) + c(t_exp) - c(t_now)`` (``servo.exposure``), whose model is the target's
        motion run backwards, ``z = p - v_T age + a_T age^2 / 2``: ``H = [I, -age I, age^2/2 I]``
        (3, 9) (``age = 0``: the fix is the position)."""
        R = self._measurement_covariance(fix)
        H = _measurement_matrix(float(age))
        PHt = self.P @ H.T
        S = H @ PHt + R
        innovation = fix.p_rel - H @ self.x
        S_inv = np.linalg.inv(S)
        if float(innovation @ S_inv @ innovation) > self.config.gate:
            self.rejections += 1
            if self.rejections >= self.config.max_rejections:
                self.reset(fix)
                return True
            return False
        self.rejections = 0
        K = PHt @ S_inv
        self.x = self.x + K @ innovation
        IKH = _I9 - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T  # Joseph form: stays symmetric positive definite
        return True

    def update(self, fix: TargetFix, v_c_world: np.ndarray, dt: float) -> np.ndarray:
        """Predict ``dt`` s, fuse ``fix`` and return the target velocity estimate (3,) (m/s, world)."""
        if not self.initialized:
            self.reset(fix)
        else:
            self.predict(dt, v_c_world)
            self.correct(fix)
        return self.velocity

    @property
    def position(self) -> np.ndarray:
        """Estimated grasp point minus camera centre, world axes (3,) (m)."""
        return self.x[:3].copy()

    @property
    def velocity(self) -> np.ndarray:
        """Estimated target velocity, world frame (3,) (m/s)."""
        return self.x[3:6].copy()
