"""A joint-space hold of the standing pose: for pictures, benchmarks and smoke tests, not control.

Legs: PD about ``desc.standing_leg_pose``.  Arm: PD about ``desc.arm.ready_pose`` plus MuJoCo's
own gravity/bias torques (the simulator's ground truth; the real arm controller is elsewhere).
"""

from __future__ import annotations

import numpy as np

from quadtrack.sim.mujoco_world import MujocoWorld


def hold_standing(world: MujocoWorld, steps: int, kp_leg: float = 400.0, kd_leg: float = 8.0,
                  kp_arm: float = 200.0, kd_arm: float = 4.0) -> None:
    """Run ``steps`` physics steps holding the standing pose (gains in N m/rad, N m s/rad)."""
    q_legs = np.array(world.desc.standing_leg_pose)
    q_arm = np.array(world.desc.arm.ready_pose)
    for _ in range(steps):
        j = world.read_joints()
        world.set_leg_torques(kp_leg * (q_legs - j.q_legs) - kd_leg * j.dq_legs)
        bias = world.data.qfrc_bias[world.arm_dof_adr]
        world.set_arm_torques(bias + kp_arm * (q_arm - j.q_arm) - kd_arm * j.dq_arm)
        world.step()
