"""`quadtrack bench dynamics`: the hand-written leg kernels and MuJoCo's floating-base model give the
same legs' M and n with the base at rest, and differ by the base's velocity terms when it moves."""

import numpy as np

from quadtrack.arm.dynamics_model import ControllerDynamics
from quadtrack.bench.dynamics import agreement
from quadtrack.geometry import euler_zyx_to_matrix
from quadtrack.locomotion.leg_model import make_leg_models
from quadtrack.robot.description import RobotDescription


def _states(rng, n, base_rate):
    desc = RobotDescription()
    stand = np.array(desc.standing_leg_pose)
    out = []
    for _ in range(n):
        R = euler_zyx_to_matrix(*rng.uniform(-0.2, 0.2, 3) * np.array([10, 1, 1]))
        out.append((rng.normal(0, 1, 3), R, base_rate * rng.normal(0, 1, 3), base_rate * rng.normal(0, 1, 3),
                    stand + rng.uniform(-0.3, 0.3, 12), rng.normal(0, 3, 12),
                    np.array(desc.arm.ready_pose) + rng.uniform(-0.2, 0.2, 6), rng.normal(0, 1, 6)))
    return out


def test_the_leg_kernels_are_mujoco_s_legs_with_the_base_at_rest(rng):
    desc = RobotDescription()
    params = np.ascontiguousarray([leg.params for leg in make_leg_models(desc.leg)])
    dyn = ControllerDynamics(desc)
    dM, dn, neglected = agreement(_states(rng, 20, 0.0), params, dyn)
    assert dM < 1e-12 and dn < 1e-10
    assert neglected < 1e-10  # a base at rest leaves nothing out
    _, _, neglected = agreement(_states(rng, 20, 0.5), params, dyn)
    assert 1e-3 < neglected < 10.0  # a moving base: terms of eq:swing_leg_control's fixed-base model
