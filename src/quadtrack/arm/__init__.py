"""Arm control: the controller's dynamics model, floating-base computed torque, grasp logic."""

from quadtrack.arm.computed_torque import ArmControlConfig, ArmReference, ComputedTorqueArm
from quadtrack.arm.dynamics_model import ControllerDynamics
from quadtrack.arm.grasp import GraspConfig, GraspController

__all__ = ["ArmControlConfig", "ArmReference", "ComputedTorqueArm", "ControllerDynamics", "GraspConfig",
           "GraspController"]
