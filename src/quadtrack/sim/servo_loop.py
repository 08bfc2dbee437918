"""The camera-rate loop (30 Hz): image -> features -> visual servo -> commands, and the gripper.

At each of its ticks (the runner, ``sim.runner``, calls :meth:`ServoLoop.tick` every
``1 / servo_rate_hz`` s, before that instant's physics step) the loop

1. takes the estimated base state from the locomotion controller (never the simulator's);
2. reads the newest camera frame and detects the features in it (``features="image"``), or, for
   the named ground-truth ablation, projects the true feature points (``features="ground-truth"``);
3. runs the visual servo (``servo.IbvsController``), or the behaviours around it
   (``servo.behaviours.Supervisor``), and hands its references to locomotion (body velocity, yaw
   rate, posture) and to the arm (joint rates);
4. steps the gripper (``arm.grasp.GraspController``), if the run grasps; a run that does not
   grasp holds it at ``open_width``: the tool is servoed onto the grasp point, inside the target's
   object, so fingers left half open would stand against the object and hold the robot back.

A controller that raises latches the runner's safe stop; from then on (and once the object is held)
the servo's commands are zero and the camera is no longer looked at.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from quadtrack.geometry import inv3
from quadtrack.servo.ibvs_controller import IbvsOutput
from quadtrack.servo.reference_law import ReferenceCommand
from quadtrack.state import BaseState
from quadtrack.vision.camera import PinholeCamera
from quadtrack.vision.detectors import is_rgb_image

#: ``ServoLoop.features``: detections on the rendered image, the true points (ablation), or the
#: points a detector elsewhere found (the robot's ``read_features()``: a ROS 2 features topic)
FEATURE_SOURCES = ("image", "ground-truth", "points")


def true_pixels(world, camera: PinholeCamera) -> np.ndarray | None:
    """The true feature points projected into the image (m, 2), or None when any is behind the
    camera or outside the image (ground truth: the ablation and the metrics only)."""
    p_c, R_I_C = world.ground_truth.camera_pose()
    Q = (world.ground_truth.feature_points() - p_c) @ R_I_C
    if Q[:, 2].min() <= 0.05:
        return None
    pixels = camera.project(Q)
    return pixels if np.all(camera.in_image(pixels)) else None


def stopped_output(out: IbvsOutput | None, dof: int) -> IbvsOutput:
    """The same output with zero commands (after a grasp or a safe stop; a lost one if none yet)."""
    if out is None:
        nan3 = np.full(3, np.nan)
        cmd = ReferenceCommand(v_B=np.zeros(3), omega_B=np.zeros(3), q_arm_dot=np.zeros(dof), arm_active=False)
        return IbvsOutput(cmd, True, "stopped", nan3, nan3, nan3, np.zeros(3), np.zeros(3), np.full((3, 3), np.nan))
    cmd = dataclasses.replace(out.command, v_B=np.zeros(3), omega_B=np.zeros(3),
                              q_arm_dot=np.zeros_like(out.command.q_arm_dot))
    return dataclasses.replace(out, command=cmd)


class ServoLoop:
    """The servo's tick against a simulated world.

    Args:
        world: the ``MujocoWorld`` (read through its ``Robot`` interface; its ground truth only for
            the ground-truth ablation).
        loco: the ``LocomotionController`` (its estimate in, the servo's references out).
        servo: the ``IbvsController``; ``supervisor``: the behaviours around it, or None for the
            paper's law alone.
        arm: the arm controller whose ``reference.set_command(q_arm_dot)`` takes the joint rates.
        camera: the camera model (ground-truth projection).  detector: ``vision.detectors`` detector
            (None for the ground-truth ablation).
        hidden: ``t -> bool``, the target occluded at ``t`` (no features then).
        features_hook: ``(t, pixels) -> pixels`` between the detector and the servo (fault
            injection), or None.
        grasp: the ``GraspController``, or None when the run does not grasp.

    After a tick: ``out`` (the servo's output), ``pixels`` and ``image`` (the measurement and the
    frame it came from, None when there was none), ``exposed_at`` (that frame's exposure time, s: the
    servo reads it with the camera's pose of then, ``servo.exposure``), ``base`` and ``joints`` (what the servo was
    given), ``grasp_just_closed``; over the run: ``frames_missing``, ``last_frame_t``.  ``holding``
    (set by the caller once the object is in the hand) stops the servo.
    """

    def __init__(self, world, loco, servo, arm, camera: PinholeCamera, *, supervisor=None, detector=None,
                 features: str = "image", hidden: Callable[[float], bool] | None = None,
                 features_hook: Callable[[float, np.ndarray | None], np.ndarray | None] | None = None,
                 grasp=None, open_width: float | None = None) -> None:
        if features not in FEATURE_SOURCES:
            from quadtrack.errors import ConfigError

            raise ConfigError(f"features must be one of {FEATURE_SOURCES}, got {features!r}")
        self.world, self.loco, self.servo, self.arm = world, loco, servo, arm
        self.supervisor, self.detector, self.camera = supervisor, detector, camera
        self.features, self.hidden, self.features_hook, self.grasp = features, hidden, features_hook, grasp
        self.open_width = open_width  # m: the opening held by a run without a grasp (None: as it is)
        self.dof = world.desc.arm.dof
        self.holding = False
        self.out: IbvsOutput | None = None
        self.pixels = self.image = None
        self.exposed_at: float | None = None
        self.base: BaseState | None = None
        self.joints = None
        self.grasp_just_closed = False
        self.frames_missing = 0
        self.last_frame_t = -np.inf
        if features == "image" and detector is not None:
            # where the world makes its frames off the loop's thread, it detects there too
            offload = getattr(world, "detect_frames_with", None)
            if offload is not None:
                offload(detector)

    def tick(self, t: float, dt: float, runner) -> bool:
        """One servo period at time ``t`` (s), ``dt`` (s) since the last; ``runner`` holds the safe stop.
        False (nothing done) while the estimator has no estimate yet."""
        est = self.loco.estimate
        if est is None:
            return False
        self.base = base = BaseState(R_I_B=est.R_I_B, omega_B=est.omega_body, v_B=est.velocity, p_B=est.position)
        self.joints = joints = self.world.read_joints()
        # the servo keeps tracking while the fingers close; once the object is in the hand (let go
        # from its carrier) it has done its job: hold still, stop looking
        self.pixels = self.image = self.exposed_at = None
        out = self.out
        try:  # a fault in the servo latches the safe stop, it never ends the run
            if self.holding or runner.safe_stop is not None:
                out = stopped_output(out, self.dof)
            else:
                hidden = self.hidden is not None and self.hidden(t)
                self.pixels, self.image = self._measure(hidden)
                if self.features_hook is not None:
                    self.pixels = self.features_hook(t, self.pixels)
                if self.supervisor is None:
                    out = self.servo.step(t, dt, self.pixels, base, joints.q_arm, exposed_at=self.exposed_at)
                else:
                    grasping = self.grasp is not None and self.grasp.closed
                    out = self.supervisor.step(t, dt, self.pixels, base, joints.q_arm, grasping,
                                               exposed_at=self.exposed_at)
            self.loco.set_world_velocity_command(out.command.v_B, float(out.command.omega_B[2]))
            self.loco.set_posture(*out.posture)
            self.arm.reference.set_command(out.command.q_arm_dot)
        except Exception as exc:  # noqa: BLE001
            runner.latch_exception(t, "servo", exc, joints)
            out = stopped_output(out, self.dof)
        self.out = out
        self.grasp_just_closed = False
        if self.grasp is not None:
            # the grasp metric ||L_t^-1 e|| (m): how far the end effector is from the grasp point
            metric = None if out.lost else float(np.linalg.norm(inv3(out.L_t) @ out.e))
            was_closed = self.grasp.closed
            self.world.set_gripper(self.grasp.update(t, metric, out.command.arm_active, joints.gripper_opening))
            self.grasp_just_closed = self.grasp.closed and not was_closed
        elif self.open_width is not None:
            self.world.set_gripper(self.open_width)
        return True

    def _measure(self, hidden: bool):
        """Feature pixels (or None) and the image they came from (None for the ground-truth ablation).
        While the target is ``hidden`` there are none."""
        if self.features == "ground-truth":
            return (None if hidden else true_pixels(self.world, self.camera)), None
        if self.features == "points":
            points = self.world.read_features()
            if points is None or points.t <= self.last_frame_t:
                self.frames_missing += 1
                return None, None
            self.last_frame_t = self.exposed_at = points.t
            return (None if hidden else points.pixels), None
        frame = self.world.read_camera()
        # none arrived, a stale camera's old frame again, or a corrupt one: no measurement
        if frame is None or frame.t <= self.last_frame_t or not is_rgb_image(frame.image):
            self.frames_missing += 1
            return None, None
        self.last_frame_t = self.exposed_at = frame.t
        if hidden:
            return None, frame.image
        # a frame the world's camera worker already detected in (the same detector): its result
        if getattr(frame, "detected_by", None) is self.detector:  # sim.camera_worker.DetectedFrame
            return frame.detected, frame.image
        found = self.detector.detect(frame.image)
        return found, frame.image
