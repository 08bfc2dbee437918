"""The paper's closed loop in full dynamics: MuJoCo quadruped manipulator, rendered camera images.

Rates (the run's ``rates`` block, ``sim.rates``), all run by ``sim.runner.MultiRateRunner``:
physics 1 kHz; estimator 400 Hz, MPC 100 Hz, leg torques and the arm's computed torque 500 Hz;
camera, detector, servo and observer 30 Hz (``sim.servo_loop``).  Each loop holds its
output until its next tick.  This module builds the controllers and the world, and measures.

What the controller sees: the rendered onboard image (or, as the named ablation
``features="ground-truth"``, the true feature points projected through the camera model), the
IMU and the joint encoders.  The servo's base state is the locomotion estimator's.  Ground truth
is read only to log metrics and, in grasp scenarios, to let the simulated object go from its
carrier once the fingers have closed on it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtrack import jit
from quadtrack.arm.computed_torque import ComputedTorqueArm
from quadtrack.arm.dynamics_model import ControllerDynamics
from quadtrack.arm.grasp import GraspController
from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.experiments.measure.walk_metrics import PositionDrift, RunningRms
from quadtrack.experiments.run.config import RunConfig, runner_config
from quadtrack.experiments.run.controller_stack import build_controller, build_supervisor
from quadtrack.locomotion.mpc import STATUS_OK
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.catalog import resolve_robot
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotModel
from quadtrack.sim.fall import fallen_now
from quadtrack.sim.servo_loop import ServoLoop, true_pixels
from quadtrack.sim.target_motion import motion_from_dict
from quadtrack.state import BaseState
from quadtrack.vision.camera import PinholeCamera

#: A held object stays within this distance (m) of the end effector.
HELD_DISTANCE = 0.04


@dataclass
class DynamicOutcome:
    """What a dynamic run adds to the kinematic metrics."""

    fell: bool = False
    safe_stop: str | None = None
    grasp_closed_at: float | None = None
    released_at: float | None = None
    grasp_error_m: float | None = None
    grasp_success: bool | None = None
    grasp_attempts: int = 0
    mpc_ms: list[float] = field(default_factory=list)
    mpc_failures: int = 0
    frames_missing: int = 0
    last_frame_t: float = -np.inf
    faults: dict | None = None  # with injected faults: {"injected": [...], "violations": [...]}
    estimator_velocity_rmse_mps: float = float("nan")
    estimator_position_drift_fraction: float | None = None
    model_mismatch: dict = field(default_factory=dict)
    warmup_s: float = 0.0
    camera_worker: dict | None = None  # frames made on the camera worker: their count and seconds per stage
    loop_thread_cpu_s: float = 0.0  # CPU time of the loop's own thread over the loop (s)


def _detector(config: RunConfig, sim_world):
    """The feature detector, told the marker board's planar layout (not its depth)."""
    from quadtrack.sim.target_scene import feature_offsets
    from quadtrack.vision.detectors import make_detector

    if config.detector == "bbox":
        return make_detector("bbox")
    F = feature_offsets(sim_world)  # seen from the robot (-x): image right is -y, up is +z
    return make_detector("markers", centres=np.column_stack([-F[:, 1], F[:, 2]]), marker_side=sim_world.marker_side)


def run_dynamic(config: RunConfig, robot: RobotDescription | None = None,
                out_dir: Path | None = None, recorder=None, clock=None) -> tuple[RunLog, float, DynamicOutcome]:
    """Run the closed loop; returns the 30 Hz log, the wall time (s) and the dynamic outcome.

    A grasp run ends as soon as the grasp has been judged (``hold_time`` after the release).
    ``recorder`` (``experiments.recording.Recording``) is given each logged servo tick.  ``clock``
    (``sim.stage_clock.StageClock``, or None): time every stage of the loop in it (a profile).
    """
    from quadtrack.locomotion.blas_threads import limit_blas_threads

    limit_blas_threads(1)  # small matrices: BLAS threads cost more than they save (locomotion.blas_threads)
    robot = robot or config.robot
    model = resolve_robot(config.robot_model)
    world, injector, sim_cfg = build_world(config, robot, model)
    stack = build_stack(config, robot, world, sim_cfg, model, injector)
    outcome = DynamicOutcome()
    if out_dir is not None:
        from quadtrack.experiments.debug.nan_dump import dump_on_non_finite

        stack.runner.on_safe_stop = dump_on_non_finite(config, world, stack.runner, out_dir)
    outcome.warmup_s = warm_up_kernels(config, robot, world)
    ticks = ServoTickLog(config, world, stack, outcome, out_dir, recorder)
    on_tick, done = ticks.on_servo_tick, ticks.done
    if clock is not None:
        from quadtrack.sim.stage_clock import instrument_runner

        instrument_runner(clock, stack.runner)
        on_tick, done = clock.timed(on_tick, "logging"), clock.timed(done, "fall check")
        if ticks.video is not None:
            clock.wrap(ticks.video, "append", "video encode")
            clock.wrap(world, "render_third_person", "video render")
        clock.start()
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        stack.runner.run(config.duration, on_tick, done)
    finally:
        ticks.close()
    wall = time.perf_counter() - start
    outcome.loop_thread_cpu_s = time.thread_time() - cpu
    if clock is not None:
        clock.stop()
    ticks.finish()
    worker = getattr(world, "camera_worker", None)
    if worker is not None:
        worker.drain()
        outcome.camera_worker = {"frames": worker.frames, "waits": worker.waits,
                                 **{f"{k}_s": v for k, v in worker.seconds.items()}}
    world.close()
    return ticks.log, wall, outcome


