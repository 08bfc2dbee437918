import json

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.experiments.run.scenarios import SCENARIOS, get_scenario
from quadtrack.sim.target_motion import load_motion, motion_from_dict


def test_constant_velocity_and_acceleration_cap():
    m = motion_from_dict({"start": [1, 0, 0.5], "segments": [
        {"duration": 2, "velocity": [0.3, 0, 0]},
        {"duration": 20, "acceleration": [0.1, 0, 0], "max_speed": 0.5}]})
    np.testing.assert_allclose(m.position(2.0), [1.6, 0, 0.5])
    np.testing.assert_allclose(m.velocity(3.0), [0.4, 0, 0])  # 0.3 carried over + 0.1 * 1 s
    np.testing.assert_allclose(m.velocity(10.0), [0.5, 0, 0])  # capped after 2 s of acceleration
    # position is the integral of velocity
    t = np.linspace(0, 25, 2501)
    v = np.array([m.velocity(x)[0] for x in t])
    integral = 1.0 + np.concatenate([[0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    np.testing.assert_allclose([m.position(x)[0] for x in t], integral, atol=1e-3)


def test_waypoints_interpolate_and_hold():
    m = motion_from_dict({"waypoints": [[0, 0, 0, 0], [2, 1, 0, 0], [4, 1, 1, 0]]})
    np.testing.assert_allclose(m.position(1.0), [0.5, 0, 0])
    np.testing.assert_allclose(m.velocity(3.0), [0, 0.5, 0])
    np.testing.assert_allclose(m.position(10.0), [1, 1, 0])
    np.testing.assert_allclose(m.velocity(10.0), [0, 0, 0])


def test_scenarios_match_the_paper():
    assert set(SCENARIOS) >= {"static", "line-0.3", "line-0.5", "accel-0.015", "accel-0.03", "s-curve",
                              "grasp-static", "grasp-0.1"}
    np.testing.assert_allclose(get_scenario("line-0.5").motion.velocity(7.0), [0.5, 0, 0])
    acc = get_scenario("accel-0.015").motion
    np.testing.assert_allclose(acc.velocity(10.0), [0.15, 0, 0])
    np.testing.assert_allclose(acc.velocity(30.0), [0.3, 0, 0])
    s = get_scenario("s-curve").motion
    vy = np.array([s.velocity(t)[1] for t in np.arange(0, 40, 0.1)])
    assert np.isclose(vy.max(), 0.1) and vy.min() >= 0 and np.isclose(s.velocity(30)[1], 0)
    assert all(np.isclose(s.velocity(t)[0], 0.1) for t in (1, 12, 30))
    with pytest.raises(ConfigError, match="known"):
        get_scenario("zigzag")


def test_round_trip_through_to_dict():
    for sc in SCENARIOS.values():
        again = motion_from_dict(sc.motion.to_dict())
        for t in (0.0, 3.3, 17.0):
            np.testing.assert_allclose(again.position(t), sc.motion.position(t))


def test_load_yaml_and_json(tmp_path):
    (tmp_path / "a.yaml").write_text("start: [1, 0, 0.5]\nsegments:\n  - {duration: 5, velocity: [0.2, 0, 0]}\n")
    (tmp_path / "b.json").write_text(json.dumps({"waypoints": [[0, 1, 0, 0.5], [5, 2, 0, 0.5]]}))
    for name in ("a.yaml", "b.json"):
        np.testing.assert_allclose(load_motion(tmp_path / name).position(5.0), [2.0, 0, 0.5])


@pytest.mark.parametrize("spec, match", [
    ({"segments": [{"duration": 1, "velocity": [0, 0, 0]}]}, "start"),
    ({"start": [0, 0], "segments": [{"duration": 1, "velocity": [0, 0, 0]}]}, "start"),
    ({"start": [0, 0, 0], "segments": [{"velocity": [0, 0, 0]}]}, "duration"),
    ({"start": [0, 0, 0], "segments": [{"duration": -1, "velocity": [0, 0, 0]}]}, "duration"),
    ({"start": [0, 0, 0], "segments": [{"duration": 1}]}, "velocity"),
    ({"start": [0, 0, 0], "segments": [{"duration": 1, "velocity": [0, 0, 0], "spin": 1}]}, "spin"),
    ({"start": [0, 0, 0], "segments": [{"duration": 1, "acceleration": [1, 0, 0], "max_speed": -1}]}, "max_speed"),
    ({"waypoints": [[0, 0, 0, 0], [0, 1, 0, 0]]}, "increasing"),
    ({"waypoints": [[0, 0, 0]]}, r"waypoints\[0\]"),
    ({"segments": [], "waypoints": []}, "exactly one"),
    ([1, 2, 3], "mapping"),
])
def test_malformed_specs_name_the_field(spec, match):
    with pytest.raises(ConfigError, match=match):
        motion_from_dict(spec)


def test_unreadable_or_invalid_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_motion(tmp_path / "missing.yaml")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_motion(tmp_path / "bad.json")


def _advance(seg, p, v, tau):
    """An oracle: ``tau`` s of segment ``seg`` from ``(p, v)``, integrated piece by piece (accelerate
    until the speed along ``a`` hits its cap, then coast)."""
    if seg.velocity is not None:
        vel = np.asarray(seg.velocity, dtype=float)
        return p + vel * tau, vel
    a = np.asarray(seg.acceleration, dtype=float)
    a_norm = float(np.linalg.norm(a))
    if a_norm == 0.0:
        return p + v * tau, v.copy()
    along = float(v @ (a / a_norm))
    cap = np.inf if seg.max_speed is None else seg.max_speed
    t_acc = min(tau, max(0.0, (cap - along) / a_norm))
    v_new = v + a * t_acc
    return p + v * t_acc + 0.5 * a * t_acc**2 + v_new * (tau - t_acc), v_new


def test_closed_form_position_equals_the_segment_integration():
    """position() and velocity() (one closed form per segment, for the 1 kHz simulator) against the
    segments integrated one after the other."""
    from quadtrack.sim.target_motion import Segment, SegmentMotion

    motion = SegmentMotion(np.array([1.0, 0.5, 0.6]), [
        Segment(2.0, velocity=(0.1, 0.0, 0.0)),
        Segment(15.0, acceleration=(0.03, 0.01, 0.0), max_speed=0.25),
        Segment(3.0, acceleration=(0.0, 0.0, 0.0)),
        Segment(4.0, acceleration=(-0.02, 0.0, 0.0)),
    ])
    starts, p, v = [0.0], [motion.start.copy()], [np.zeros(3)]
    for seg in motion.segments:
        p_end, v_end = _advance(seg, p[-1], v[-1], seg.duration)
        starts.append(starts[-1] + seg.duration)
        p.append(p_end)
        v.append(v_end)
    for t in np.linspace(-0.5, 30.0, 700):
        i = max(int(np.searchsorted(starts, t, side="right")) - 1, 0)
        tau = max(t - starts[i], 0.0)
        if i < len(motion.segments):
            expected, expected_v = _advance(motion.segments[i], p[i], v[i], tau)
        else:
            expected, expected_v = p[-1] + v[-1] * tau, v[-1]
        np.testing.assert_allclose(motion.position(t), expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(motion.velocity(t), expected_v, rtol=0, atol=1e-12)
        out = np.zeros(3)
        motion.position_into(t, out)  # the compiled path the simulator uses
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


def test_waypoint_position_equals_numpy_interp():
    from quadtrack.sim.target_motion import WaypointMotion

    w = np.array([[0.0, 1.0, 0.0, 0.5], [2.0, 1.5, 0.2, 0.5], [2.0, 1.6, 0.2, 0.5], [5.0, 1.0, -0.4, 0.7]])
    motion = WaypointMotion(w)
    for t in np.linspace(-1.0, 7.0, 400):
        expected = [np.interp(t, w[:, 0], w[:, k]) for k in (1, 2, 3)]
        np.testing.assert_allclose(motion.position(t), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("base", [
    {"start": [1.3, 0.0, 0.57], "segments": [{"duration": 5, "velocity": [0.2, 0, 0]}]},
    {"waypoints": [[0, 1.3, 0, 0.57], [5, 2.3, 0, 0.57]]},
])
def test_hidden_intervals_round_trip_and_answer_hidden_at(base):
    m = motion_from_dict({**base, "hidden": [[2, 3.5], [7.0, 8.0]]})
    assert [m.hidden_at(t) for t in (1.99, 2.0, 3.0, 3.5, 3.51, 7.5, 9.0)] == [
        False, True, True, True, False, True, False]
    again = motion_from_dict(json.loads(json.dumps(m.to_dict())))
    assert again.hidden == ((2.0, 3.5), (7.0, 8.0))
    np.testing.assert_allclose(again.position(2.5), m.position(2.5))
    # a motion without the field writes none (the paper's config.json files are unchanged)
    assert "hidden" not in motion_from_dict(base).to_dict() and not motion_from_dict(base).hidden_at(2.5)


@pytest.mark.parametrize("hidden, match", [
    (3.0, r"target.hidden: Input should be a valid array"),
    ([[1.0]], r"target.hidden\[0\]: too few items"),
    ([[0.0, 1.0], [2.0, "x"]], r"target.hidden\[1\]\[1\]: Input should be a valid number"),
    ([[2.0, 1.0]], r"hidden\[0\] must satisfy 0 <= t0 < t1"),
    ([[-1.0, 1.0]], r"target.hidden\[0\]\[0\]: Input should be greater than or equal to 0"),
    ([[0.0, float("inf")]], r"target.hidden\[0\]\[1\]: Input should be a finite number"),
])
def test_malformed_hidden_names_the_field(hidden, match):
    with pytest.raises(ConfigError, match=match):
        motion_from_dict({"waypoints": [[0, 1.3, 0, 0.57]], "hidden": hidden})
