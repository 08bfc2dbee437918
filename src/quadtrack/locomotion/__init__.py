"""Locomotion: convex SRB MPC (Di Carlo 2018), trot, Raibert footholds, leg torques, state estimator.

Typical use against a simulated or real ``Robot``::

    from quadtrack.locomotion import LocomotionController
    from quadtrack.sim.runner import MultiRateRunner

    ctrl = LocomotionController(desc)            # desc: robot.description.RobotDescription
    ctrl.set_command(vx, vy, yaw_rate)           # v_B^d (body frame, m/s) and yaw rate (rad/s)
    runner = MultiRateRunner(world, ctrl)        # multi-rate loop: estimator, MPC, leg torques
    runner.run(10.0)
    ctrl.estimate                                # BaseEstimate: position, velocity, R_I_B, rates

Nothing here imports MuJoCo or the simulator; the runner (``sim.runner``) drives the controller.
"""

from quadtrack.locomotion.controller import LocomotionConfig, LocomotionController
from quadtrack.locomotion.estimator import BaseEstimate

__all__ = ["BaseEstimate", "LocomotionConfig", "LocomotionController"]