def build_world(config: RunConfig, robot: RobotDescription, model: RobotModel):
    """The run's ``MujocoWorld`` (wrapped by the fault injector when the run injects faults), the
    injector (or None) and the world's configuration (a bounding-box detector sees an object)."""
    import dataclasses

    from quadtrack.sim.mujoco_world import MujocoWorld

    sim_cfg = config.sim
    if config.detector == "bbox" and sim_cfg.target_kind == "markers":
        sim_cfg = dataclasses.replace(sim_cfg, target_kind="object")
    world = MujocoWorld(motion_from_dict(config.target), robot, dataclasses.replace(sim_cfg, seed=config.seed),
                        robot=model)
    injector = None
    if config.faults:  # at the robot's interface and through hooks on the controllers (sim.faults)
        from quadtrack.sim.faults import FaultInjector

        injector = FaultInjector(config.faults, config.seed)
        world = injector.wrap(world)
    return world, injector, sim_cfg


class ServoTickLog:
    """What the experiment measures at each servo tick (the 30 Hz log, the grasp's outcome, the
    estimator's errors, the video and the recording) and, after the run, the outcome's figures."""

    def __init__(self, config: RunConfig, world, stack: ControllerStack, outcome: DynamicOutcome,
                 out_dir: Path | None, recorder) -> None:
        self.config, self.world, self.stack, self.outcome, self.recorder = config, world, stack, outcome, recorder
        self.motion = motion_from_dict(config.target)
        n_steps = int(round(config.duration / world.dt))
        # streamed to disk in chunks when there is a folder for it: a long run's memory stays flat
        self.log = RunLog(n_steps // stack.runner.servo_every + 1, world.desc.arm.dof,
                          spool=None if out_dir is None else out_dir / ".log-spool")
        self.video = None
        if config.video and out_dir is not None:
            from quadtrack.sim.video import VideoWriter

            self.video = VideoWriter(out_dir / "video.mp4", fps=config.rates.servo_hz)
        self.k = 0
        self.est_err = RunningRms()
        self.drift = PositionDrift()  # estimated against true base position

    def on_servo_tick(self, t: float) -> None:
        """The grasp's outcome, the log row, the estimator's errors and the frames of this tick."""
        world, loop, loco, k = self.world, self.stack.servo_loop, self.stack.loco, self.k
        out, base, joints, est = loop.out, loop.base, loop.joints, loco.estimate
        holding = loop.holding  # as the servo saw it at this tick
        if loop.grasp is not None:
            _judge_grasp(t, loop.grasp, loop, world, self.outcome)
        gt = world.ground_truth
        # once grasped, "the target" is the object in the hand
        target = gt.object_position() if holding else gt.target_position()
        self.log.record(k, t=t, out=out, base=base, q_arm=joints.q_arm, ee=gt.end_effector_position(),
                        target=target, target_velocity=gt.target_velocity(), p_B=est.position, state=out.state,
                        visible=not self.motion.hidden_at(t) and true_pixels(world, self.stack.camera) is not None)
        mpc_ms = self.stack.runner.mpc_ms
        self.log.record_state(k, world, joints, loco.last_imu, loco.grf, mpc_ms[-1] if mpc_ms else np.nan,
                              loop.pixels, self.stack.servo.n_points)
        image = loop.image
        if self.recorder is not None:
            self.recorder.on_tick(world, self.log, k, image if image is not None or not self.recorder.wants_images
                                  else world.render_onboard())
        self.est_err.add(np.linalg.norm(est.velocity - gt.base_linear_velocity()))
        self.drift.add(est.position, gt.base_position())
        self.k += 1
        if self.video is not None:
            from quadtrack.sim.video import side_by_side

            onboard = image if image is not None else world.render_onboard()
            self.video.append(side_by_side(onboard, world.render_third_person()))

    def done(self) -> bool:
        """Checked after each servo tick's physics step (``sim.fall``, relative to the robot's standing
        height): a fallen base stays down for far longer than a tick; a judged grasp leaves nothing to
        measure."""
        gt = self.world.ground_truth
        if fallen_now(gt, self.world.desc.nominal_height, self.config.fall):
            self.outcome.fell = True
        return self.outcome.grasp_success is not None

    def close(self) -> None:
        if self.video is not None:
            self.video.close()

    def finish(self) -> None:
        """The outcome's figures from the runner, the servo loop and the measurements (after the run)."""
        outcome, runner, loop = self.outcome, self.stack.runner, self.stack.servo_loop
        self.log.truncate(self.k)
        outcome.frames_missing, outcome.last_frame_t = loop.frames_missing, loop.last_frame_t
        outcome.safe_stop = None if runner.safe_state is None else runner.safe_state.to_dict()
        outcome.grasp_attempts = 0 if loop.grasp is None else loop.grasp.attempts
        injector = self.stack.injector
        if injector is not None:
            outcome.faults = injector.report()
        outcome.mpc_ms = runner.mpc_ms
        outcome.mpc_failures = sum(s != STATUS_OK for s in runner.mpc_status)
        outcome.estimator_velocity_rmse_mps = self.est_err.value()
        outcome.model_mismatch = self.world.mismatch
        outcome.estimator_position_drift_fraction = self.drift.fraction()
        if loop.grasp is not None and outcome.grasp_success is None:
            outcome.grasp_success = False


