"""Gait scheduler, Raibert footholds and swing trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from oracle_legs import SwingTrajectory
from quadtrack.errors import ConfigError
from quadtrack.locomotion.footholds import FootholdConfig, raibert_footholds
from quadtrack.locomotion.gait import STAND, GaitConfig, PhaseGait
from quadtrack.locomotion.swing import quintic

SHOULDERS = np.array([[0.24, -0.134, 0], [0.24, 0.134, 0], [-0.24, -0.134, 0], [-0.24, 0.134, 0]])


def test_trot_pairs_diagonals_and_duty():
    gait = PhaseGait(GaitConfig(period=0.4, duty=0.5))
    ts = np.linspace(0.0, 2.0, 4001)
    contacts = np.array([gait.contact(t) for t in ts])
    assert np.array_equal(contacts[:, 0], contacts[:, 3])  # FR with RL
    assert np.array_equal(contacts[:, 1], contacts[:, 2])  # FL with RR
    assert np.all(contacts[:, 0] != contacts[:, 1])
    assert np.isclose(contacts.mean(axis=0), 0.5, atol=0.01).all()


def test_progress_and_touchdown_time_are_consistent():
    gait = PhaseGait(GaitConfig(period=0.4, duty=0.6), t0=0.1)
    cfg = gait.config
    for t in np.linspace(0.1, 1.0, 97):
        c = gait.contact(t)
        s = gait.swing_progress(t)
        assert np.all((s >= 0) & (s < 1))
        assert np.all(s[c] == 0)
        td = gait.time_to_touchdown(t)
        for i in np.flatnonzero(~c):
            assert not gait.contact(t + td[i] - 1e-6)[i]
            assert gait.contact(t + td[i] + 1e-6)[i]
        assert np.allclose(td[~c], (1 - s[~c]) * cfg.swing_duration)


def test_schedule_matches_contact_and_stand_is_all_stance():
    gait = PhaseGait()
    sched = gait.schedule(0.12, 10, 0.03)
    assert sched.shape == (10, 4)
    for k in range(10):
        assert np.array_equal(sched[k], gait.contact(0.12 + 0.03 * k))
    assert PhaseGait(STAND).schedule(0.3, 10, 0.03).all()


def test_bad_gait_config():
    with pytest.raises(ConfigError):
        GaitConfig(duty=0.0)
    with pytest.raises(ConfigError):
        GaitConfig(offsets=(0.0, 1.0, 0.5, 0.0))


def test_neutral_foothold_lies_under_the_shoulder_at_mid_stance():
    cfg = FootholdConfig(centripetal=False)
    v = np.array([0.4, -0.1, 0.0])
    p = np.array([1.0, 2.0, 0.4])
    t_td = np.array([0.1, 0.0, 0.0, 0.1])
    T_st = 0.2
    f = raibert_footholds(p, 0.0, v, v, 0.0, SHOULDERS, t_td, T_st, cfg.params())
    body_mid_stance = p[:, None].T + v * (t_td[:, None] + T_st / 2)
    assert np.allclose(f[:, :2], body_mid_stance[:, :2] + SHOULDERS[:, :2])
    assert np.allclose(f[:, 2], cfg.foot_radius)


def test_capture_point_term_steps_into_the_velocity_error():
    cfg = FootholdConfig(k_capture=0.15, centripetal=False)
    v_cmd = np.array([0.3, 0.0, 0.0])
    base = raibert_footholds(np.zeros(3), 0.3, v_cmd, v_cmd, 0.0, SHOULDERS, np.zeros(4), 0.2, cfg.params())
    v = np.array([0.4, 0.1, 0.0])
    pushed = raibert_footholds(np.zeros(3), 0.3, v, v_cmd, 0.0, SHOULDERS, np.zeros(4), 0.2, cfg.params())
    assert np.allclose(pushed[:, :2] - base[:, :2], 0.15 * (v - v_cmd)[:2])
    assert np.isclose(FootholdConfig().k, np.sqrt(0.4 / 9.81))


def test_foothold_offset_is_capped():
    cfg = FootholdConfig(max_offset=0.1, centripetal=False)
    f = raibert_footholds(np.zeros(3), 0.0, np.array([5.0, 0, 0]), np.zeros(3), 0.0, SHOULDERS,
                          np.zeros(4), 0.2, cfg.params())
    assert np.allclose(np.linalg.norm(f[:, :2] - SHOULDERS[:, :2], axis=1), 0.1)


def test_quintic_derivatives_match_finite_differences():
    h = 1e-6
    for s in np.linspace(0.05, 0.95, 19):
        b, db, ddb = quintic(s)
        assert np.isclose(db, (quintic(s + h)[0] - quintic(s - h)[0]) / (2 * h), atol=1e-6)
        assert np.isclose(ddb, (quintic(s + h)[1] - quintic(s - h)[1]) / (2 * h), atol=1e-5)
    assert quintic(0.0) == (0.0, 0.0, 0.0) and quintic(1.0)[0] == 1.0


def test_swing_hits_its_targets_and_derivatives_match():
    p0, pf = np.array([0.1, -0.2, 0.03]), np.array([0.25, -0.15, 0.05])
    traj = SwingTrajectory(p0, pf, duration=0.2, height=0.08)
    p, v, a = traj.evaluate(0.0)
    assert np.allclose(p, p0) and np.allclose(v, 0) and np.allclose(a, 0)
    p, v, a = traj.evaluate(1.0)
    assert np.allclose(p, pf) and np.allclose(v, 0) and np.allclose(a, 0)
    assert np.isclose(traj.evaluate(0.5)[0][2], 0.05 + 0.08)
    T, h = traj.duration, 1e-7
    for s in np.linspace(0.02, 0.98, 25):
        p, v, a = traj.evaluate(s)
        dt_s = h / T  # progress step of a time step h
        p_plus, v_plus, _ = traj.evaluate(s + dt_s)
        p_minus, v_minus, _ = traj.evaluate(s - dt_s)
        assert np.allclose(v, (p_plus - p_minus) / (2 * h), atol=1e-5)
        assert np.allclose(a, (v_plus - v_minus) / (2 * h), atol=1e-3)
    heights = [traj.evaluate(s)[0][2] for s in np.linspace(0, 1, 101)]
    assert max(heights) <= 0.05 + 0.08 + 1e-12 and min(heights) >= 0.03 - 1e-12


def _raibert_per_leg(p_body, yaw, v_world, v_cmd_world, r, shoulders, t_td, T_st, cfg):
    """The per-leg loop the vectorised footholds replaced."""
    from quadtrack.geometry import rot_z

    v, v_cmd = np.array([*v_world[:2], 0.0]), np.array([*v_cmd_world[:2], 0.0])
    out = np.zeros((4, 3))
    for i in range(4):
        hip = p_body + v * t_td[i] + rot_z(yaw + r * (t_td[i] + 0.5 * T_st)) @ [*shoulders[i][:2], 0.0]
        offset = 0.5 * T_st * v_cmd + cfg.k * (v - v_cmd)
        if cfg.centripetal:
            offset = offset + 0.5 * cfg.height / cfg.gravity * np.cross(v, [0.0, 0.0, r])
        norm = np.linalg.norm(offset[:2])
        if norm > cfg.max_offset:
            offset *= cfg.max_offset / norm
        out[i, :2] = hip[:2] + offset[:2]
        out[i, 2] = cfg.ground_height + cfg.foot_radius
    return out


def test_vectorised_footholds_equal_the_per_leg_form():
    rng = np.random.default_rng(2)
    for centripetal in (True, False):
        cfg = FootholdConfig(centripetal=centripetal, max_offset=0.15)
        for _ in range(20):
            args = (rng.normal(0, 1, 3), rng.uniform(-3, 3), rng.normal(0, 0.6, 3), rng.normal(0, 0.5, 3),
                    rng.normal(0, 1.0), SHOULDERS, rng.uniform(0, 0.3, 4), 0.175, cfg)
            assert np.allclose(raibert_footholds(*args[:-1], cfg.params()), _raibert_per_leg(*args), rtol=0, atol=1e-12)


def test_vectorised_contacts_equal_the_per_instant_flags():
    for gait in (PhaseGait(GaitConfig(period=0.35, duty=0.55), t0=0.5), PhaseGait(STAND)):
        times = 0.4 + 0.013 * np.arange(200)
        assert np.array_equal(gait.contacts_at(times), np.array([gait.contact(t) for t in times]))
