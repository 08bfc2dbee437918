"""The margin governor: slow down before the margin is gone (a watchdog below the safe stop).

A fall starts as a foot that slips, a body that tilts or a leg at its torque limit; the safe stop
(``sim.runner``) acts only once the tilt is past recovery.  The governor measures the three margins
at each MPC tick from what the controller already has (never the simulator):

* slip ``s``: the largest planar speed of a loaded stance foot over the ground,
  ``|v_xy - v_i,xy|`` with ``v_i`` the base velocity that foot's leg kinematics imply (the
  estimator's measurement rows, ``estimator.LinearKalmanEstimator.measurement``) — zero for a foot
  that rolls without slipping;
* tilt ``theta = max(|roll|, |pitch|)`` of the estimate, less the pitch the posture commands;
* torque ``tau = max_j |tau_j| / tau_max`` of the last leg torques (stance and swing);

A slip must persist: the slip the governor reacts to is the least of the last ``slip_persistence``
s of readings (an erosion filter), then low-passed.  A foot that lands while the body is still
changing speed or height reads up to 1.3 m/s for the one or two ticks of its impact, decaying
within 30 ms (measured in a realistic-sensing tracking run, ``docs/realistic.md``); the low-pass
alone let each such touchdown slow the robot to half its command, every step.  A slip that ends in
a fall lasts a stance or more, so waiting ``slip_persistence`` costs it nothing.

The governor scales the commanded planar velocity and yaw rate by::

    k = max(min_scale, 1 - max(r(s; slip), r(theta; tilt), r(tau; torque)))
    r(x; (start, stop)) = clip((x - start) / (stop - start), 0, 1)

``k`` drops at once and recovers at ``recovery_rate`` per second, so a robot that slips slows for a
while rather than re-accelerating into the same slip.  Slip and torque are low-passed over
``window`` s (a touchdown's transient is neither a slip nor a saturation).  Measured in a trot at
1 m/s with the arm ready (``bench locomotion-realistic``, docs/realistic.md): slip below 0.02 m/s, tilt below 0.03
rad, torque up to 0.9 of the peak — the ramps start above those.  The leg-kinematics slip sees a
foot that slides against the others; a body sliding on all its feet at once is not seen by the
legs (the estimator believes them), only its consequences, tilt and torque.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from quadtrack.errors import ConfigError, require


@dataclass(frozen=True)
class MarginConfig:
    """Attributes:
        enabled: apply the governor (``False``: the ablation that trots at whatever is commanded).
        slip: (start, stop) stance-foot slip speed (m/s) over which the command is scaled down.
        tilt: (start, stop) tilt beyond the commanded pitch (rad); the safe stop latches at 0.7 rad.
        torque: (start, stop) fraction of the peak leg torque.
        min_scale: least command scale.
        recovery_rate: rate (1/s) at which the scale returns toward 1.
        window: time constant (s) of the slip's and the torque's low-pass filter.
        slip_persistence: least duration (s) of a slip: the slip used is the least reading over the
            last ``slip_persistence`` s (0: every reading).
    """

    enabled: bool = True
    slip: tuple[float, float] = (0.15, 0.4)
    tilt: tuple[float, float] = (0.2, 0.45)
    torque: tuple[float, float] = (0.95, 1.1)
    min_scale: float = 0.2
    recovery_rate: float = 0.5
    window: float = 0.05
    slip_persistence: float = 0.05

    def __post_init__(self) -> None:
        for name in ("slip", "tilt", "torque"):
            r = tuple(float(v) for v in getattr(self, name))
            object.__setattr__(self, name, r)  # a pair read back from JSON arrives as a list
            require(len(r) == 2 and all(math.isfinite(v) for v in r) and 0 <= r[0] < r[1], ConfigError,
                    f"margin {name} must be (start, stop) with 0 <= start < stop, got {r}")
        require(0 < self.min_scale <= 1, ConfigError, f"margin min_scale must be in (0, 1], got {self.min_scale}")
        require(self.recovery_rate > 0 and self.window > 0, ConfigError,
                "margin recovery_rate and window must be > 0")
        require(math.isfinite(self.slip_persistence) and self.slip_persistence >= 0, ConfigError,
                f"margin slip_persistence must be a duration >= 0 s, got {self.slip_persistence}")


def _ramp(x: float, bounds: tuple[float, float]) -> float:
    start, stop = bounds
    return min(max((x - start) / (stop - start), 0.0), 1.0)


class MarginGovernor:
    """The command scale ``k`` (module docstring).  After :meth:`update`: ``scale``, and the margins
    it saw, ``slip`` (m/s, filtered), ``tilt`` (rad), ``torque`` (fraction)."""

    def __init__(self, config: MarginConfig | None = None) -> None:
        self.config = config or MarginConfig()
        self.scale = 1.0
        self.slip = self.tilt = self.torque = 0.0
        self._t: float | None = None
        self._slips: deque[tuple[float, float]] = deque()

    def _persistent_slip(self, t: float, slip: float) -> float:
        """The least slip reading (m/s) over the last ``slip_persistence`` s, this one included."""
        self._slips.append((t, slip))
        while self._slips[0][0] < t - self.config.slip_persistence - 1e-9:
            self._slips.popleft()
        return min(s for _, s in self._slips)

    def update(self, t: float, slip: float, tilt: float, torque: float) -> float:
        """The scale at ``t`` (s) from the stance-foot slip (m/s), tilt (rad) and torque fraction."""
        c = self.config
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        a = 1.0 - math.exp(-dt / c.window) if dt > 0 else 1.0
        self.slip += a * (self._persistent_slip(t, slip) - self.slip)
        self.torque += a * (torque - self.torque)
        self.tilt = tilt
        if not c.enabled:
            return 1.0
        want = max(c.min_scale, 1.0 - max(_ramp(self.slip, c.slip), _ramp(tilt, c.tilt), _ramp(self.torque, c.torque)))
        self.scale = want if want < self.scale else min(want, self.scale + c.recovery_rate * dt)
        return self.scale
