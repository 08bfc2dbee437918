"""Frames made on the camera worker (``sim.camera_worker``) are the frames the loop would have made:
the same pixels, the same detections, the same random draws; the pixel noise's law; the setting."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.sim import sensor_models as SM
from quadtrack.sim.world_config import WorldConfig

pytest.importorskip("mujoco")


def _world(config: WorldConfig):
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.sim.mujoco_world import MujocoWorld

    return MujocoWorld(get_scenario("line-0.3").motion, world=config)


def _detector(world):
    from quadtrack.experiments.run.config import scenario_defaults
    from quadtrack.experiments.run.dynamic_run import _detector

    return _detector(scenario_defaults("line-0.3"), world.world)


def test_worker_frames_are_the_loops_pixels_detections_and_draws():
    """Realistic camera timing (33-66 ms, drops) and pixel noise, seed 3: the worker's frames against
    frames rendered in the loop, read at the servo's 33 ms, while the unpowered robot sinks (a new
    scene every tick)."""
    cfg = dataclasses.replace(SM.realistic_world(WorldConfig(seed=3)))
    timing = dataclasses.replace(cfg.camera_timing, drop_probability=0.2)
    worlds = [_world(dataclasses.replace(cfg, camera_timing=timing, render_async=mode)) for mode in ("auto", "off")]
    on, off = worlds
    assert on.renders_async and not off.renders_async
    detector = _detector(on)
    assert on.detect_frames_with(detector) and not off.detect_frames_with(detector)
    delivered = detected = 0
    for _ in range(40):
        frames = [w.read_camera() for w in worlds]
        assert (frames[0] is None) == (frames[1] is None)
        if frames[0] is not None:
            a, b = frames
            assert a.t == b.t and a.image.dtype == np.uint8
            np.testing.assert_array_equal(a.image, b.image)
            assert a.detected_by is detector
            found = detector.detect(b.image)
            assert (a.detected is None) == (found is None)
            if found is not None:
                np.testing.assert_array_equal(a.detected, found)
                detected += 1
            delivered += 1
        assert on.noise_state == off.noise_state
        for w in worlds:
            w.read_imu()  # a draw of the same generator between the frames
            w.step(33)
    assert 22 <= delivered <= 36  # 38 frames can arrive in 40 ticks, a fifth dropped
    assert detected >= delivered // 2  # the target is in view while the robot sinks
    print(f"delivered {delivered}, detected {detected}")
    on.camera_worker.drain()  # the last frames are still in flight
    assert on.camera_worker.frames == 40 and off.camera_worker is None
    assert not np.array_equal(a.image, on.render_onboard())  # the frames are noisy (and 66 ms old)
    for w in worlds:
        w.close()


def test_zero_latency_renders_in_the_loop_and_off_is_validated():
    ideal = _world(WorldConfig())
    assert not ideal.renders_async and ideal.read_camera() is not None and ideal.camera_worker is None
    ideal.close()
    with pytest.raises(ConfigError, match="render_async must be one of auto, off, got 'on'"):
        WorldConfig(render_async="on")
    from quadtrack.experiments.run.config import RunConfig, from_dict, scenario_defaults, to_dict

    data = to_dict(scenario_defaults("line-0.3"))
    assert data["sim"]["render_async"] == "auto"  # in every run's config.json
    with pytest.raises(ConfigError, match="render_async"):
        from_dict(RunConfig, {**data, "sim": {**data["sim"], "render_async": 1}})


def test_a_frame_fault_keeps_detection_on_the_loops_thread():
    from quadtrack.sim.faults import FaultInjector, FaultSpec

    cfg = SM.realistic_world(WorldConfig())
    plain = FaultInjector((FaultSpec("push", wrench=(0, 10, 0, 0, 0, 0)),), 0).wrap(_world(cfg))
    frames = FaultInjector((FaultSpec("corrupt_frames", start=0.5),), 0).wrap(_world(cfg))
    assert plain.detect_frames_with(_detector(plain))
    assert not frames.detect_frames_with(_detector(frames)) and frames.renders_async
    plain.close()
    frames.close()


@pytest.mark.parametrize("std", [0.3, 2.0, 7.5])
def test_pixel_noise_has_the_law_of_a_truncated_gaussian(std):
    """Offsets ``floor(std z)``: each one's frequency against its probability
    ``Phi((n + 1) / std) - Phi(n / std)`` over 2.4 M values, mean -0.5, the law's deviation
    (``sqrt(std^2 + 1/12)`` for a larger ``std``); the 8-bit range clips."""
    noise = SM.PixelNoise(std, seed=5)
    grey = np.full((800, 1000, 3), 128, np.uint8)
    offsets = noise.apply(grey, 0).astype(int) - 128
    phi = lambda x: 0.5 * (1 + math.erf(x / math.sqrt(2)))  # noqa: E731
    values, counts = np.unique(offsets, return_counts=True)
    for n, c in zip(values, counts, strict=True):
        p = phi((n + 1) / std) - phi(n / std)
        assert abs(c / offsets.size - p) < 5 * math.sqrt(p / offsets.size) + 2 ** -16, n
    ns = np.arange(-int(10 * std) - 2, int(10 * std) + 2)
    p = np.array([phi((n + 1) / std) - phi(n / std) for n in ns])
    sd = math.sqrt(p @ ns ** 2 - (p @ ns) ** 2)  # sqrt(std^2 + 1/12) but for a small std
    assert p @ ns == pytest.approx(-0.5, abs=1e-9)
    assert offsets.mean() == pytest.approx(-0.5, abs=4 * sd / math.sqrt(offsets.size))
    assert offsets.std() == pytest.approx(sd, rel=0.005)
    if std > 1:
        assert sd == pytest.approx(math.sqrt(std ** 2 + 1 / 12), rel=1e-3)
    # frame by frame its own stream: the same frame again is the same, the next one is not
    np.testing.assert_array_equal(noise.apply(grey, 0), noise.apply(grey, 0))
    assert not np.array_equal(noise.apply(grey, 0), noise.apply(grey, 1))
    assert not np.array_equal(noise.apply(grey, 0), SM.PixelNoise(std, seed=6).apply(grey, 0))
    edges = noise.apply(np.zeros((100, 100, 3), np.uint8), 0), noise.apply(np.full((100, 100, 3), 255, np.uint8), 0)
    assert edges[0].dtype == np.uint8 and edges[0].min() == 0 and edges[1].max() == 255
    assert edges[0].max() > 0 and edges[1].min() < 255


def test_a_realistic_image_run_logs_the_same_with_the_worker_and_without():
    """0.8 s of line-0.3 from images, realistic profile (latency, drops, pixel and IMU noise): every
    logged channel but the MPC's own timing is bit for bit the same with ``render_async`` auto
    (frames made on the worker) and off (in the loop)."""
    from quadtrack.experiments.run.config import RunConfig, with_sensors
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.experiments.run.scenarios import get_scenario

    scenario = get_scenario("line-0.3")
    base = with_sensors(RunConfig(scenario=scenario.name, duration=0.8, settle=0.4,
                                  target=scenario.motion.to_dict()), "realistic")
    logs, outcomes = [], []
    for mode in ("auto", "off"):
        log, _, outcome = run_dynamic(dataclasses.replace(base, sim=dataclasses.replace(base.sim, render_async=mode)))
        logs.append(log.data)
        outcomes.append(outcome)
    a, b = logs
    assert a.keys() == b.keys()
    assert [k for k in a if k != "mpc_ms" and not np.array_equal(a[k], b[k], equal_nan=True)] == []
    assert np.isfinite(a["pixels"]).all(axis=1).sum() >= 10  # features were detected and used
    assert outcomes[0].frames_missing == outcomes[1].frames_missing


def test_the_bench_states_the_image_loops_bounds_from_its_own_figures():
    from quadtrack.bench.closed_loop import image_loop_ratios

    worker = {"image.wall_s": 12.0, "ground-truth.wall_s": 4.0, "image-serial.wall_s": 18.0,
              "image-serial.render_s": 9.0, "image-serial.detection_s": 1.0}
    r = image_loop_ratios(worker)
    assert r == {"image.render_detect_s": 10.0, "image.over_max_render_detect_gt": 1.2, "image.serial_over_worker": 1.5}
    assert image_loop_ratios({**worker, "ground-truth.wall_s": 16.0})["image.over_max_render_detect_gt"] == 0.75
    serial = {"image.wall_s": 15.0, "ground-truth.wall_s": 4.0, "image.profile.render_s": 9.0,
              "image.profile.detection_s": 1.0}
    assert image_loop_ratios(serial) == {"image.render_detect_s": 10.0, "image.over_sum_render_detect_gt": 1.071}
    assert image_loop_ratios({"image.wall_s": 15.0}) == {}  # no ground-truth loop timed


def test_a_frame_the_worker_fails_to_make_raises_where_it_is_delivered():
    """A failing render surfaces in the loop when its frame is delivered (the servo then latches its
    safe stop, as for a render that fails in the loop); the worker goes on with the next frame."""
    from types import SimpleNamespace

    from quadtrack.mujoco_runtime import import_mujoco
    from quadtrack.sim.camera_worker import CameraWorker, Capture

    mj = import_mujoco()
    model = mj.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
    calls = []

    def render(renderer, data):
        calls.append(data.time)
        if len(calls) == 1:
            raise RuntimeError("the GL context is gone")
        return np.zeros((4, 6, 3), np.uint8)

    worker = CameraWorker(mj, model, render, lambda: SimpleNamespace(close=lambda: None))
    data = mj.MjData(model)
    first = worker.submit(Capture.of(data, 0))
    data.time = 0.033
    second = worker.submit(Capture.of(data, 1))
    with pytest.raises(RuntimeError, match="the GL context is gone"):
        first.result()
    frame = second.result()
    assert frame.t == 0.033 and frame.image.shape == (4, 6, 3) and calls == [0.0, 0.033]
    worker.close()
