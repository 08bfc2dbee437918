"""The simulated world: standing, sensors, commands, the target, and the onboard image."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadtrack.errors import ConfigError
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.mujoco_world import MujocoWorld
from quadtrack.sim.target_motion import Segment, SegmentMotion
from quadtrack.sim.world_config import CameraTiming, SensorNoise, WorldConfig

cv2 = pytest.importorskip("cv2")

STATIC = SegmentMotion((1.30, 0.0, 0.57), [Segment(1e4, velocity=(0.0, 0.0, 0.0))])


@pytest.fixture
def world(static_world):
    return static_world  # the static scenario's world: STATIC's target, default settings


def hold_pose(w: MujocoWorld, seconds: float, kp_leg: float = 400.0, kd_leg: float = 8.0) -> list[float]:
    """Joint PD at the standing/ready pose for ``seconds``; returns the base height at each step.

    The arm adds MuJoCo's own bias forces (gravity) as feed-forward, a stand-in for the arm's
    computed-torque controller; a plain PD would let the 4.4 kg arm sag by centimetres.
    """
    q_legs = np.array(w.desc.standing_leg_pose)
    q_arm = np.array(w.desc.arm.ready_pose)
    heights = []
    for _ in range(int(round(seconds / w.dt))):
        j = w.read_joints()
        w.set_leg_torques(kp_leg * (q_legs - j.q_legs) - kd_leg * j.dq_legs)
        bias = w.data.qfrc_bias[w.arm_dof_adr]
        w.set_arm_torques(bias + 200.0 * (q_arm - j.q_arm) - 4.0 * j.dq_arm)
        w.step()
        heights.append(w.ground_truth.base_position()[2])
    return heights


def test_robot_stands_for_5_s_under_joint_pd(world):
    world.reset()
    heights = np.array(hold_pose(world, 5.0))
    gt = world.ground_truth
    assert np.all(np.abs(heights - world.desc.nominal_height) < 0.03)
    assert np.ptp(heights[-1000:]) < 2e-3  # settled
    R = gt.base_rotation()
    assert R[2, 2] > np.cos(np.radians(3.0))  # upright
    assert np.all(gt.foot_contacts())
    assert np.linalg.norm(gt.base_position()[:2]) < 0.08


def test_imu_at_rest_reads_gravity_and_orientation(world):
    world.reset()
    hold_pose(world, 0.5)
    imu = world.read_imu()
    assert imu.t == pytest.approx(0.5)
    np.testing.assert_allclose(imu.accel, [0, 0, 9.81], atol=0.3)
    np.testing.assert_allclose(imu.gyro, 0.0, atol=0.05)
    from quadtrack.geometry import quat_to_matrix

    np.testing.assert_allclose(quat_to_matrix(imu.quat), world.ground_truth.base_rotation(), atol=1e-9)


def test_encoders_read_the_joint_state(world):
    world.reset()
    j = world.read_joints()
    np.testing.assert_allclose(j.q_legs, world.desc.standing_leg_pose, atol=1e-12)
    np.testing.assert_allclose(j.q_arm, world.desc.arm.ready_pose, atol=1e-12)
    assert j.q_legs.shape == j.dq_legs.shape == (12,)


def test_torques_are_clipped_and_checked(world):
    world.reset()
    world.set_leg_torques(np.full(12, 1e3))
    world.set_arm_torques(np.full(6, -1e3))
    ctrl = world.data.ctrl
    legs = [world.model.actuator(n).id for n in world.names.leg_motors]
    arm = [world.model.actuator(n).id for n in world.names.arm_motors]
    assert ctrl[legs].max() == pytest.approx(44.4)
    assert ctrl[arm].min() == pytest.approx(-30.5)
    with pytest.raises(ConfigError, match=r"shape \(12,\)"):
        world.set_leg_torques(np.zeros(11))


def test_gripper_goes_to_the_commanded_opening(world):
    world.reset()
    world.set_gripper(0.02)
    hold_pose(world, 0.5)
    assert world.read_joints().gripper_opening == pytest.approx(0.02, abs=2e-3)


def test_ee_ground_truth_matches_kinematics(world):
    from quadtrack.robot.arm_kinematics import ArmKinematics

    world.reset()
    p_S, R_S = world.ground_truth.arm_base_pose()
    p_E = ArmKinematics(world.desc.arm).forward(np.array(world.desc.arm.ready_pose))[0]
    np.testing.assert_allclose(world.ground_truth.end_effector_position(), p_S + R_S @ p_E, atol=1e-9)


def _project(world, points):
    cam = world.desc.camera
    p, R_I_C = world.ground_truth.camera_pose()
    Q = (points - p) @ R_I_C  # rows: R_C_I (P - p)
    return np.stack([cam.fx * Q[..., 0] / Q[..., 2] + cam.cx, cam.fy * Q[..., 1] / Q[..., 2] + cam.cy], -1)


def _detect(image):
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    corners, ids, _ = det.detectMarkers(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    return {int(i): c.reshape(4, 2) for i, c in zip(np.ravel(ids if ids is not None else []), corners,
                                                    strict=True)}


def _check_markers(w: MujocoWorld) -> None:
    found = _detect(w.render_onboard())
    assert sorted(found) == [0, 1, 2, 3]
    expected = _project(w, w.ground_truth.marker_corners())
    for k, c in found.items():
        np.testing.assert_allclose(c, expected[k], atol=1.5)
    # Marker k's centre is feature point k: top-left, top-right, bottom-right, bottom-left.
    centres = np.array([found[k].mean(0) for k in range(4)])
    assert centres[0, 0] < centres[1, 0] and centres[3, 0] < centres[2, 0]
    assert centres[0, 1] < centres[3, 1] and centres[1, 1] < centres[2, 1]


def test_onboard_camera_sees_the_markers_where_the_pinhole_model_puts_them(world):
    world.reset()
    _check_markers(world)


def test_image_and_ground_truth_stay_in_step_while_the_robot_moves():
    # The arm hidden from the onboard camera (the named ablation): once the body has sagged under
    # the PD the wrist at the ready pose would cover the upper markers (see the report).
    with MujocoWorld(STATIC, onboard_sees_arm=False) as w:
        hold_pose(w, 0.3)
        assert w.ground_truth.base_position()[2] < w.desc.nominal_height - 0.003
        _check_markers(w)


def test_off_centre_principal_point_is_rendered_where_the_model_says():
    desc = RobotDescription()
    desc = dataclasses.replace(desc, camera=dataclasses.replace(desc.camera, cx=300.0, cy=270.0))
    with MujocoWorld(STATIC, desc) as w:
        found = _detect(w.render_onboard())
        expected = _project(w, w.ground_truth.marker_corners())
        assert len(found) >= 3
        for k, c in found.items():
            np.testing.assert_allclose(c, expected[k], atol=1.5)


def test_target_follows_its_motion_and_carries_the_object():
    motion = SegmentMotion((1.30, 0.0, 0.57), [Segment(1e4, velocity=(0.3, 0.1, 0.0))])
    with MujocoWorld(motion) as w:
        w.step(500)
        gt = w.ground_truth
        np.testing.assert_allclose(gt.target_position(), motion.position(0.5), atol=1e-12)
        np.testing.assert_allclose(gt.target_velocity(), [0.3, 0.1, 0.0])
        np.testing.assert_allclose(gt.object_position(), gt.target_position(), atol=0.01)
        np.testing.assert_allclose(gt.feature_points()[0] - gt.target_position(), [0, 0.1, -0.05], atol=1e-12)
        w.release_target()
        w.step(300)
        assert gt.object_position()[2] < 0.57 - 0.1  # released: it falls


def test_camera_latency_and_drops():
    world = WorldConfig(camera_timing=CameraTiming(latency=0.05, drop_probability=0.0))
    with MujocoWorld(STATIC, world=world) as w:
        times = []
        for _ in range(4):
            f = w.read_camera()
            times.append(None if f is None else (w.time() - f.t))
            w.step(33)
        assert times[0] is None and times[1] is None
        assert times[2] == pytest.approx(0.066) and times[3] == pytest.approx(0.066)
    lossy = WorldConfig(camera_timing=CameraTiming(drop_probability=0.5), seed=3)
    with MujocoWorld(STATIC, world=lossy) as w:
        got = [w.read_camera() is not None for _ in range(12)]
        assert 0 < sum(got) < 12


def test_sensor_noise_has_the_configured_spread():
    noisy = WorldConfig(noise=SensorNoise(joint_pos=0.01, gyro=0.02))
    with MujocoWorld(STATIC, world=noisy) as w:
        q = np.array([w.read_joints().q_legs for _ in range(200)])
        err = q - np.array(w.desc.standing_leg_pose)
        assert np.std(err) == pytest.approx(0.01, rel=0.15)
        g = np.array([w.read_imu().gyro for _ in range(200)])
        assert np.std(g) == pytest.approx(0.02, rel=0.15)


def test_household_object_target_renders_instead_of_markers():
    with MujocoWorld(STATIC, world=WorldConfig(target_kind="object")) as w:
        img = w.render_onboard()
        assert _detect(img) == {}
        x, y = _project(w, w.ground_truth.feature_points().mean(0, keepdims=True))[0].astype(int)
        r, g, b = img[y - 5:y + 5, x - 5:x + 5].reshape(-1, 3).mean(0)
        assert r > 1.3 * b  # the reddish box face is where the features are


def _check_third_person_view(w: MujocoWorld) -> None:
    """The third-person camera sees the robot: hiding every body but the world's (robot, target)
    changes the picture where they stand, a compact region near the middle (the camera tracks the
    base), and nowhere else."""
    img = w.render_third_person()
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    rgba = w.model.geom_rgba.copy()
    try:
        w.model.geom_rgba[w.model.geom_bodyid != 0, 3] = 0.0
        empty = w.render_third_person()
    finally:
        w.model.geom_rgba[:] = rgba
    changed = np.abs(img.astype(int) - empty.astype(int)).max(axis=-1) > 30
    assert 0.03 < changed.mean() < 0.15  # measured 0.061 of the image
    ys, xs = np.nonzero(changed)
    assert 160 < xs.mean() < 480 and 120 < ys.mean() < 360
    assert img[~changed].std() > 10  # the floor's checker and the sky around it


def test_third_person_view_shows_the_robot():
    with MujocoWorld(STATIC) as w:
        _check_third_person_view(w)


def test_the_view_check_refuses_a_flat_or_frozen_image(monkeypatch):
    with MujocoWorld(STATIC) as w:
        frozen = w.render_third_person()
        for fake in (np.full((480, 640, 3), 128, np.uint8), frozen):
            monkeypatch.setattr(w, "render_third_person", lambda fake=fake: fake.copy())
            with pytest.raises(AssertionError):
                _check_third_person_view(w)


def test_bad_world_config_is_a_config_error():
    with pytest.raises(ConfigError, match="target_kind must be one of"):
        WorldConfig(target_kind="teapot")
    with pytest.raises(ConfigError, match="latency"):
        CameraTiming(latency=-1.0)


def test_gripper_holds_the_released_object():
    from quadtrack.sim.standing import hold_standing

    with MujocoWorld(STATIC) as probe:  # where the open hand settles under the standing hold
        probe.set_gripper(0.08)
        hold_standing(probe, 800)
        ee = probe.ground_truth.end_effector_position()
    with MujocoWorld(SegmentMotion(ee, [Segment(1e4, velocity=(0.0, 0.0, 0.0))])) as w:
        w.set_gripper(0.08)
        hold_standing(w, 800)
        assert np.linalg.norm(w.ground_truth.end_effector_position() - ee) < 2e-3
        w.set_gripper(0.0)
        hold_standing(w, 400)
        opening = w.read_joints().gripper_opening
        assert opening == pytest.approx(w.world.object_size[1], abs=3e-3)  # stopped by the object
        w.release_target()
        hold_standing(w, 1000)
        gt = w.ground_truth
        assert np.linalg.norm(gt.object_position() - gt.end_effector_position()) < 0.01


def test_view_command_writes_both_views(tmp_path):
    import imageio.v3 as iio

    from quadtrack.cli import main

    out = tmp_path / "view.png"
    video = tmp_path / "v.mp4"
    assert main(["view", "static", "--out", str(out), "--time", "0.1", "--video", str(video)]) == 0
    img = iio.imread(out)
    assert img.shape == (480, 640 + 4 + 640, 3)
    frames = iio.imread(video)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (480, 1284)


def test_view_command_rejects_an_unknown_scenario(tmp_path, capsys):
    from quadtrack.cli import main

    assert main(["view", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err


def test_sim_bench_reports_rates():
    import argparse

    from quadtrack.bench import sim

    figures = sim.run(argparse.Namespace(steps=200, frames=3))
    assert figures["physics_steps_per_s"] > 0 and figures["onboard_fps"] > 0
    assert figures["still_standing"] and figures["onboard_resolution"] == "640x480"


def test_renders_headless_even_when_mujoco_was_imported_first():
    import os
    import subprocess
    import sys

    code = ("import mujoco\n"  # before quadtrack: MuJoCo picks GLFW, which has no display here
            "from quadtrack.sim.mujoco_world import MujocoWorld\n"
            "from quadtrack.experiments.run.scenarios import get_scenario\n"
            "w = MujocoWorld(get_scenario('static').motion)\n"
            "print(w.render_onboard().shape)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "(480, 640, 3)" in out.stdout
