"""The Go2-class quadruped with the Z1-class arm: general legs as published, read back from its own
compiled model unchanged, its poses where they say; the closed-loop tier walks and tracks it."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.geometry import rot_y
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.catalog import resolve_robot
from quadtrack.robot.description import LEG_NAMES
from quadtrack.robot.model_reading import controller_description
from quadtrack.robot.unitree_go2_z1 import GO2_FOOT_OFFSET, GO2_LINKS, go2_z1_description

DESC = go2_z1_description()


def test_legs_are_the_published_go2_legs():
    fr, rl = DESC.legs[0], DESC.legs[3]
    np.testing.assert_allclose(fr.anchors[0], (0.1934, -0.0465, 0.0))
    np.testing.assert_allclose(np.subtract(fr.foot, fr.anchors[2]), GO2_FOOT_OFFSET)  # 2 mm behind the calf
    np.testing.assert_allclose(rl.anchors[1], (-0.1934, 0.142, 0.0))
    # the left legs mirror the right in y: the thigh's xy and yz products change sign, xz does not
    assert DESC.legs[1].inertias[1][3:] == pytest.approx((8.72e-05, -0.000289, 0.000808))
    assert DESC.legs_mass == pytest.approx(4 * sum(m for m, _, _ in GO2_LINKS))
    assert [c.torque_limits.tolist() for c in DESC.legs] == [[23.7, 23.7, 45.43]] * 4


def test_the_compiled_model_reads_back_to_the_description():
    robot = resolve_robot("go2-z1")
    model = robot.spec().compile()
    assert model.body_subtreemass[model.body("base").id] == pytest.approx(DESC.total_mass, rel=1e-9)
    read = controller_description(robot)
    for mine, theirs in zip(read.legs, DESC.legs, strict=True):
        for field in ("anchors", "axes", "foot", "coms", "inertias"):
            np.testing.assert_allclose(getattr(mine, field), getattr(theirs, field), rtol=0, atol=1e-12,
                                       err_msg=f"{mine.name} {field}")
        assert mine.masses == pytest.approx(theirs.masses, abs=1e-12) and mine.bend == theirs.bend
    np.testing.assert_allclose(read.standing_leg_pose, DESC.standing_leg_pose, atol=1e-9)


def test_standing_pose_and_ready_pose():
    q = np.asarray(DESC.standing_leg_pose).reshape(4, 3)
    assert np.all(q[:, 2] < 0)  # knees bend backward
    kin = ArmKinematics(DESC.arm)
    p, R = kin.forward(np.array(DESC.arm.ready_pose))
    np.testing.assert_allclose(p, [0.60, 0.0, 0.183], atol=2e-4)
    np.testing.assert_allclose(R[:, 2], rot_y(0.5)[:, 0], atol=2e-4)
    assert DESC.nominal_height + DESC.arm.mount_position[2] + p[2] == pytest.approx(0.57, abs=1e-3)
    margin = np.minimum(np.array(DESC.arm.ready_pose) - kin.lower, kin.upper - np.array(DESC.arm.ready_pose))
    assert margin.min() > 0.9
    assert LEG_NAMES == ("FR", "FL", "RR", "RL")


@pytest.mark.closed_loop
def test_walks_on_the_go2_z1():
    from quadtrack.experiments.run.walk_run import run_walk

    _, metrics, _ = run_walk(0.3, 0.0, 0.0, 8.0, arm_pose="folded", robot="go2-z1")
    # measured 0.0025 m/s, roll-pitch rms 0.034 rad
    assert not metrics["fell"] and metrics["velocity_tracking_error_mean_mps"] < 0.02


@pytest.mark.closed_loop
@pytest.mark.parametrize("seed", range(5))
def test_tracks_and_grasps_on_the_go2_z1(seed):
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.config import resolve
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    config = resolve([{"robot_model": "go2-z1", "seed": seed}], "line-0.3")
    log, _, outcome = run_dynamic(config)
    m = compute_metrics(log, config.settle)
    assert not outcome.fell and m["ee_target_distance_mean_m"] <= 0.02
    _, _, outcome = run_dynamic(resolve([{"robot_model": "go2-z1", "seed": seed}], "grasp-static"))
    assert outcome.grasp_success and not outcome.fell
