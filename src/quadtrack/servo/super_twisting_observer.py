"""Multivariable super-twisting observer of the target velocity (eq:STO), and the woSTO baseline.

Continuous form (paper, after Yang et al. 2022)::

    h_hat_dot = -[Omega_c]x h_o - L_t v_c + k1 phi1(e_o) e_o + L_t y
    y_dot     = k2 phi2(e_o) e_o
    phi1(e)   = k3 |e|^-p + k4
    phi2(e)   = (k3 (1 - p) |e|^-p + k4) phi1(e)
    e_o       = h_o - h_hat

``y`` (3,) estimates the target velocity ``v_T`` in the camera frame (m/s) without the target's
depth, under ``0 < L_o <= L_t``.

Discretisations (``StoConfig.discretization``):

* ``"explicit"``: forward Euler with the authors' order (``y`` first, then ``h_hat`` with the new
  ``y``); ``|e|^-p`` is floored at ``guard`` so that ``e_o -> 0`` cannot divide by zero.
* ``"semi_implicit"`` (default): the error-dependent gains are evaluated at the post-correction error
  ``e+``, which solves ``e+ = e - dt k1 phi1(|e+|) e+`` — the semi-implicit Euler scheme of the
  multivariable super-twisting algorithm (Yang et al. 2022).  ``e+`` is parallel to ``e`` and its norm
  is the root of a scalar increasing function, so the update is well defined for every ``e``,
  including ``e = 0``, and the correction can never overshoot the measurement.  That removes the
  numerical chattering of the explicit scheme at 30 Hz: ``quadtrack bench observer`` prints the
  steady-state ripple of both (docs/design.md has the figures).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.geometry import skew


@dataclass(frozen=True)
class StoConfig:
    """Gains of eq:STO (the paper's values by default) and the discretisation.

    Attributes:
        p: exponent, 0 < p <= 0.5.   k1, k2, k3, k4: positive gains.
        discretization: ``"semi_implicit"`` or ``"explicit"``.
        guard: floor (dimensionless) on ``|e_o|`` in ``|e_o|^-p`` for the explicit scheme.
    """

    p: float = 0.4
    k1: float = 10.0
    k2: float = 100.0
    k3: float = 0.05
    k4: float = 0.05
    discretization: Literal["semi_implicit", "explicit"] = "semi_implicit"
    guard: float = 1e-9

    def __post_init__(self) -> None:
        if not 0.0 < self.p <= 0.5:
            raise ConfigError(f"STO exponent p must satisfy 0 < p <= 0.5, got {self.p}")
        for name in ("k1", "k2", "k3", "k4", "guard"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"STO gain {name} must be > 0, got {getattr(self, name)}")
        if self.discretization not in ("semi_implicit", "explicit"):
            raise ConfigError(f"STO discretization must be 'semi_implicit' or 'explicit', got {self.discretization!r}")


class VelocityObserver:
    """Interface of a target-velocity observer working in the camera frame."""

    name = "abstract"

    def reset(self, h_o: np.ndarray) -> None:
        """Restart from the measurement ``h_o`` (3,) with a zero velocity estimate."""
        raise NotImplementedError

    def update(self, h_o: np.ndarray, omega_c: np.ndarray, v_c: np.ndarray, L_t: np.ndarray, dt: float) -> np.ndarray:
        """Take one measurement and return the velocity estimate ``v_T^c`` (3,) in m/s."""
        raise NotImplementedError


class SuperTwistingObserver(VelocityObserver):
    """eq:STO.  State: ``h_hat`` (3,) and ``y`` (3,) (m/s)."""

    name = "sto"

    def __init__(self, config: StoConfig | None = None):
        self.config = config or StoConfig()
        self.h_hat = np.zeros(3)
        self.y = np.zeros(3)
        self.initialized = False

    def reset(self, h_o: np.ndarray) -> None:
        self.h_hat = np.array(h_o, dtype=float)
        self.y = np.zeros(3)
        self.initialized = True

    def phi1(self, r: float) -> float:
        c = self.config
        return c.k3 * max(r, c.guard) ** (-c.p) + c.k4

    def phi2_times_r(self, r: float) -> float:
        """``phi2(r) r``, expanded so that it is finite (zero for p < 0.5) at r = 0."""
        c = self.config
        if r == 0.0:
            return c.k3**2 * (1 - c.p) if c.p == 0.5 else 0.0
        return (c.k3**2 * (1 - c.p) * r ** (1 - 2 * c.p) + c.k3 * c.k4 * (2 - c.p) * r ** (1 - c.p)
                + c.k4**2 * r)

    def post_correction_norm(self, r0: float, dt: float) -> float:
        """Root ``r`` of ``r (1 + dt k1 k4) + dt k1 k3 r^(1-p) = r0`` (safeguarded Newton)."""
        c = self.config
        if r0 <= 0.0:
            return 0.0
        a, b = 1.0 + dt * c.k1 * c.k4, dt * c.k1 * c.k3
        one_p = 1.0 - c.p
        lo, hi = 0.0, r0 / a  # f(lo) < 0 <= f(hi) because f is increasing and f(r0/a) >= 0
        r = hi
        for _ in range(60):
            f = a * r + b * r**one_p - r0
            if abs(f) <= 1e-14 * r0:
                break
            if f > 0:
                hi = r
            else:
                lo = r
            r_newton = r - f / (a + b * one_p * r ** (-c.p))
            r = r_newton if lo < r_newton < hi else 0.5 * (lo + hi)
        return r

    def update(self, h_o: np.ndarray, omega_c: np.ndarray, v_c: np.ndarray, L_t: np.ndarray, dt: float) -> np.ndarray:
        h_o = np.asarray(h_o, dtype=float)
        if not self.initialized:
            self.reset(h_o)
        c = self.config
        e = h_o - self.h_hat
        r = float(np.linalg.norm(e))
        direction = e / r if r > 0 else np.zeros(3)
        drift = -skew(omega_c) @ h_o - L_t @ np.asarray(v_c)
        if c.discretization == "explicit":
            correction = c.k1 * self.phi1(r) * e
            self.y = self.y + dt * c.k2 * self.phi2_times_r(max(r, c.guard)) * direction
            self.h_hat = self.h_hat + dt * (drift + correction + L_t @ self.y)
        else:
            r_plus = self.post_correction_norm(r, dt)
            e_plus = r_plus * direction
            self.y = self.y + dt * c.k2 * self.phi2_times_r(r_plus) * direction
            # h_hat moves by (e - e+) = dt k1 phi1(e+) e+ through the correction, then by the drift.
            self.h_hat = self.h_hat + (e - e_plus) + dt * (drift + L_t @ self.y)
        return self.y.copy()


class ZeroVelocityObserver(VelocityObserver):
    """The baseline "woSTO" (Zhong et al. 2020): no velocity estimate, ``v_T^c = 0``."""

    name = "none"

    def reset(self, h_o: np.ndarray) -> None:
        pass

    def update(self, h_o: np.ndarray, omega_c: np.ndarray, v_c: np.ndarray, L_t: np.ndarray, dt: float) -> np.ndarray:
        return np.zeros(3)


def make_observer(kind: str, config: StoConfig | None = None) -> VelocityObserver:
    """``"sto"`` -> :class:`SuperTwistingObserver`; ``"none"`` -> the woSTO baseline."""
    if kind == "sto":
        return SuperTwistingObserver(config)
    if kind == "none":
        return ZeroVelocityObserver()
    raise ConfigError(f"unknown observer {kind!r}; allowed: 'sto', 'none'")
