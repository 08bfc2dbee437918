"""A ready pose for an arm whose mapping file gives none: the tool in the camera's view, ahead of the body.

The rule (what the built-in Aliengo-class robot's hand-chosen pose satisfies: its tool sits 0.70 m ahead
of the body origin, 0.60 m = 0.49 of the 1.23 m reach ahead of the arm base, seen in the top rows of
the image, the approach axis forward):

* position ``p*`` in the body frame B: on the camera's ray through the image column ``c_x``, row
  ``READY_IMAGE_ROW * height`` (the tool near the top of the view), at
  ``x* = max(x_S + READY_REACH_FRACTION * reach, x_layout)``: the arm base's x plus half the arm's
  reach (``reach`` the sum of its link lengths from S to the end effector), or further out where
  the camera sits so close to the tool that the target's feature layout (``state.feature_layout``,
  ``b`` = 0.25 m from the grasp point down to its lowest feature point) would leave the image:
  ``x_layout`` puts that lowest point on row ``READY_LAYOUT_ROW * height``; ``y* = 0``.  Along the
  ray ``c + s r`` (``r = R_B_C (0, a, 1)``, ``a = (row_tool - c_y) / f_y``) the point ``b`` below
  the tool has camera coordinates ``s (0, a, 1) + w`` with ``w = R_B_C^T (0, 0, -b)``, so its row
  stays above ``t = (row_layout - c_y) / f_y`` for ``s >= (w_y - t w_z) / (t - a)``.  The second
  bound is for a camera far forward on the trunk, which would otherwise lose the markers below the
  tool while the tool holds the target (docs/robots.md, robot check);
* orientation ``R_B_E* = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]``: the approach axis z_E along body +x,
  the fingers' closing axis y_E along body y.

It is solved by damped least squares (Levenberg-Marquardt) on the controller's own chain
(``robot.arm_kinematics``) from a few starts (the middle of the joint ranges, then fixed
pseudo-random ones), within the joint limits; the first start that reaches the pose exactly wins.
When even the best start misses ``p*`` by more than ``READY_TOLERANCE`` the position is kept and
the orientation let go; a pose that still misses is refused (one line: the residual, and the
advice to give ``arm.ready_pose``).
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.geometry import camera_rotation_in_body
from quadtrack.robot.description import ArmDescription, CameraDescription
from quadtrack.state import feature_layout

#: The tool ahead of the arm base by this fraction of the arm's reach (-).
READY_REACH_FRACTION = 0.5
#: The tool's image row as a fraction of the image height from the top (-).
READY_IMAGE_ROW = 0.1
#: The target layout's lowest feature point at most this far down the image, a fraction of its height (-).
READY_LAYOUT_ROW = 0.9
#: Position residual (m) a ready pose may leave.
READY_TOLERANCE = 1e-3
#: The tool's orientation in the body frame: approach along body +x, fingers closing along body y.
R_B_E_READY = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Weight of the orientation error (m/rad) in the least-squares step.
_ORIENTATION_WEIGHT = 0.3


def arm_reach(arm: ArmDescription) -> float:
    """Sum of the chain's link lengths from S to the end effector (m): an upper bound of its reach."""
    chain = arm.serial_chain
    return float(sum(np.linalg.norm(j.pos) for j in chain.joints) + np.linalg.norm(chain.ee_pos))


def layout_depth() -> float:
    """``b`` (m): how far the target's lowest feature point lies below its grasp point."""
    return float(-feature_layout()[:, 2].min())


def ready_tool_goal(arm: ArmDescription, camera: CameraDescription) -> np.ndarray:
    """``p*`` (3,) in the body frame (m), see the module docstring."""
    c = np.asarray(camera.mount_position, float)
    R_B_C = camera_rotation_in_body(camera.pitch_down)
    # the ray through pixel (c_x, row): normalised image point ((u - c_x) / f_x, (v - c_y) / f_y, 1)
    a = (READY_IMAGE_ROW * camera.height - camera.cy) / camera.fy
    t = (READY_LAYOUT_ROW * camera.height - camera.cy) / camera.fy
    ray = R_B_C @ np.array([0.0, a, 1.0])
    w = R_B_C.T @ np.array([0.0, 0.0, -layout_depth()])
    s_layout = (w[1] - t * w[2]) / (t - a)
    x = max(float(arm.mount_position[0]) + READY_REACH_FRACTION * arm_reach(arm), c[0] + s_layout * ray[0])
    require(ray[0] > 1e-6 and x > c[0], ModelError,
            f"arm: the ready tool position x = {x:.3f} m is not ahead of the camera (x = {c[0]:.3f} m); "
            "give arm.ready_pose")
    s = (x - c[0]) / ray[0]
    return np.array([x, 0.0, c[2] + s * ray[2]])


