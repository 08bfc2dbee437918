"""The one definition of a fall (``sim.fall``): relative to the robot's height, on the ground truth, and the
same for ``walk`` and ``run``; safe stops are counted apart."""

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from quadtrack.errors import ConfigError  # noqa: E402
from quadtrack.experiments.run.config import RunConfig  # noqa: E402
from quadtrack.experiments.run.dynamic_run import run_dynamic  # noqa: E402
from quadtrack.experiments.run.scenarios import get_scenario  # noqa: E402
from quadtrack.experiments.run.walk_run import run_walk  # noqa: E402
from quadtrack.geometry import euler_zyx_to_matrix  # noqa: E402
from quadtrack.sim.fall import FallRule, body_up_z, ever_fallen, fallen  # noqa: E402
from quadtrack.sim.faults import FaultSpec  # noqa: E402
from quadtrack.sim.runner import Push  # noqa: E402


def test_four_tenths_of_the_standing_height():
    assert FallRule().min_height(0.40) == pytest.approx(0.16, abs=1e-12)


def test_the_height_limit_scales_with_the_robot():
    # measured on Menagerie's Go2 (0.32 m): slumped after a tilt stop at 0.12 m and 0.76 rad of roll (the old
    # fixed 0.15 m called it upright); crouched to 0.153 m and walking on at 0.28 rad of pitch: not a fall
    assert fallen(0.12, math.cos(0.76), 0.32)
    assert not fallen(0.153, math.cos(0.28), 0.32)
    assert not fallen(0.15, 1.0, 0.32) and fallen(0.15, 1.0, 0.40)  # 0.15 m: a crouch of one, a fall of the other
    assert not fallen(0.40 - 0.08, 1.0, 0.40)  # the behaviours' deepest crouch


def test_tilt_is_the_angle_of_the_body_z_axis_from_the_vertical():
    for roll, pitch in ((0.3, 0.2), (1.0, 0.4), (-0.2, 1.3), (1.57, 0.0)):
        R = euler_zyx_to_matrix(0.7, pitch, roll)
        assert body_up_z((roll, pitch, 0.7)) == pytest.approx(R[2, 2], abs=1e-12)
        tilt = math.acos(R[2, 2])
        assert fallen(0.40, R[2, 2], 0.40) == (tilt > FallRule().max_tilt)


def test_series_and_rule_checks():
    h = np.array([0.40, 0.39, 0.38])
    up = np.array([1.0, 0.9, 0.5])  # the last instant tipped 1.05 rad
    np.testing.assert_array_equal(fallen(h, up, 0.40), [False, False, True])
    assert ever_fallen(h, up, 0.40) and not ever_fallen(h[:2], up[:2], 0.40)
    assert not ever_fallen(h, up, 0.40, FallRule(max_tilt=1.1))
    for bad in ({"height_fraction": 0.0}, {"height_fraction": 1.0}, {"max_tilt": 0.0}, {"max_tilt": 3.2}):
        with pytest.raises(ConfigError, match="fall."):
            FallRule(**bad)


def test_a_walk_knocked_on_its_side_fell_and_its_safe_stop_is_counted_apart():
    # 3000 N sideways for 0.1 s throws the 0.40 m robot on its side (measured: roll 1.74 rad, base 0.10 m;
    # 1500 N it now survives, landing on its feet)
    runner, metrics, resolved = run_walk(0.0, 0.0, 0.0, 3.0, pushes=(Push((0.0, 3000.0, 0.0), 1.0, 0.1),))
    log = runner.log.arrays()
    assert metrics["fell"] is True
    assert "tilt" in metrics["safe_stop"]
    assert abs(log["true_rpy"][-1, 0]) > 1.3
    assert resolved["runner"]["fall"] == {"height_fraction": 0.4, "max_tilt": 0.75}
    _, calm, _ = run_walk(0.0, 0.0, 0.0, 1.5)
    assert calm["fell"] is False and calm["safe_stop"] == ""


def test_a_run_knocked_over_reports_fell():
    sc = get_scenario("line-0.3")
    push = FaultSpec(kind="push", start=1.0, duration=0.1, wrench=(0.0, 1500.0, 0.0, 0.0, 0.0, 0.0))
    config = RunConfig(scenario="line-0.3", duration=3.0, settle=1.0, target=sc.motion.to_dict(),
                       features="ground-truth", faults=(push,))
    _, _, outcome = run_dynamic(config)
    assert outcome.fell is True
    assert outcome.safe_stop is not None and outcome.safe_stop["cause"] == "tilt"
