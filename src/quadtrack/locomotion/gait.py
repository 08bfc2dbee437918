"""Phase-based periodic gait scheduler (trot by default).

Each leg ``i`` has a phase ``phi_i(t) = ((t - t_0) / T + o_i) mod 1`` in [0, 1) with period ``T`` (s)
and offset ``o_i``; it is in stance while ``phi_i < duty`` and swings for the rest of the cycle.
Stance progress is ``phi_i / duty`` and swing progress ``(phi_i - duty) / (1 - duty)``, both in [0, 1).

Leg order is ``robot.description.LEG_NAMES`` = (FR, FL, RR, RL); the trot pairs FR+RL and FL+RR.
A gait with ``duty = 1`` is standing (all feet always in stance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ConfigError, require
from quadtrack.jit import jit

Array = np.ndarray


@dataclass(frozen=True)
class GaitConfig:
    """Attributes:
        period: cycle time ``T`` (s).
        duty: stance fraction of the cycle, in (0, 1].
        offsets: phase offsets ``o_i`` of (FR, FL, RR, RL), in [0, 1).
    """

    period: float = 0.35
    duty: float = 0.5
    offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)

    def __post_init__(self) -> None:
        require(0.05 <= self.period <= 5.0, ConfigError,
                f"gait period must be in [0.05, 5] s, got {self.period}")
        require(0.0 < self.duty <= 1.0, ConfigError, f"gait duty must be in (0, 1], got {self.duty}")
        require(len(self.offsets) == 4 and all(0.0 <= o < 1.0 for o in self.offsets), ConfigError,
                f"gait offsets must be four values in [0, 1), got {self.offsets}")

    @property
    def stance_duration(self) -> float:
        return self.duty * self.period

    @property
    def swing_duration(self) -> float:
        return (1.0 - self.duty) * self.period


TROT = GaitConfig()
STAND = GaitConfig(period=1.0, duty=1.0, offsets=(0.0, 0.0, 0.0, 0.0))


class PhaseGait:
    """Periodic gait started at ``t0`` (s)."""

    def __init__(self, config: GaitConfig = TROT, t0: float = 0.0) -> None:
        self.config = config
        self.t0 = t0
        self._offsets = np.asarray(config.offsets, dtype=float)
        # the controller asks for the phase and stance of the same instant several times per physics
        # step (estimator, MPC staleness, torques, log): keep the last instant's, read-only
        self._t_last: float | None = None
        self._phase_last = np.zeros(4)
        self._contact_last = np.ones(4, dtype=bool)

    def _phase(self, t: float) -> Array:
        if t != self._t_last:
            # into the same two buffers every time: the views handed out are valid until the next query
            phase_and_contact(float(t), self.t0, self.config.period, self._offsets, self.config.duty,
                               self._phase_last, self._contact_last)
            self._t_last = t
        return self._phase_last

    def phase(self, t: float) -> Array:
        """Leg phases ``phi_i`` (4,) in [0, 1)."""
        return self._phase(t).copy()

    def contact(self, t: float) -> Array:
        """Scheduled stance flags (4,) bool."""
        self._phase(t)
        return self._contact_last.copy()

    def phase_view(self, t: float) -> Array:
        """``phase(t)`` without the copy: not to be modified, valid until the next query."""
        return self._phase(t)

    def contact_view(self, t: float) -> Array:
        """``contact(t)`` without the copy: not to be modified, valid until the next query."""
        self._phase(t)
        return self._contact_last

    def swing_progress(self, t: float) -> Array:
        """Swing progress (4,) in [0, 1) (0 for stance legs)."""
        if self.config.duty >= 1.0:
            return np.zeros(4)
        phi = self._phase(t)
        return np.where(phi >= self.config.duty, (phi - self.config.duty) / (1.0 - self.config.duty), 0.0)

    def stance_progress(self, t: float) -> Array:
        """Stance progress (4,) in [0, 1) (0 for swing legs)."""
        phi = self._phase(t)
        return np.where(phi < self.config.duty, phi / self.config.duty, 0.0)

    def time_to_touchdown(self, t: float) -> Array:
        """Time (s) until each swinging leg touches down (4,); 0 for stance legs."""
        return (1.0 - self.swing_progress(t)) * self.config.swing_duration * ~self.contact(t)

    def next_switch(self, t: float) -> float:
        """The first time after ``t`` (s) at which some leg's stance flag may change (a phase crosses
        ``duty`` or 1); ``inf`` for a standing gait.  Computed from the phases, so a caller checks the
        flags again there rather than trusting the float exactly."""
        if self.config.duty >= 1.0:
            return float("inf")
        return t + time_to_next_switch(self._phase(t), self.config.duty, self.config.period)

    def stance_trust(self, t: float, window: float) -> Array:
        """Per-leg trust (4,) in [0, 1] in a foot's contact: 0 in swing, ramping from 0 to 1 over the
        first and back to 0 over the last ``window`` fraction of the stance (1 when standing)."""
        if self.config.duty >= 1.0:
            return np.ones(4)
        return _stance_trust(self._phase(t), self._contact_last, self.config.duty, float(window))

    def next_touchdown(self, t: float) -> Array:
        """Time (s) until each leg's next touchdown (4,): a swinging leg finishes its swing, a stance
        leg first finishes its stance and swings once more; zeros when standing."""
        if self.config.duty >= 1.0:
            return np.zeros(4)
        return touchdown_times(self._phase(t), self._contact_last, self.config.duty, self.config.period)

    def contacts_at(self, times: Array) -> Array:
        """Scheduled stance flags (len(times), 4) bool at each of ``times`` (s), in one vectorised step."""
        times = np.asarray(times, float)
        if self.config.duty >= 1.0:
            return np.ones((times.size, 4), dtype=bool)
        return _contacts_at(times, self.t0, self.config.period, self._offsets, self.config.duty)

    def schedule(self, t: float, horizon: int, dt: float) -> Array:
        """Stance flags (horizon, 4) at ``t + k dt``, k = 0..horizon-1: the MPC's contact table
        (``contact_table``, as the controller's ``plan_inputs`` builds it)."""
        return contact_table(float(t), self.t0, self.config.period, self._offsets, self.config.duty, int(horizon),
                             float(dt))


@jit
def phase_and_contact(t, t0, period, offsets, duty, phase, contact):
    """Phases ``((t - t_0) / T + o_i) mod 1`` (4,) and stance flags ``phi_i < duty`` (all stance when
    ``duty >= 1``), written into ``phase`` and ``contact``; compiled: the torque loop asks at 500 Hz."""
    for i in range(4):
        phase[i] = ((t - t0) / period + offsets[i]) % 1.0
        contact[i] = duty >= 1.0 or phase[i] < duty


@jit
def time_to_next_switch(phase, duty, period):
    """Time (s) until the first phase crosses ``duty`` or 1 (``duty < 1``)."""
    to_boundary = 1.0
    for i in range(4):
        to_boundary = min(to_boundary, duty - phase[i] if phase[i] < duty else 1.0 - phase[i])
    return to_boundary * period


@jit
def _stance_trust(phase, contact, duty, window):
    trust = np.zeros(4)
    for i in range(4):
        if contact[i]:
            s = phase[i] / duty
            trust[i] = 1.0 if window == 0.0 else max(min(min(s, 1.0 - s) / window, 1.0), 0.0)
    return trust


@jit
def touchdown_times(phase, contact, duty, period):
    out = np.empty(4)
    stance_T, swing_T = duty * period, (1.0 - duty) * period
    for i in range(4):
        if contact[i]:
            out[i] = (1.0 - phase[i] / duty) * stance_T + swing_T
        else:
            out[i] = (1.0 - (phase[i] - duty) / (1.0 - duty)) * swing_T
    return out


@jit
def contact_table(t, t0, period, offsets, duty, horizon, dt):
    """Stance flags (horizon, 4) bool at ``t + k dt`` (s), k = 0..horizon-1 (all stance when
    ``duty >= 1``)."""
    if duty >= 1.0:
        return np.ones((horizon, 4), dtype=np.bool_)
    return _contacts_at(t + np.arange(horizon) * dt, t0, period, offsets, duty)


@jit
def _contacts_at(times, t0, period, offsets, duty):
    out = np.empty((times.shape[0], 4), dtype=np.bool_)
    for k in range(times.shape[0]):
        for i in range(4):
            out[k, i] = ((times[k] - t0) / period + offsets[i]) % 1.0 < duty
    return out