def solve_ready_pose(arm: ArmDescription, camera: CameraDescription, starts: int = 12,
                     iterations: int = 300) -> tuple[tuple[float, ...], float]:
    """Joint angles (rad), (dof,), and the position residual (m) of the ready pose rule."""
    from quadtrack.robot.arm_kinematics import ArmKinematics

    kin = ArmKinematics(arm)
    lo = np.where(np.isfinite(kin.lower), kin.lower, -math.pi)
    hi = np.where(np.isfinite(kin.upper), kin.upper, math.pi)
    p_S = kin.R_B_S.T @ (ready_tool_goal(arm, camera) - kin.t_B_S)
    R_S = kin.R_B_S.T @ R_B_E_READY
    rng = np.random.default_rng(0)
    seeds = [0.5 * (lo + hi)] + [rng.uniform(lo, hi) for _ in range(starts - 1)]
    best, best_err = None, (np.inf, np.inf)

    def key(err):  # a pose on the position first, then the smallest orientation error
        return (err[0] > READY_TOLERANCE, round(err[1], 4), err[0])

    for weight in (_ORIENTATION_WEIGHT, 0.0):  # the full pose, then the position alone
        for q0 in seeds:
            q, err = _dls(kin, q0, p_S, R_S, weight, lo, hi, iterations)
            if key(err) < key(best_err):
                best, best_err = q, err
            if best_err[0] <= READY_TOLERANCE and best_err[1] < 1e-6:
                break  # the first exact pose, in the fixed order of the starts
        if best_err[0] <= READY_TOLERANCE:
            break
    require(best_err[0] <= READY_TOLERANCE, ModelError,
            f"arm.ready_pose: not given, and the arm cannot put its tool at {np.round(p_S, 3).tolist()} m in its "
            f"base frame (ahead of the body, in the camera's view; best residual {best_err[0]:.3f} m, allowed "
            f"{READY_TOLERANCE} m); give arm.ready_pose")
    return tuple(float(v) for v in best), float(best_err[0])


def _rotation_error(R, R_goal) -> np.ndarray:
    """The rotation vector (3,) (rad) that turns ``R`` into ``R_goal``, in the frame both are given in."""
    from quadtrack.geometry import matrix_to_quat

    q = matrix_to_quat(R_goal @ R.T)
    v = np.asarray(q[1:], float) * (1.0 if q[0] >= 0 else -1.0)
    n = float(np.linalg.norm(v))
    return np.zeros(3) if n < 1e-15 else 2.0 * math.atan2(n, abs(float(q[0]))) * v / n


def _dls(kin, q, p_goal, R_goal, weight, lo, hi, iterations):
    """Levenberg-Marquardt steps (damping growing with the error) from ``q``, clipped to the joint
    limits; returns the pose and its (position (m), orientation (rad)) residuals."""
    bounded = np.isfinite(kin.lower) | np.isfinite(kin.upper)
    for _ in range(iterations):
        p, R, J = kin.forward_jacobian(q)
        e = np.concatenate([p_goal - p, weight * _rotation_error(R, R_goal)])
        n = float(np.linalg.norm(e))
        if n < 1e-12:
            break
        A = np.vstack([J[:3], weight * J[3:]])
        dq = A.T @ np.linalg.solve(A @ A.T + (1e-4 + n * n) * np.eye(6), e)
        q = q + np.clip(dq, -0.3, 0.3)
        q = np.where(bounded, np.clip(q, lo, hi), q)
    p, R, _ = kin.forward_jacobian(q)
    return q, (float(np.linalg.norm(p_goal - p)), float(np.linalg.norm(_rotation_error(R, R_goal))))
