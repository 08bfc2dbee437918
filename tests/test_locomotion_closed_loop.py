"""Closed loop in MuJoCo: the trot stands up, walks forward and the estimator follows the truth."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.robot.description import RobotDescription

pytest.importorskip("mujoco")


@pytest.mark.closed_loop
def test_trot_walks_forward_without_falling():
    from quadtrack.experiments.run.walk_run import run_walk

    runner, metrics, resolved = run_walk(0.4, 0.0, 0.0, 3.5, arm_pose="folded", settle=1.0)
    log = runner.log.arrays()
    assert not metrics["fell"], metrics["safe_stop"]
    assert metrics["mpc_failures"] == 0
    # it moved forward: 0.5 s standing, then about 2.6 s at up to 0.4 m/s after the ramp
    assert log["true_position"][-1, 0] - log["true_position"][0, 0] > 0.8
    assert abs(log["true_position"][-1, 1]) < 0.15
    assert metrics["velocity_tracking_error_mean_mps"] < 0.08
    assert metrics["estimator_velocity_rmse_mps"] < 0.05
    # the estimated position integrates the walk consistently (feet moving as the measurement model
    # says): about 0.15 % of the ~1 m walked, against ~21 % with feet held still in the prediction
    assert metrics["estimator_position_drift_fraction"] < 0.004
    assert metrics["roll_pitch_rms_rad"] < 0.1
    assert np.all(log["true_position"][:, 2] > 0.3)
    # the resolved configuration is what ran
    assert resolved["locomotion"]["mpc"]["backend"] == "daqp"


def test_tilt_latches_the_damped_safe_stop():
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.runner import MultiRateRunner, RunnerConfig
    from quadtrack.sim.safe_stop_limits import SafeStopLimits
    from quadtrack.sim.target_motion import SegmentMotion

    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    ctrl = LocomotionController(world.desc)
    # a tilt limit the standing robot already exceeds: the stop must latch and stay latched
    runner = MultiRateRunner(world, ctrl, RunnerConfig(safe_stop=SafeStopLimits(tilt_limit=1e-4)))
    world.data.qpos[3:7] = (np.cos(0.05), np.sin(0.05), 0.0, 0.0)  # 0.1 rad roll
    world.mujoco.mj_forward(world.model, world.data)
    runner.run(0.05)
    assert runner.safe_stop is not None and "roll" in runner.safe_stop
    assert len(runner.mpc_ms) == 0  # the stop latched on the first estimate: no MPC ever ran
    log = runner.log.arrays()
    assert np.all(log["safe_stop"] == 1.0)
    # safe-stop torques are pure joint damping
    assert np.allclose(log["tau"], -runner.config.safe_stop.safe_damping * log["dq_legs"])


def _walking_world(vx: float):
    from quadtrack.locomotion.controller import LocomotionConfig, LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import SegmentMotion

    q_arm = np.asarray(RobotDescription().arm.folded_pose)
    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    world.reset(q_arm=q_arm)
    ctrl = LocomotionController(world.desc, LocomotionConfig(q_arm=tuple(q_arm)))
    ctrl.set_command(vx, 0.0, 0.0)
    return world, ctrl, q_arm


def test_trot_survives_frequent_qp_failures():
    """30 % of the QPs fail: the fallbacks (plan replay, weight split) keep the robot walking."""
    from quadtrack.errors import SolverError
    from quadtrack.locomotion.qp_solvers import QpSolver, make_solver
    from quadtrack.sim.runner import MultiRateRunner

    class Flaky(QpSolver):
        name = "flaky-daqp"

        def __init__(self):
            self.inner = make_solver("daqp")
            self.rng = np.random.default_rng(1)

        def _solve(self, problem, warm_start):
            if self.rng.random() < 0.3:
                raise SolverError("injected failure")
            solution = self.inner.solve(problem, warm_start)
            return solution.x, solution.iterations

    world, ctrl, q_arm = _walking_world(0.3)
    ctrl.mpc.solver = Flaky()
    runner = MultiRateRunner(world, ctrl, q_arm_hold=q_arm)
    runner.run(3.0)
    statuses = set(runner.mpc_status)
    assert {"ok", "fallback_last_plan"} <= statuses
    assert ctrl.mpc.failures > 50
    assert runner.safe_stop is None
    log = runner.log.arrays()
    assert np.all(log["true_position"][:, 2] > 0.3)
    assert log["true_position"][-1, 0] > 0.5


@pytest.mark.closed_loop
def test_recovers_from_a_lateral_push():
    """50 N sideways for 0.1 s while trotting at 0.3 m/s: no fall, back on the command within 1 s."""
    from quadtrack.experiments.measure.walk_metrics import push_recovery
    from quadtrack.sim.runner import MultiRateRunner, Push, RunnerConfig

    world, ctrl, q_arm = _walking_world(0.3)
    runner = MultiRateRunner(world, ctrl, RunnerConfig(pushes=(Push((0.0, 50.0, 0.0), 2.5, 0.1),)),
                              q_arm_hold=q_arm)
    runner.run(5.0)
    log = runner.log.arrays()
    assert runner.safe_stop is None
    push = push_recovery(log, 2.5, 0.1, np.array([0.3, 0.0, 0.0]))
    assert push["push_peak_velocity_error_mps"] > 0.08  # the push was felt
    assert push["push_recovery_time_s"] < 1.0


def test_walk_command_writes_config_log_plot_and_metrics(tmp_path):
    import json

    from quadtrack.cli import main

    out = tmp_path / "walk"
    rc = main(["walk", "--vx", "0.2", "--duration", "1.2", "--arm-pose", "folded", "--out", str(out)])
    assert rc == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("velocity_tracking_error_mean_mps", "yaw_rate_error_mean_rps", "estimator_velocity_rmse_mps",
                "fell", "roll_pitch_rms_rad", "mpc_solve_ms_median", "mpc_solve_ms_p99", "mpc_failures"):
        assert key in metrics
    assert metrics["fell"] is False
    config = json.loads((out / "config.json").read_text())
    assert config["command"]["vx"] == 0.2 and config["arm_pose"] == "folded"
    log = np.load(out / "log.npz")
    assert log["t"].shape[0] == log["true_velocity"].shape[0] > 100
    assert (out / "walk.png").stat().st_size > 10_000


def test_a_nan_encoder_latches_the_safe_stop_with_finite_torques():
    """A faulty reading (NaN joint rate) stops the robot safely: recorded, and nothing NaN reaches
    the actuators (MuJoCo would reset the simulation on a NaN control)."""
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.runner import MultiRateRunner
    from quadtrack.sim.target_motion import SegmentMotion

    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    runner = MultiRateRunner(world, LocomotionController(world.desc))
    runner.run(0.6)
    assert runner.safe_stop is None
    read = world.read_joints

    def faulty():
        j = read()
        dq = j.dq_legs.copy()
        dq[4] = np.nan
        return j._replace(dq_legs=dq)

    world.read_joints = faulty
    runner.run(0.1)
    assert runner.safe_stop is not None and "non-finite" in runner.safe_stop
    assert np.all(np.isfinite(world.data.ctrl))
    assert np.all(np.isfinite(world.data.qpos)) and world.data.time > 0.69  # no simulator reset


def test_a_controller_exception_latches_the_safe_stand_and_the_robot_stands():
    """The leg controller raises while trotting: the stop latches (cause, time), the legs follow the
    PD stand's ramp to the standing pose, and the robot is standing 1.5 s later."""
    world, ctrl, q_arm = _walking_world(0.3)
    from quadtrack.sim.runner import MultiRateRunner

    runner = MultiRateRunner(world, ctrl, q_arm_hold=q_arm)
    seen = []
    runner.on_safe_stop = seen.append
    runner.run(1.0)
    assert runner.safe_state is None

    def broken(t, joints):
        raise RuntimeError("leg controller bug")

    ctrl.leg_torques = broken
    runner.run(1.5)
    stop = runner.safe_state
    assert stop is not None and stop.cause == "exception" and stop.action == "stand"
    assert abs(stop.t - 1.0) < 0.003 and "RuntimeError: leg controller bug" in stop.detail
    assert seen == [stop]  # the hook is called once, at the latch
    log = runner.log.arrays()
    after = log["t"] >= stop.t
    c, q_stand = runner.config.safe_stop, np.array(world.desc.standing_leg_pose)
    q0 = log["q_legs"][after][0]
    s = np.minimum(1.0, (log["t"][after] - stop.t) / c.safe_stand_time)[:, None]
    q_ref = q0 + s * (q_stand - q0)
    expected = c.safe_stand_kp * (q_ref - log["q_legs"][after]) - c.safe_stand_kd * log["dq_legs"][after]
    np.testing.assert_allclose(log["tau"][after], expected, atol=1e-9)
    assert np.all(log["safe_stop"][after] == 1.0) and np.all(log["safe_stop"][~after] == 0.0)
    gt = world.ground_truth
    assert gt.base_position()[2] > 0.37  # standing (nominal 0.40 m; 0.39 measured)
    assert np.abs(log["q_legs"][-1] - q_stand).max() < 0.07  # rad: the PD's sag under the weight (0.05)
    assert np.linalg.norm(gt.base_linear_velocity()) < 0.05


def test_repeated_qp_failures_latch_the_safe_stop():
    from quadtrack.errors import SolverError
    from quadtrack.sim.runner import MultiRateRunner

    world, ctrl, q_arm = _walking_world(0.3)
    runner = MultiRateRunner(world, ctrl, q_arm_hold=q_arm)
    runner.run(1.0)

    class Broken:
        name = "broken"

        def solve(self, problem, warm_start=None):
            raise SolverError("injected")

    ctrl.mpc.solver = Broken()
    runner.run(0.5)
    stop = runner.safe_state
    assert stop is not None and stop.cause == "qp_failures"
    # it took exactly max_mpc_failures fallbacks in a row, and then the MPC stopped running
    n = runner.config.safe_stop.max_mpc_failures
    assert ctrl.mpc.failures == n and "ok" not in runner.mpc_status[-n:] and runner.mpc_status[-n - 1] == "ok"
    assert world.ground_truth.base_position()[2] > 0.35
