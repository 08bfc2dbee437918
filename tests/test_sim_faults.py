"""The fault wrapper and hooks (sim.faults): faults act where and when they are told, nothing else
changes, and the watcher sees what reaches the simulator."""

import numpy as np
import pytest

from quadtrack.errors import ConfigError, SolverError
from quadtrack.sim.faults import FaultInjector, FaultSpec, infeasible_copy


@pytest.fixture
def world(static_world):
    return static_world


@pytest.mark.parametrize("kwargs, field", [
    ({"kind": "meteor"}, "faults.kind"),
    ({"kind": "sensor", "channel": "lidar"}, "faults.channel"),
    ({"kind": "exception", "channel": "planner"}, "faults.channel"),
    ({"kind": "sensor", "channel": "gyro", "value": "0"}, "faults.value"),
    ({"kind": "hide_target", "start": -1.0}, "faults.start"),
    ({"kind": "hide_target", "start": float("nan")}, "faults.start"),
    ({"kind": "hide_target", "duration": 0.0}, "faults.duration"),
    ({"kind": "drop_frames", "magnitude": 1.5}, "faults.magnitude"),
    ({"kind": "qp_slow"}, "faults.magnitude"),
    ({"kind": "push", "wrench": (1.0, 2.0)}, "faults.wrench"),
    ({"kind": "sensor", "channel": "gyro", "index": -3}, "faults.index"),
    ({"kind": "arm_command"}, "faults.rates"),
    ({"kind": "arm_command", "rates": (0.0, float("inf"))}, "faults.rates"),
])
def test_a_malformed_fault_is_a_config_error_naming_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        FaultSpec(**kwargs)


def test_a_sensor_fault_corrupts_its_entry_in_its_window_only(world):
    inj = FaultInjector((FaultSpec("sensor", 0.002, 0.002, channel="q_legs", index=4, value="inf"),
                         FaultSpec("sensor", 0.002, channel="gyro", value="nan")))
    robot = inj.wrap(world)
    before = robot.read_joints()
    np.testing.assert_array_equal(before.q_legs, world.read_joints().q_legs)  # not yet active
    robot.step(2)
    j, imu, truth = robot.read_joints(), robot.read_imu(), world.read_joints()
    assert j.q_legs[4] == np.inf
    np.testing.assert_array_equal(np.delete(j.q_legs, 4), np.delete(truth.q_legs, 4))
    np.testing.assert_array_equal(j.dq_legs, truth.dq_legs)
    assert np.all(np.isnan(imu.gyro)) and np.all(np.isfinite(imu.accel)) and np.all(np.isfinite(imu.quat))
    robot.step(2)  # the encoder fault is over, the gyro's lasts to the end
    assert np.all(np.isfinite(robot.read_joints().q_legs)) and np.all(np.isnan(robot.read_imu().gyro))
    assert [s.split(" from")[0] for s in inj.injected] == ["sensor/q_legs", "sensor/gyro"]


def test_the_watcher_sees_a_nan_or_an_out_of_range_torque_reach_the_simulator(world, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT here
    robot = FaultInjector((FaultSpec("hide_target"),)).wrap(world)
    robot.set_leg_torques(np.zeros(12))
    robot.step()
    assert robot.violations == []
    world.data.ctrl[world.model.actuator(world.names.arm_motors[0]).id] = 1e6  # behind the world's own clamp
    robot.step()
    assert "outside its range" in robot.violations[0]
    tau = np.zeros(12)
    tau[3] = np.nan
    robot.set_leg_torques(tau)  # the world passes a NaN through (np.clip does)
    robot.step()
    assert "non-finite actuator command" in robot.violations[1]
    assert any("qpos/qvel" in v or "mjWARN_BAD" in v for v in robot.violations[2:])


def test_a_torque_fault_is_clamped_by_the_actuators(world):
    robot = FaultInjector((FaultSpec("torque", 0.0, channel="arm", magnitude=1e3),)).wrap(world)
    robot.set_arm_torques(np.full(6, 5.0))
    arm = [world.model.actuator(n).id for n in world.names.arm_motors]
    np.testing.assert_array_equal(world.data.ctrl[arm], world.model.actuator_ctrlrange[arm, 1])
    assert robot.violations == []


def test_frozen_and_corrupt_frames(world):
    robot = FaultInjector((FaultSpec("frozen_frames", 0.01, 0.01), FaultSpec("corrupt_frames", 0.03))).wrap(world)
    first = robot.read_camera()
    robot.step(15)
    assert robot.read_camera() is first  # the same frame, the same exposure time, again
    robot.step(20)
    bad = robot.read_camera()
    assert bad.t == pytest.approx(0.035) and bad.image.dtype == np.float32 and np.isnan(bad.image).all()


def test_outlier_markers_are_drawn_and_the_detector_ignores_them(world):
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import _detector
    from quadtrack.vision.detectors import ArucoFeatureDetector

    robot = FaultInjector((FaultSpec("marker_outliers", 0.0, magnitude=4),)).wrap(world)
    image = robot.read_camera().image
    clean = world.render_onboard()
    ids = set(ArucoFeatureDetector().marker_corners(image))
    # the target's four and the four outliers are found: the outliers are real
    assert ids == {0, 1, 2, 3, 10, 11, 12, 13}
    detector = _detector(RunConfig(scenario="static"), world.world)
    np.testing.assert_allclose(detector.detect(image), detector.detect(clean), atol=1e-6)


def test_copies_of_the_target_markers_elsewhere_do_not_move_the_features(world):
    """Markers with the target's own ids pasted at the image border: the board homography (RANSAC
    over every detection) keeps the real ones, so the features are those of the clean image."""
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import _detector

    robot = FaultInjector((FaultSpec("marker_duplicates", 0.0, magnitude=4),)).wrap(world)
    image = robot.read_camera().image
    detector = _detector(RunConfig(scenario="static"), world.world)
    ids = [i for i, _ in detector.marker_detections(image)]
    assert len(ids) == 8 and set(ids) == {0, 1, 2, 3}  # the copies are detected, with the target's ids
    clean = detector.detect(world.render_onboard())
    np.testing.assert_allclose(detector.detect(image), clean, atol=1e-6)
    # the copies are real conflicts: each id is seen at places more than 100 px apart
    for k in range(4):
        centres = np.array([c.mean(0) for i, c in detector.marker_detections(image) if i == k])
        assert len(centres) == 2 and np.linalg.norm(centres[0] - centres[1]) > 100


def test_an_infeasible_copy_is_found_infeasible_by_the_backend():
    from oracle_srb import state_vector
    from quadtrack.locomotion.mpc import ConvexMpc
    from quadtrack.locomotion.mpc_problem import BodyCommand
    from quadtrack.locomotion.qp_solvers import make_solver
    from quadtrack.locomotion.srb_model import SrbParams

    feet = np.array([[0.24, 0.134, 0.0], [0.24, -0.134, 0.0], [-0.24, 0.134, 0.0], [-0.24, -0.134, 0.0]])
    x0 = state_vector([0, 0, 0], [0, 0, 0.38], [0, 0, 0], [0, 0, 0])
    out = ConvexMpc(SrbParams()).update(0.0, x0, feet, np.ones((10, 4), bool), BodyCommand(vx=0.2, height=0.38))
    solver = make_solver("daqp")
    solver.solve(out.problem)  # the original is feasible
    bad = infeasible_copy(out.problem)
    assert np.all(bad.lbA <= bad.ubA) and np.all(bad.lb <= bad.ub)  # no crossed bound to give it away
    with pytest.raises(SolverError, match="infeasible"):
        solver.solve(bad)