@dataclass
class ControllerStack:
    """The controllers of a full-dynamics run wired to a robot: what ``build_stack`` returns.

    Attributes: loco (``LocomotionController``), servo (``IbvsController``), servo_loop
    (``sim.servo_loop.ServoLoop``, 30 Hz), runner (``sim.runner.MultiRateRunner``, every rate),
    camera (the camera model), injector (the fault injector attached, or None).
    """

    loco: object
    servo: object
    servo_loop: ServoLoop
    runner: object
    camera: PinholeCamera
    injector: object = None


def build_stack(config: RunConfig, robot: RobotDescription, world, sim_cfg, model: RobotModel | None = None,
                injector=None) -> ControllerStack:
    """The one place the controller stack is built: locomotion, servo and behaviours, the arm's
    computed torque, the servo loop and the multi-rate runner, driving ``world``.

    ``world`` is anything with the ``Robot`` interface plus ``step()``, ``dt`` and ``desc``: the
    ``MujocoWorld`` in process, or a robot reached over ROS 2 (``quadtrack.ros2``).  ``sim_cfg``: the
    world's configuration (the marker layout the detector is told).  ``injector``: the fault
    injector whose controller hooks to attach, or None.
    """
    from quadtrack.sim.runner import MultiRateRunner

    loco, servo, dyn, arm = build_controllers(config, robot, model)
    supervisor = build_supervisor(config, robot, servo)
    if injector is not None:
        injector.attach(loco, servo, arm)
    detector = _detector(config, sim_cfg) if config.features == "image" else None
    camera = PinholeCamera(robot.camera)
    grasp = GraspController(config.grasp_config) if config.grasp else None
    motion = motion_from_dict(config.target)
    servo_loop = ServoLoop(world, loco, servo, arm, camera, supervisor=supervisor, detector=detector,
                           features=config.features, hidden=motion.hidden_at,
                           features_hook=None if injector is None else injector.features, grasp=grasp,
                           open_width=config.grasp_config.open_width)
    runner = MultiRateRunner(world, loco, runner_config(config), arm_controller=ArmTorqueLoop(dyn, arm, world.dt),
                             servo=servo_loop)
    return ControllerStack(loco, servo, servo_loop, runner, camera, injector)


class ArmTorqueLoop:
    """The arm's computed-torque law as the multi-rate runner's arm controller
    ``(t, joints, estimate) -> tau_arm (dof,)``, run at its torque rate: the controller's dynamics
    model updated from the estimate and the encoders, then the law over the time since its last
    tick (at least one physics step ``physics_dt``, s)."""

    def __init__(self, dyn: ControllerDynamics, arm: ComputedTorqueArm, physics_dt: float) -> None:
        self.dyn, self.arm, self.physics_dt = dyn, arm, physics_dt
        self.last_t: float | None = None

    def __call__(self, t: float, j, est) -> np.ndarray:
        dt_arm = 0.0 if self.last_t is None else t - self.last_t
        self.last_t = t
        self.dyn.update(est.position, est.R_I_B, est.velocity, est.omega_body, j.q_legs, j.dq_legs, j.q_arm, j.dq_arm)
        return self.arm.torques(max(dt_arm, self.physics_dt), j.q_arm, j.dq_arm)


