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
    g = MarginGovernor(MarginConfig(window=1e-6))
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


def test_a_one_tick_torque_spike_is_filtered_and_disabled_means_no_scaling():
    g = MarginGovernor()
    g.update(0.0, 0.0, 0.0, 0.0)
    assert g.update(0.0025, 0.0, 0.0, 1.2) > 0.9  # one 400 Hz tick at 120 %: a touchdown, not saturation
    off = MarginGovernor(MarginConfig(enabled=False))
    assert off.update(0.0, 1.0, 1.0, 2.0) == 1.0


def test_bad_ramps_are_refused():
    with pytest.raises(ConfigError, match="margin tilt"):
        MarginConfig(tilt=(0.5, 0.2))
