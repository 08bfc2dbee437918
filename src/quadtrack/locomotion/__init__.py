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
from quadtrack.locomotion.estimator import BaseEstimate, EstimatorConfig, LinearKalmanEstimator
from quadtrack.locomotion.footholds import FootholdConfig, raibert_footholds
from quadtrack.locomotion.gait import STAND, TROT, GaitConfig, PhaseGait
from quadtrack.locomotion.leg_control import LegControlConfig, LegReference, leg_torques
from quadtrack.locomotion.leg_model import LegModel, make_leg_models
from quadtrack.locomotion.mpc import ConvexMpc, MpcConfig, MpcOutput, weight_split_forces
from quadtrack.locomotion.mpc_problem import (
    BodyCommand,
    MpcProblemConfig,
    MpcWeights,
    QpProblem,
    build_mpc_qp,
    reference_trajectory,
)
from quadtrack.locomotion.qp_solvers import (
    DEFAULT_BACKEND,
    QpSolution,
    QpSolver,
    available_backends,
    kkt_residuals,
    make_solver,
)
from quadtrack.locomotion.srb_model import SrbParams, state_vector
from quadtrack.locomotion.swing import SwingTrajectory

__all__ = [
    "BaseEstimate", "BodyCommand", "ConvexMpc", "DEFAULT_BACKEND", "EstimatorConfig", "FootholdConfig",
    "GaitConfig", "LegControlConfig", "LegModel", "LegReference", "LinearKalmanEstimator",
    "LocomotionConfig", "LocomotionController", "MpcConfig", "MpcOutput",
    "MpcProblemConfig", "MpcWeights", "PhaseGait", "QpProblem", "QpSolution", "QpSolver",
    "STAND", "SrbParams", "SwingTrajectory", "TROT", "available_backends",
    "build_mpc_qp", "kkt_residuals", "leg_torques", "make_leg_models",
    "make_solver", "raibert_footholds", "reference_trajectory", "state_vector", "weight_split_forces",
]
