"""The realistic sensing profile: each sensor's error statistics against its datasheet figure, the
model mismatch actually applied to the simulated robot (and not to the controller's model), and the
ideal profile left exactly as the simulator reads."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadtrack.sim import sensor_models as SM
from quadtrack.sim.world_config import SensorNoise, WorldConfig

DT = 0.0025  # the estimator reads the IMU at 400 Hz


def test_profile_values_follow_the_datasheets():
    nz = SM.realistic_noise()
    # BMG160/BMI088 gyro: 0.014 deg/s/sqrt(Hz) over 1.22 x 230 Hz -> 0.234 deg/s RMS
    assert math.degrees(nz.gyro) == pytest.approx(0.014 * math.sqrt(1.22 * 230), rel=1e-12)
    assert math.degrees(nz.gyro) == pytest.approx(0.2345, abs=1e-4)
    # 150 ug/sqrt(Hz) over 1.22 x 234 Hz -> 2.53 mg RMS
    assert nz.accel / SM.G == pytest.approx(150e-6 * math.sqrt(1.22 * 234), rel=1e-12)
    # offsets: TCO over +-5 K; walks: TCO over 1 K per minute
    assert math.degrees(nz.gyro_bias) == pytest.approx(0.075)
    assert nz.accel_bias / SM.G == pytest.approx(5e-3)
    assert math.degrees(nz.gyro_bias_walk) * math.sqrt(60.0) == pytest.approx(0.015)
    # A1-class encoder: 16384 counts per rotor turn through 9.1:1
    assert nz.joint_resolution == pytest.approx(2 * math.pi / (16384 * 9.1))
    assert nz.joint_rate_resolution == pytest.approx(1 / 128 / 9.1)
    assert not nz.imu_orientation


def test_imu_white_noise_and_turn_on_bias_match_the_model():
    nz = SM.realistic_noise()
    imu = SM.ImuErrors(nz, np.random.default_rng(1))
    b0g, b0a = imu.gyro_bias.copy(), imu.accel_bias.copy()
    assert np.all(np.abs(b0g) <= nz.gyro_bias) and np.all(np.abs(b0a) <= nz.accel_bias)
    g, a = [], []
    for k in range(20000):  # 50 s at 400 Hz
        gi, ai = imu.apply(k * DT, np.zeros(3), np.array([0.0, 0.0, 9.81]))
        g.append(gi)
        a.append(ai)
    g, a = np.array(g), np.array(a)
    # white noise about the (slowly walking) bias: first differences remove the bias, var = 2 sigma^2
    np.testing.assert_allclose(np.std(np.diff(g, axis=0), axis=0) / math.sqrt(2), nz.gyro, rtol=0.03)
    np.testing.assert_allclose(np.std(np.diff(a, axis=0), axis=0) / math.sqrt(2), nz.accel, rtol=0.03)
    # the mean over the first second is the turn-on bias (noise / sqrt(400) is 1/20 of the noise)
    np.testing.assert_allclose(g[:400].mean(axis=0), b0g, atol=4 * nz.gyro / 20)


def test_bias_random_walk_grows_as_sqrt_time():
    nz = SensorNoise(gyro_bias_walk=1e-3, accel_bias_walk=2e-3)
    finals_g, finals_a = [], []
    for seed in range(400):
        imu = SM.ImuErrors(nz, np.random.default_rng(seed))
        for k in range(101):  # 100 intervals of 0.1 s: 10 s
            imu.apply(0.1 * k, np.zeros(3), np.zeros(3))
        finals_g.append(imu.gyro_bias)
        finals_a.append(imu.accel_bias)
    # std after T = walk sqrt(T); 1200 samples per figure: +-6 % at 3 sigma
    assert np.std(finals_g) == pytest.approx(1e-3 * math.sqrt(10.0), rel=0.06)
    assert np.std(finals_a) == pytest.approx(2e-3 * math.sqrt(10.0), rel=0.06)


def _world(world_cfg, seed=0):
    from quadtrack.experiments.run.scenarios import scenario_world

    pytest.importorskip("mujoco")
    return scenario_world("line-0.3", world=dataclasses.replace(world_cfg, seed=seed))


def test_encoders_are_quantised_and_their_rates_noisy():
    nz = SM.realistic_noise()
    w = _world(SM.realistic_world(WorldConfig()))
    w.step(50)
    n_joints = len(w.names.leg_joints) + len(w.names.arm_joints)
    ideal = np.array([w.data.sensor(n).data[0] for n in w.names.position_sensors[:n_joints]])  # legs, arm
    j = w.read_joints()
    q = np.concatenate([j.q_legs, j.q_arm])
    counts = q / nz.joint_resolution
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_allclose(q, ideal, atol=0.5 * nz.joint_resolution + 1e-12)
    rates = []
    for _ in range(400):
        rates.append(w.read_joints().dq_legs)
    rates = np.array(rates)
    rate_counts = rates / nz.joint_rate_resolution
    np.testing.assert_allclose(rate_counts, np.round(rate_counts), atol=1e-6)
    # repeated readings of one state: their spread is the rate noise (0.017 rad/s), not the quantum
    assert np.std(rates, axis=0).mean() == pytest.approx(nz.joint_vel, rel=0.1)
    w.close()


def test_camera_delay_is_uniform_over_one_to_two_frames():
    timing = SM.realistic_world(WorldConfig()).camera_timing
    rng = np.random.default_rng(3)
    d = np.array([SM.camera_delay(timing, rng) for _ in range(20000)])
    assert d.min() >= 1 / 30 and d.max() <= 2 / 30
    assert d.mean() == pytest.approx(0.05, abs=3e-4)
    assert d.std() == pytest.approx((1 / 30) / math.sqrt(12), rel=0.02)


def test_camera_latency_jitter_drops_and_pixel_noise():
    cfg = SM.realistic_world(WorldConfig())
    w = _world(dataclasses.replace(cfg, camera_timing=dataclasses.replace(cfg.camera_timing, drop_probability=0.3)))
    ages, delivered, n = [], 0, 200
    for _ in range(n):  # read every 5 ms: the arrival times show, not the 30 Hz tick's
        w.step(5)
        frame = w.read_camera()
        if frame is not None:
            delivered += 1
            ages.append(w.time() - frame.t)
    ages = np.array(ages)
    # a frame arrives 33-66 ms after its exposure and is handed over at the first read after that
    assert ages.min() >= 1 / 30 - 1e-9 and ages.max() <= 2 / 30 + 0.005 + 1e-9
    assert ages.std() > 0.003  # the latency varies frame to frame
    w.close()
    # at the servo's 30 Hz one frame arrives per read from the third on: the missing ones are the drops
    w = _world(dataclasses.replace(cfg, camera_timing=dataclasses.replace(cfg.camera_timing, drop_probability=0.3)))
    missing = 0
    for k in range(152):
        w.step(33)
        missing += k >= 2 and w.read_camera() is None
    assert 0.3 * 0.6 < missing / 150 < 0.3 * 1.4  # binomial: +-3 sigma
    w.close()
    # pixel noise: the delivered image against the clean render, no latency
    w = _world(dataclasses.replace(WorldConfig(), noise=SensorNoise(pixel=SM.PIXEL_NOISE)))
    clean = w.render_onboard().astype(float)
    noisy = w.read_camera().image.astype(float)
    mid = (clean > 20) & (clean < 235)  # away from the clipping at 0 and 255
    assert np.std((noisy - clean)[mid]) == pytest.approx(SM.PIXEL_NOISE, rel=0.05)
    w.close()


def test_model_mismatch_is_applied_to_the_simulated_robot_only():
    from quadtrack.arm.dynamics_model import ControllerDynamics
    from quadtrack.robot.description import RobotDescription

    nominal = _world(WorldConfig())
    worlds = [_world(SM.realistic_world(WorldConfig()), seed) for seed in (0, 0, 1)]
    m = nominal.model
    bodies = [b for b in range(m.nbody) if m.body_rootid[b] == nominal.base_body]  # the robot's tree
    ground, obj, obj_geom = m.geom("ground").id, m.body("target_object").id, m.geom("target_object_geom").id
    assert len(bodies) > 20  # base, legs, arm, gripper
    for w in worlds:
        scale = w.model.body_mass[bodies] / nominal.model.body_mass[bodies]
        assert np.all(np.abs(scale - 1) <= 0.10 + 1e-12) and np.std(scale) > 0.03
        np.testing.assert_allclose(w.model.body_inertia[bodies], nominal.model.body_inertia[bodies] * scale[:, None])
        assert 0.5 <= w.model.geom_friction[ground, 0] <= 1.0
        m_obj = w.model.body_mass[obj] / nominal.model.body_mass[obj]
        assert 0.7 <= m_obj <= 1.3
        assert 0.7 <= w.model.geom_friction[obj_geom, 0] <= 1.3
        assert w.model.geom_priority[obj_geom] > nominal.model.geom_priority.max()
    # drawn from the seed: the same seed gives the same robot, another seed another one
    np.testing.assert_array_equal(worlds[0].model.body_mass, worlds[1].model.body_mass)
    assert not np.allclose(worlds[0].model.body_mass, worlds[2].model.body_mass)
    assert worlds[0].mismatch["ground_friction"] != worlds[2].mismatch["ground_friction"]
    # the controller keeps the nominal description's masses
    dyn = ControllerDynamics(RobotDescription())
    assert dyn.model.body_mass.sum() == pytest.approx(nominal.model.body_mass[bodies].sum(), rel=1e-9)
    for w in (nominal, *worlds):
        w.close()


def test_ideal_sensors_draw_nothing_and_return_the_simulator_readings():
    w = _world(WorldConfig())
    w.step(20)
    state = w.noise_state
    imu, joints = w.read_imu(), w.read_joints()
    assert w.noise_state == state
    np.testing.assert_array_equal(imu.gyro, w.data.sensor(w.names.gyro_sensor).data)
    np.testing.assert_array_equal(imu.quat, w.data.sensor(w.names.orientation_sensor).data)
    leg_sensors = w.names.position_sensors[:len(w.names.leg_joints)]
    np.testing.assert_array_equal(joints.q_legs, [w.data.sensor(n).data[0] for n in leg_sensors])
    assert w.mismatch == {}
    w.close()
    assert SM.ideal_world(SM.realistic_world(WorldConfig())) == WorldConfig()