def build_controllers(config: RunConfig, robot: RobotDescription, model: RobotModel | None = None):
    """The controller stack of a run: locomotion, visual servo, the arm's dynamics model (from
    ``model``'s spec, default the run's robot) and its computed-torque law."""
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.robot.model_reading import controller_description

    model = model or resolve_robot(config.robot_model)
    # the controller's models from the robot's compiled model, the same way for a built-in robot and a user's MJCF
    ctrl = controller_description(model, robot)
    loco = LocomotionController(ctrl, config.locomotion)
    servo = build_controller(ctrl, config)
    kin = ArmKinematics(ctrl.arm)
    dyn = ControllerDynamics(robot, model)
    arm = ComputedTorqueArm(dyn, np.array(ctrl.arm.ready_pose), kin.lower, kin.upper,
                            np.array(ctrl.arm_inertial.torque_limits), config.arm)
    return loco, servo, dyn, arm


def warm_up_kernels(config: RunConfig, robot: RobotDescription, world) -> float:
    """Run every controller loop once on throwaway copies (fresh estimator, MPC, arm model and
    servo, fed the world's readings at t = 0), so that the compiled kernels are loaded — or, on a
    machine's first run, compiled — before the timed loop starts.  The world is only read; the
    run itself starts from the same state as without it.  Returns the wall time it took (s)."""
    t0 = time.perf_counter()
    ctrl_before, noise_before = world.data.ctrl.copy(), world.noise_state  # (noisy readings draw)
    tau_arm = warm_up_controllers(config, robot, world.read_imu(), world.read_joints())
    world.set_arm_torques(tau_arm)
    world.set_leg_torques(np.zeros(12))
    world.data.ctrl[:] = ctrl_before
    world.noise_state = noise_before
    return time.perf_counter() - t0


def warm_up_controllers(config: RunConfig, robot: RobotDescription, imu, joints, pixels=None) -> np.ndarray:
    """The controllers' part of :func:`warm_up_kernels`: every loop once on throwaway copies, fed
    the readings ``imu`` and ``joints``; returns the throwaway arm torques (dof,).  A controller
    whose robot is in another process (``quadtrack.ros2``) calls it with the first readings, and
    with the first feature points ``pixels`` (m, 2) if it has them: then the servo's tracking path
    runs too (two ticks: the first measurement starts the track, the second corrects it), so that
    its first use in the loop on the wall clock loads nothing."""
    loco, servo, dyn, arm = build_controllers(config, robot)
    est = loco.update_estimator(imu, joints)

    def arm_loop() -> np.ndarray:
        dyn.update(est.position, est.R_I_B, est.velocity, est.omega_body, joints.q_legs, joints.dq_legs,
                   joints.q_arm, joints.dq_arm)
        return arm.torques(config.sim.timestep, joints.q_arm, joints.dq_arm)

    arm_compiled = jit.compile_aside(arm_loop)  # a first run: the arm's kernels on the other core
    loco.update_mpc(0.0)
    loco.leg_torques(0.0, joints)
    loco.walk.stance_trust(loco.walk.t0 + 0.01, loco.config.trust_window)  # the walking gait's kernels
    base = BaseState(R_I_B=est.R_I_B, omega_B=est.omega_body, v_B=est.velocity)
    servo.virtual.features(joints.q_arm, est.R_I_B)
    servo.step(0.0, config.rates.servo_dt, None, base, joints.q_arm)
    if pixels is not None:
        for k in (1, 2):
            servo.step(k * config.rates.servo_dt, config.rates.servo_dt, pixels, base, joints.q_arm)
    arm_compiled()
    return arm_loop()


def _judge_grasp(t: float, grasp: GraspController, loop: ServoLoop, world, outcome: DynamicOutcome) -> None:
    """The grasp's outcome from the truth: when the fingers closed and how far from the grasp point.
    Once the gripper says it holds something (``GraspController.held``, its fingers' opening
    ``settle`` s after closing), the carrier lets the object go, and ``hold_time`` after that the
    object must still be in the hand.  A miss (the gripper reopens) forgets the close."""
    gt = world.ground_truth
    if loop.grasp_just_closed:
        outcome.grasp_closed_at = t
        outcome.grasp_error_m = float(np.linalg.norm(gt.end_effector_position() - gt.target_position()))
    if outcome.grasp_closed_at is None:
        return
    if not grasp.closed and outcome.released_at is None:  # missed: the fingers reopened
        outcome.grasp_closed_at = outcome.grasp_error_m = None
        return
    if grasp.held and outcome.released_at is None:
        world.release_target()
        outcome.released_at = t
        loop.holding = True
    if outcome.grasp_success is None and outcome.released_at is not None \
            and t - outcome.released_at >= grasp.config.hold_time:
        held = np.linalg.norm(gt.object_position() - gt.end_effector_position()) <= HELD_DISTANCE
        outcome.grasp_success = bool(held)
