"""The margin governor (locomotion.margin): slows as slip, tilt or torque use the margin, recovers slowly."""

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.locomotion.margin import MarginConfig, MarginGovernor


def test_no_slowdown_within_the_margin_and_the_ramps_in_between():
    g = MarginGovernor()
    assert g.update(0.0, slip=0.02, tilt=0.03, torque=0.9) == 1.0  # a normal 1 m/s trot (measured)
    c = g.config
    g = MarginGovernor()
    mid_tilt = 0.5 * (c.tilt[0] + c.tilt[1])
    assert g.update(0.0, 0.0, mid_tilt, 0.0) == pytest.approx(0.5)
    g = MarginGovernor()
    assert g.update(0.0, 0.0, 1.0, 0.0) == c.min_scale  # past the ramp: the least scale, never zero


def test_the_scale_drops_at_once_and_recovers_at_its_rate():
    g = MarginGovernor(MarginConfig(window=1e-6, slip_persistence=0.0))
    t, scales = 0.0, []
    for k in range(300):
        t = k * 0.01
        slip = 1.0 if 0.5 <= t < 0.6 else 0.0
        scales.append(g.update(t, slip, 0.0, 0.0))
    s = np.array(scales)
    assert s[49] == 1.0 and s[50] == g.config.min_scale
    rate = g.config.recovery_rate
    # after the last slipping tick (0.59 s) it climbs at recovery_rate per second, back to 1 after
    # (1 - min_scale) / rate
    assert s[80] == pytest.approx(g.config.min_scale + rate * (0.80 - 0.59), abs=1e-9)
    back = 0.59 + (1 - g.config.min_scale) / rate
    assert s[int(back * 100) - 1] < 1.0 and s[int(back * 100) + 1] == 1.0


def test_a_touchdown_transient_is_not_a_slip_but_a_sustained_slip_is():
    """The readings of a foot landing in a tracking run (realistic sensing, MPC ticks of 10 ms: no foot
    trusted for 30 ms, then 1.34, 0.53, 0.15, 0.04 m/s) leave the command alone; the same peak held
    for 0.1 s slows the robot once it has lasted ``slip_persistence``."""
    c = MarginConfig()
    touchdown = [0.01] * 10 + [0.0] * 3 + [1.34, 0.53, 0.15, 0.04] + [0.01] * 14
    g = MarginGovernor(c)
    for period in range(3):  # three steps in a row
        for k, slip in enumerate(touchdown):
            assert g.update((period * len(touchdown) + k) * 0.01, slip, 0.0, 0.0) == 1.0
    g = MarginGovernor(c)
    sustained = [0.01] * 10 + [1.34] * 10
    scales = [g.update(k * 0.01, slip, 0.0, 0.0) for k, slip in enumerate(sustained)]
    onset = 10 + round(c.slip_persistence / 0.01)  # the first tick whose whole window slips
    assert all(s == 1.0 for s in scales[:onset])
    assert scales[onset] < 1.0 and scales[-1] < 0.3
    with pytest.raises(ConfigError, match="slip_persistence"):
        MarginConfig(slip_persistence=-0.01)


def test_a_one_tick_torque_spike_is_filtered_and_disabled_means_no_scaling():
    g = MarginGovernor()
    g.update(0.0, 0.0, 0.0, 0.0)
    assert g.update(0.0025, 0.0, 0.0, 1.2) > 0.9  # one 400 Hz tick at 120 %: a touchdown, not saturation
    off = MarginGovernor(MarginConfig(enabled=False))
    assert off.update(0.0, 1.0, 1.0, 2.0) == 1.0


def test_bad_ramps_are_refused():
    with pytest.raises(ConfigError, match="margin tilt"):
        MarginConfig(tilt=(0.5, 0.2))
