"""The motion families stay inside the envelope (finite differences of the written waypoints) and
cover it; draws are reproducible by seed and replay through the target format."""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtrack.experiments.campaigns import motion_families as mf
from quadtrack.sim.target_motion import motion_from_dict

SEEDS = st.integers(0, 2**32 - 1)


def finite_differences(waypoints: np.ndarray):
    """Velocity (n-1, 3), acceleration (n-2, 3) and horizontal path radius (n-2,) of the samples."""
    t, p = waypoints[:, 0], waypoints[:, 1:]
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    a = np.diff(v, axis=0) / np.diff(t)[1:, None]
    vm = 0.5 * (v[1:] + v[:-1])
    cross = np.abs(vm[:, 0] * a[:, 1] - vm[:, 1] * a[:, 0])
    speed = np.linalg.norm(vm[:, :2], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(cross > 0, speed**3 / cross, np.inf)
    return v, a, radius, speed


def range_bearing(p) -> tuple[float, float]:
    dx, dy = p[0] - mf.CAMERA_XY[0], p[1] - mf.CAMERA_XY[1]
    return math.hypot(dx, dy), math.degrees(math.atan2(dy, dx))


def assert_in_envelope(drawn: mf.DrawnMotion) -> None:
    w = np.array(drawn.spec["waypoints"])
    assert w[0, 0] == 0.0 and w[-1, 0] == pytest.approx(drawn.duration)
    np.testing.assert_allclose(np.diff(w[:, 0]), 1.0 / mf.SAMPLE_RATE, atol=1e-9)
    v, a, radius, speed = finite_differences(w)
    assert np.linalg.norm(v[:, :2], axis=1).max() <= mf.V_H_MAX + 1e-6
    assert np.abs(v[:, 2]).max() <= mf.V_Z_MAX + 1e-6
    assert np.linalg.norm(a, axis=1).max() <= mf.A_MAX
    assert np.linalg.norm(v[0]) <= mf.A_MAX / mf.SAMPLE_RATE  # starts from rest
    assert mf.Z_MIN <= w[:, 3].min() and w[:, 3].max() <= mf.Z_MAX
    # the radius where the target moves (below a few cm/s the radius of a 50 Hz difference is noise)
    moving = speed >= 0.05
    assert not moving.any() or radius[moving].min() >= mf.R_MIN
    for t0, t1 in drawn.spec.get("hidden", []):
        assert 0.0 <= t0 < t1 <= drawn.duration and t1 - t0 <= mf.HIDDEN_MAX
    r, bearing = range_bearing(w[0, 1:])
    if drawn.family == "out-of-view":
        assert abs(bearing) >= 55.0 - 1e-6 and 1.0 <= r <= 2.0
    else:
        assert mf.RANGE_MIN <= r <= mf.RANGE_MAX and abs(bearing) <= 30.0 + 1e-6
    if drawn.family == "far-start":
        assert r >= 2.0
    # the board faces the camera's start position (yaw 0 faces -x)
    assert drawn.spec.get("yaw", 0.0) == pytest.approx(math.radians(bearing), abs=1e-6)


@pytest.mark.parametrize("family", mf.FAMILIES)
@settings(max_examples=12, deadline=None)
@given(seed=SEEDS, index=st.integers(0, 10_000))
def test_every_family_stays_inside_the_envelope(family, seed, index):
    assert_in_envelope(mf.draw_motion(family, mf.trial_rng(seed, index)))


@settings(max_examples=12, deadline=None)
@given(seed=SEEDS, index=st.integers(0, 10_000))
def test_grasp_motions_stay_inside_the_envelope_at_up_to_0_3_mps(seed, index):
    drawn = mf.draw_grasp_motion(mf.trial_rng(seed, index))
    assert_in_envelope(drawn)
    v, *_ = finite_differences(np.array(drawn.spec["waypoints"]))
    assert np.linalg.norm(v, axis=1).max() <= 0.3 + 1e-6


@settings(max_examples=10, deadline=None)
@given(seed=SEEDS, index=st.integers(0, 10_000))
def test_draws_are_reproducible_and_replay_through_the_target_format(seed, index):
    family = mf.FAMILIES[index % len(mf.FAMILIES)]
    a = mf.draw_motion(family, mf.trial_rng(seed, index))
    b = mf.draw_motion(family, mf.trial_rng(seed, index))
    assert a.spec == b.spec
    motion = motion_from_dict(a.spec)
    w = np.array(a.spec["waypoints"])
    k = len(w) // 2
    np.testing.assert_allclose(motion.position(w[k, 0]), w[k, 1:])
    assert motion.to_dict() == a.spec | {"waypoints": w.tolist()}
    assert mf.draw_motion(family, mf.trial_rng(seed, index + 1)).spec != a.spec


@functools.cache
def draws(family: str, n: int = 30) -> tuple[np.ndarray, ...]:
    """``n`` draws of a family from seed 7, once per module (the tests only read them)."""
    return tuple(np.array(mf.draw_motion(family, mf.trial_rng(7, i)).spec["waypoints"]) for i in range(n))


def test_the_families_cover_the_envelope():
    """Across 30 draws each family reaches the edges it is there for."""
    def top_speed(w):
        return np.linalg.norm(finite_differences(w)[0][:, :2], axis=1).max()

    assert max(top_speed(w) for w in draws("line")) >= 0.55
    assert min(top_speed(w) for w in draws("line")) <= 0.2
    curves = draws("curve")
    tightest = min(np.min(np.where(finite_differences(w)[3] >= 0.05, finite_differences(w)[2], np.inf))
                   for w in curves)
    assert tightest <= 0.45
    # a full turn of the heading in some curve
    def turned(w):
        v = finite_differences(w)[0][:, :2]
        v = v[np.linalg.norm(v, axis=1) > 0.05]
        return np.ptp(np.unwrap(np.arctan2(v[:, 1], v[:, 0])))

    assert max(turned(w) for w in curves) >= 2 * math.pi
    # stop-and-go: stops (speed ~0 after moving) and reverses (velocity against its earlier self)
    for w in draws("stop-and-go", 10):
        v = finite_differences(w)[0][:, :2]
        fast = v[np.linalg.norm(v, axis=1) > 0.15]
        assert (fast @ fast[0] < 0).any()
    heights = [np.ptp(w[:, 3]) for w in draws("height-change")]
    assert max(heights) >= 0.45 and min(heights) >= 0.05
    assert max(np.abs(finite_differences(w)[0][:, 2]).max() for w in draws("height-change")) >= 0.09
    starts = [range_bearing(w[0, 1:]) for w in draws("far-start")]
    assert max(r for r, _ in starts) >= 2.9 and max(abs(b) for _, b in starts) >= 25.0
    behind = [abs(range_bearing(w[0, 1:])[1]) for w in draws("out-of-view")]
    assert max(behind) >= 150.0 and min(behind) <= 80.0
    heights0 = [w[0, 3] for f in mf.FAMILIES for w in draws(f, 6)]
    assert min(heights0) <= 0.3 and max(heights0) >= 0.8


def test_leave_and_return_hides_or_runs_out_of_the_view_and_back():
    hidden = sideways = 0
    for i in range(30):
        drawn = mf.draw_motion("leave-and-return", mf.trial_rng(3, i))
        w = np.array(drawn.spec["waypoints"])
        if "hidden" in drawn.spec:
            hidden += 1
            continue
        sideways += 1
        start = w[0, 1:3]
        out = np.linalg.norm(w[:, 1:3] - start, axis=1)
        # out to 1.5-2.2 m from where it stood, and back to within a few cm of it
        assert 1.45 <= out.max() <= 2.25
        assert out[-1] <= 0.05
        v, *_ = finite_differences(w)
        assert np.linalg.norm(v[:, :2], axis=1).max() >= 0.45
    assert hidden >= 5 and sideways >= 5


def test_sweep_trials_cycle_the_families_with_their_own_streams():
    a = [mf.motion_trial(0, i) for i in range(18)]
    assert [d.family for d in a] == list(mf.FAMILIES) * 2
    assert a[0].spec != a[9].spec
    assert mf.motion_trial(1, 0).spec != a[0].spec
    assert a[0].duration == mf.DURATIONS["line"] and a[7].duration == mf.DURATIONS["far-start"]
