"""quadtrack: a quadruped manipulator that tracks and grasps a moving object with one RGB camera.

Implementation of "Dynamic Object Tracking for Quadruped Manipulator with Spherical Image-Based
Approach" (Zhang et al.).  Subpackages: ``vision`` (camera, spherical features, detectors), ``servo``
(virtual camera, super-twisting observer, reference law), ``locomotion`` (convex MPC, gait, leg
control, estimator), ``arm`` (computed torque, grasp), ``robot`` (description, kinematics, MJCF),
``sim`` (MuJoCo world, kinematic world, targets), ``experiments`` (scenarios, runs, metrics, plots).
"""

__version__ = "0.1.0"
