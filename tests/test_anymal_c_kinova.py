"""The ANYmal-C-class quadruped with the Kinova-class arm: general legs of the ANYmal topology
(offsets in x, y and z, the hind knees forward), read back from its own model unchanged; the
closed-loop tier walks and tracks it."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.robot.anymal_c_kinova import ANYMAL_KNEES, anymal_c_kinova_description
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.catalog import resolve_robot
from quadtrack.robot.description import LEG_NAMES, RobotDescription
from quadtrack.robot.leg_chain_kernels import chain_points
from quadtrack.robot.model_reading import controller_description

DESC = anymal_c_kinova_description()


def test_legs_have_the_anymal_topology():
    fr, rr = DESC.legs[0], DESC.legs[2]
    # HFE ahead of (front) or behind (hind) the HAA and outboard of it; KFE outboard again
    assert fr.anchors[1][0] - fr.anchors[0][0] == pytest.approx(0.0599)
    assert rr.anchors[1][0] - rr.anchors[0][0] == pytest.approx(-0.0599)
    assert fr.anchors[2][1] - fr.anchors[1][1] == pytest.approx(-0.1003)
    q = np.asarray(DESC.standing_leg_pose).reshape(4, 3)
    for k, chain in enumerate(DESC.legs):
        _, o1, o2, foot = chain_points(chain.params(), *q[k])
        ahead = o2[0] - 0.5 * (o1[0] + foot[0])
        assert (ahead > 0) == (ANYMAL_KNEES[LEG_NAMES[k]] == "forward")
        assert foot[2] == pytest.approx(-(DESC.nominal_height - chain.foot_radius), abs=1e-9)


def test_the_compiled_model_reads_back_to_the_description():
    robot = resolve_robot("anymal-c-kinova")
    model = robot.spec().compile()
    assert model.body_subtreemass[model.body("base").id] == pytest.approx(DESC.total_mass, rel=1e-9)
    read = controller_description(robot)
    for mine, theirs in zip(read.legs, DESC.legs, strict=True):
        for field in ("anchors", "axes", "foot", "coms", "inertias"):
            np.testing.assert_allclose(getattr(mine, field), getattr(theirs, field), rtol=0, atol=1e-12,
                                       err_msg=f"{mine.name} {field}")
        assert mine.bend == theirs.bend
    np.testing.assert_allclose(read.standing_leg_pose, DESC.standing_leg_pose, atol=1e-9)


def test_ready_pose_holds_the_tool_at_the_default_robots_grasp_height_and_orientation():
    default = RobotDescription()
    p0, R0 = ArmKinematics(default.arm).forward(np.array(default.arm.ready_pose))
    p, R = ArmKinematics(DESC.arm).forward(np.array(DESC.arm.ready_pose))
    np.testing.assert_allclose(p, [0.60, 0.0, 0.0], atol=2e-4)
    np.testing.assert_allclose(R, R0, atol=2e-4)
    assert DESC.nominal_height + DESC.arm.mount_position[2] + p[2] == pytest.approx(
        default.nominal_height + default.arm.mount_position[2] + p0[2], abs=1e-3)


@pytest.mark.closed_loop
def test_walks_on_the_anymal_c_kinova():
    from quadtrack.experiments.run.walk_run import run_walk

    _, metrics, _ = run_walk(0.3, 0.0, 0.0, 8.0, arm_pose="folded", robot="anymal-c-kinova")
    assert not metrics["fell"] and metrics["velocity_tracking_error_mean_mps"] < 0.02


@pytest.mark.closed_loop
@pytest.mark.parametrize("seed", range(5))
def test_tracks_and_grasps_on_the_anymal_c_kinova(seed):
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.config import resolve
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    config = resolve([{"robot_model": "anymal-c-kinova", "seed": seed}], "line-0.3")
    log, _, outcome = run_dynamic(config)
    m = compute_metrics(log, config.settle)
    assert not outcome.fell and m["ee_target_distance_mean_m"] <= 0.02
    _, _, outcome = run_dynamic(resolve([{"robot_model": "anymal-c-kinova", "seed": seed}], "grasp-static"))
    assert outcome.grasp_success and not outcome.fell
