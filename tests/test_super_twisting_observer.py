"""eq:STO: finite-time convergence to a constant velocity, bounded error under bounded acceleration."""

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.servo.super_twisting_observer import (
    StoConfig,
    SuperTwistingObserver,
    ZeroVelocityObserver,
    make_observer,
)
from quadtrack.vision.spherical_features import centroid, interaction_matrix, spherical_projection

POINTS = np.array([[0.1, 0.1, 0.6], [-0.1, 0.1, 0.6], [-0.1, -0.1, 0.6], [0.1, -0.1, 0.6]])


def _simulate(observer, velocity, duration=12.0, rate=30.0, L_o_scale=1.0):
    """h_o driven by eq:ho_dot with a static camera: h_dot = L_o v_T(t), L_o = scale * L_t.

    Returns times (n,), errors ``|y - v_T|`` (n,) and estimates ``y`` (n, 3)."""
    L_t = interaction_matrix(POINTS)
    h = centroid(spherical_projection(POINTS))
    observer.reset(h)
    dt = 1.0 / rate
    t, errors, estimates = [], [], []
    for k in range(int(duration * rate)):
        tk = k * dt
        y = observer.update(h, np.zeros(3), np.zeros(3), L_t, dt)
        t.append(tk)
        errors.append(np.linalg.norm(y - velocity(tk)))
        estimates.append(np.array(y))
        # exact integration of h over one step (velocity held at its mid-step value)
        h = h + dt * L_o_scale * (L_t @ velocity(tk + 0.5 * dt))
    return np.array(t), np.array(errors), np.array(estimates)


@pytest.mark.parametrize("scheme", ["semi_implicit", "explicit"])
def test_converges_to_constant_velocity_in_finite_time(scheme):
    v = np.array([0.3, -0.1, 0.05])
    t, err, _ = _simulate(SuperTwistingObserver(StoConfig(discretization=scheme)), lambda _: v)
    assert err[0] > 0.3
    converged = t[np.nonzero(err > 1e-3)[0][-1] + 1]
    assert converged < 6.0  # seconds, at the paper's gains and 30 Hz
    assert err[t > 8.0].max() < 1e-3


@pytest.mark.parametrize("scheme", ["semi_implicit", "explicit"])
def test_bounded_error_under_bounded_acceleration(scheme):
    accel = 0.03  # m/s^2, the paper's faster ramp
    t, err, _ = _simulate(SuperTwistingObserver(StoConfig(discretization=scheme)),
                       lambda tk: np.array([min(accel * tk, 0.3), 0.0, 0.0]), duration=20.0)
    assert err[t > 5.0].max() < 0.02  # tracks the ramp
    assert err[t > 15.0].max() < 1e-3  # and converges once the speed is capped


def _check_underestimates_far_target(observer) -> None:
    """With L_o = L_t / 2 (target twice as far as the virtual points) eq:STO converges to
    L_t^-1 L_o v_T = v_T / 2: biased low by the paper's assumption, settled, on every axis."""
    v = np.array([0.3, -0.1, 0.05])
    t, _, y = _simulate(observer, lambda _: v, L_o_scale=0.5)
    np.testing.assert_allclose(y[t > 8.0], np.tile(0.5 * v, (np.count_nonzero(t > 8.0), 1)), atol=1e-3)


def test_underestimates_when_target_is_farther_than_virtual_points():
    _check_underestimates_far_target(SuperTwistingObserver())


def test_the_bias_check_fails_for_a_dead_observer():
    with pytest.raises(AssertionError):
        _check_underestimates_far_target(ZeroVelocityObserver())


def test_zero_error_is_guarded_and_reset_restarts():
    obs = SuperTwistingObserver()
    L = interaction_matrix(POINTS)
    h = centroid(spherical_projection(POINTS))
    obs.reset(h)
    for scheme in ("semi_implicit", "explicit"):
        obs = SuperTwistingObserver(StoConfig(discretization=scheme))
        obs.reset(h)
        y = obs.update(h, np.zeros(3), np.zeros(3), L, 1 / 30)  # e_o = 0 exactly
        assert np.all(np.isfinite(y)) and np.all(np.isfinite(obs.h_hat))
    obs.y[:] = 1.0
    obs.reset(h)
    assert np.all(obs.y == 0) and np.all(obs.h_hat == h)


def test_post_correction_norm_solves_its_equation():
    obs = SuperTwistingObserver()
    c, dt = obs.config, 1 / 30
    for r0 in (1e-12, 1e-6, 1e-3, 0.1, 1.0):
        r = obs.post_correction_norm(r0, dt)
        residual = r * (1 + dt * c.k1 * c.k4) + dt * c.k1 * c.k3 * r ** (1 - c.p) - r0
        assert 0 <= r <= r0 and abs(residual) <= 1e-12 * max(r0, 1e-9)


def test_semi_implicit_never_overshoots_the_measurement():
    """The correction never moves h_hat past h_o (the implicit scheme's point)."""
    obs = SuperTwistingObserver(StoConfig(discretization="semi_implicit", k1=1000.0))
    L = interaction_matrix(POINTS)
    h = centroid(spherical_projection(POINTS))
    obs.reset(h + np.array([1e-3, 0, 0]))
    e_before = h - obs.h_hat
    obs.y[:] = 0
    obs.update(h, np.zeros(3), np.zeros(3), np.zeros((3, 3)), 1 / 30)
    e_after = h - obs.h_hat
    assert np.dot(e_before, e_after) >= 0 and np.linalg.norm(e_after) < np.linalg.norm(e_before)
    del L


def test_woSTO_and_factory():
    assert isinstance(make_observer("none"), ZeroVelocityObserver)
    assert np.all(make_observer("none").update(np.ones(3), np.zeros(3), np.zeros(3), np.eye(3), 0.1) == 0)
    with pytest.raises(ConfigError, match="allowed"):
        make_observer("kalman")


@pytest.mark.parametrize("bad", [dict(p=0.0), dict(p=0.6), dict(k1=-1.0), dict(k2=0.0), dict(discretization="rk4")])
def test_bad_gains_are_rejected(bad):
    with pytest.raises(ConfigError):
        StoConfig(**bad)
