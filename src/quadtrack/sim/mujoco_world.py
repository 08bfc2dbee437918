"""The MuJoCo simulation of the quadruped manipulator and its moving target.

:class:`MujocoWorld` implements the :class:`~quadtrack.sim.robot_interface.Robot` interface (what a
controller may use) and keeps ground truth behind :attr:`MujocoWorld.ground_truth` (metrics and
named ablations only).

Stepping uses MuJoCo's split step so that, between calls to :meth:`MujocoWorld.step`, positions,
velocities, sensors and the target's pose all refer to the same time ``data.time``: the step
integrates (``mj_step2``), moves the target's mocap body along its motion, then recomputes the
kinematics and the position/velocity sensors (``mj_step1``).  The accelerometer is the one sensor
computed inside the integration, so it lags by one physics step.

Example::

    world = MujocoWorld(motion, desc, world_config)    # or experiments.scenarios.scenario_world("line-0.3")
    while world.time() < 1.0:
        joints, imu = world.read_joints(), world.read_imu()
        world.set_leg_torques(tau_legs)                # (12,) N m, FR, FL, RR, RL x (hip, thigh, calf)
        world.set_arm_torques(tau_arm)                 # (6,) N m
        world.step()                                   # one physics step (world.dt s)
    frame = world.read_camera()                        # CameraFrame(t, image (480, 640, 3)) or None
    corners = world.ground_truth.marker_corners()      # (4, 4, 3) m, metrics/ablations only
"""

from __future__ import annotations

from collections import deque

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.geometry import quat_to_matrix, rot_z
from quadtrack.jit import clip_into
from quadtrack.mujoco_runtime import import_mujoco
from quadtrack.robot.camera_frames import opencv_from_mujoco
from quadtrack.robot.description import RobotDescription
from quadtrack.robot.model import RobotModel
from quadtrack.sim.camera_worker import CameraWorker, Capture, PendingFrame
from quadtrack.sim.robot_interface import Robot
from quadtrack.sim.scene import build_model, stand
from quadtrack.sim.sensor_models import ImuErrors, PixelNoise, apply_mismatch, camera_delay, quantise
from quadtrack.sim.target_motion import TargetMotion
from quadtrack.sim.target_scene import feature_offsets, marker_corner_offsets
from quadtrack.sim.world_config import WorldConfig
from quadtrack.state import CameraFrame, ImuReading, JointReading


class MujocoWorld(Robot):
    """Robot, ground and target in MuJoCo.

    Args:
        motion: the target's grasp-point motion (world frame).
        desc: robot description (default the robot's own).
        world: world configuration (default :class:`WorldConfig`).
        onboard_sees_arm: render the arm in the onboard camera (physical; ``False`` is an ablation
            that removes arm occlusions from the image).
        robot: the robot (its MjSpec and the names of its elements; default ``robot.catalog``'s
            default robot).
    """

    def __init__(self, motion: TargetMotion, desc: RobotDescription | None = None,
                 world: WorldConfig | None = None, onboard_sees_arm: bool = True, robot: RobotModel | None = None):
        from quadtrack.robot.catalog import default_robot

        self.mujoco = import_mujoco()
        self.robot = robot or default_robot()
        self.names = self.robot.names
        self.desc = desc or self.robot.description
        self.world = world or WorldConfig()
        self.motion = motion
        self.onboard_sees_arm = onboard_sees_arm
        self.model = build_model(self.desc, self.world, motion.position(0.0), self.robot)
        self._index()
        #: the mismatch drawn for this world (empty for the nominal one): ``sensor_models.apply_mismatch``
        self.mismatch = apply_mismatch(self.model, self.world, self._robot_bodies, self._object_body,
                                       self._object_geom, self._ground_geom)
        self.data = self.mujoco.MjData(self.model)
        if self.mismatch:
            self.mujoco.mj_setConst(self.model, self.data)
        self._ctrl = self.data.ctrl
        self._carrier_pos = self.data.mocap_pos[self.target_mocap]  # a view: MjData's arrays stay put
        self._renderers: dict[tuple[int, int], object] = {}
        self._camera_worker: CameraWorker | None = None
        pixel = self.world.noise.pixel
        self._pixel_noise = PixelNoise(pixel, self.world.seed) if pixel > 0 else None
        self.ground_truth = GroundTruth(self)
        self.reset()

    # ----------------------------------------------------------------------------- model indices
    def _index(self) -> None:
        m, mj, names = self.model, self.mujoco, self.names
        self.leg_joints = list(names.leg_joints)
        self.arm_joints = list(names.arm_joints)
        self._leg_qadr = np.array([m.joint(n).qposadr[0] for n in self.leg_joints])
        self._leg_vadr = np.array([m.joint(n).dofadr[0] for n in self.leg_joints])
        self._arm_qadr = np.array([m.joint(n).qposadr[0] for n in self.arm_joints])
        # the arm joints' dof addresses (into qvel, qfrc_*), (dof,)
        self.arm_dof_adr = np.array([m.joint(n).dofadr[0] for n in self.arm_joints])
        self._grip_qadr = np.array([m.joint(n).qposadr[0] for n in names.gripper_joints])
        self._leg_act = np.array([m.actuator(n).id for n in names.leg_motors])
        self._arm_act = np.array([m.actuator(n).id for n in names.arm_motors])
        self._grip_act = np.array([m.actuator(n).id for n in names.gripper_servos])
        self._leg_limit = m.actuator_ctrlrange[self._leg_act, 1].copy()
        self._arm_limit = m.actuator_ctrlrange[self._arm_act, 1].copy()
        self._arm_shape = (len(self.arm_joints),)
        self._mj_step1, self._mj_step2 = mj.mj_step1, mj.mj_step2

        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_gyro, self._s_acc = sensor(names.gyro_sensor), sensor(names.accelerometer_sensor)
        self._s_quat = sensor(names.orientation_sensor)
        n_arm = len(self.arm_joints)
        pos = np.array([sensor(n).start for n in names.position_sensors])  # legs, arm, gripper
        vel = np.array([sensor(n).start for n in names.velocity_sensors])
        self._s_leg_pos, self._s_leg_vel = pos[:12], vel[:12]
        self._s_arm_pos, self._s_arm_vel = pos[12:12 + n_arm], vel[12:12 + n_arm]
        self._s_grip = pos[12 + n_arm:]
        # all encoders in one gather (legs q, dq, arm q, dq, fingers), then split by views
        self._s_joints = np.concatenate([self._s_leg_pos, self._s_leg_vel, self._s_arm_pos, self._s_arm_vel,
                                         self._s_grip])
        self._joint_split = (slice(0, 12), slice(12, 24), slice(24, 24 + n_arm), slice(24 + n_arm, 24 + 2 * n_arm),
                             slice(24 + 2 * n_arm, 24 + 2 * n_arm + len(self._s_grip)))
        self._grip_law = self.desc.gripper.law  # opening <-> finger joint values (robot.gripper)
        grip_j = [m.joint(n).id for n in names.gripper_joints]
        # fingers start from the keyframe the mapping names, else inside their range (qpos0 is 0,
        # outside some models' finger ranges)
        start = self.desc.gripper.start
        self._grip_start = np.array(start) if start else np.array(
            [np.clip(m.qpos0[m.jnt_qposadr[j]], *m.jnt_range[j]) if m.jnt_limited[j] else m.qpos0[m.jnt_qposadr[j]]
             for j in grip_j])
        self.base_body = m.body(names.base_body).id
        self.target_mocap = int(m.body_mocapid[m.body("target").id])
        base = self.base_body
        self._robot_bodies = [b for b in range(m.nbody) if int(m.body_rootid[b]) == base]
        self._object_body = m.body("target_object").id
        self._object_geom = m.geom("target_object_geom").id
        self._ground_geom = m.geom("ground").id
        self.ee_site = m.site(names.end_effector_site).id
        self.arm_base_body = m.body(names.arm_base_body).id
        self.onboard_camera = m.camera(names.onboard_camera).id
        self.third_person_camera = m.camera(names.third_person_camera).id
        self.target_weld = m.equality("target_hold").id
        self.foot_geoms = np.array([m.geom(n).id for n in names.foot_geoms])
        del mj

    # ----------------------------------------------------------------------------- simulation
    @property
    def dt(self) -> float:
        """Physics step (s)."""
        return float(self.model.opt.timestep)

    def reset(self, q_legs: np.ndarray | None = None, q_arm: np.ndarray | None = None) -> None:
        """Time 0: body at the nominal height, legs standing, arm at its ready pose, target at its start.

        Args:
            q_legs: leg joint angles (rad), (12,); default ``desc.standing_leg_pose``.
            q_arm: arm joint angles (rad), (dof,); default ``desc.arm.ready_pose``.
        """
        mj, m, d = self.mujoco, self.model, self.data
        mj.mj_resetData(m, d)
        stand(d.qpos, self.desc, self._leg_qadr, self._arm_qadr, q_legs, q_arm)
        d.qpos[self._grip_qadr] = self._grip_start
        p0 = self.motion.position(0.0)
        free = m.joint("target_object_free").qposadr[0]
        d.qpos[free:free + 3] = p0
        yaw = float(self.motion.yaw)
        q_yaw = (np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw))  # the target frame's heading
        d.qpos[free + 3:free + 7] = q_yaw
        d.mocap_pos[self.target_mocap] = p0
        d.mocap_quat[self.target_mocap] = q_yaw
        d.eq_active[self.target_weld] = 1
        self.set_gripper(0.5 * self.desc.gripper.max_opening)
        mj.mj_forward(m, d)
        self._rng = np.random.default_rng(self.world.seed)
        if self._camera_worker is not None:
            self._camera_worker.drain()  # the frames in flight belong to the run before
        # (time it arrives, time it was exposed, the frame or the worker's pending frame)
        self._frames: deque[tuple[float, float, CameraFrame | PendingFrame]] = deque()
        self._captured = 0  # frames exposed so far: the next one's index (its pixel noise stream)
        # no draw at all for ideal IMUs: the noise sequence of the other sensors stays as it was
        self._imu_errors = None if self.world.noise.imu_ideal else ImuErrors(self.world.noise, self._rng)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the commands currently set."""
        m, d = self.model, self.data
        step1, step2, position_into = self._mj_step1, self._mj_step2, self.motion.position_into
        carrier = self._carrier_pos
        # step2 integrates to t + dt, the carrier moves there, step1 computes positions and sensors at
        # t + dt: what is read between steps is consistent with data.time
        for _ in range(n):
            step2(m, d)
            position_into(d.time, carrier)
            step1(m, d)

    def release_target(self) -> None:
        """Detach the graspable object from its carrier (after a grasp it is held only by the fingers)."""
        self.data.eq_active[self.target_weld] = 0

    # ----------------------------------------------------------------------------- Robot interface
    def time(self) -> float:
        return float(self.data.time)

    @property
    def noise_state(self) -> dict:
        """The state of the sensor-noise and frame-drop generator and the index of the next frame
        (its pixel noise), for a caller that reads the sensors without wanting to change the run's
        noise sequence (restore it by assigning it back)."""
        return {"generator": self._rng.bit_generator.state, "frames": self._captured}

    @noise_state.setter
    def noise_state(self, state: dict) -> None:
        self._rng.bit_generator.state = state["generator"]
        self._captured = state["frames"]

    def _noisy(self, x: np.ndarray, std: float) -> np.ndarray:
        return x + self._rng.normal(0.0, std, size=x.shape) if std > 0 else x

    def read_imu(self) -> ImuReading:
        """Gyro and accelerometer with their biases and noise (``world.noise``); the orientation only
        when the IMU reports one (``noise.imu_orientation``), else ``quat`` is None."""
        s, nz, t = self.data.sensordata, self.world.noise, float(self.data.time)
        gyro, accel = s[self._s_gyro].copy(), s[self._s_acc].copy()
        if self._imu_errors is not None:
            gyro, accel = self._imu_errors.apply(t, gyro, accel)
        return ImuReading(t, gyro, accel, s[self._s_quat].copy() if nz.imu_orientation else None)

    def read_joints(self) -> JointReading:
        """Encoders: angles rounded to ``noise.joint_resolution``, rates with their noise rounded to
        ``noise.joint_rate_resolution`` (and optional white noise on both)."""
        nz = self.world.noise
        v = self.data.sensordata[self._s_joints]
        a, b, c, e, g = self._joint_split
        q_legs, dq_legs, q_arm, dq_arm = v[a], v[b], v[c], v[e]
        if not nz.joints_ideal:
            q_legs, dq_legs = self._noisy(q_legs, nz.joint_pos), self._noisy(dq_legs, nz.joint_vel)
            q_arm, dq_arm = self._noisy(q_arm, nz.joint_pos), self._noisy(dq_arm, nz.joint_vel)
            q_legs, q_arm = quantise(q_legs, nz.joint_resolution), quantise(q_arm, nz.joint_resolution)
            dq_legs, dq_arm = quantise(dq_legs, nz.joint_rate_resolution), quantise(dq_arm, nz.joint_rate_resolution)
        grip = v[g]
        return JointReading(float(self.data.time), q_legs, dq_legs, q_arm, dq_arm, self._grip_law.opening(grip))

    @property
    def renders_async(self) -> bool:
        """Whether the frames are made on the camera worker (``sim.camera_worker``):
        ``render_async`` is ``"auto"`` and a frame is never delivered at its own exposure
        (``camera_timing.latency > 0``), so it is needed one servo period later at the earliest."""
        return self.world.render_async == "auto" and self.world.camera_timing.latency > 0

    def detect_frames_with(self, detector) -> bool:
        """Have the camera worker run ``detector`` on each frame it makes (the frame carries the
        result: ``camera_worker.DetectedFrame``); False (nothing changed) when the frames are made in
        the loop."""
        if not self.renders_async:
            return False
        self._worker().detect_with(detector)
        return True

    def _worker(self) -> CameraWorker:
        if self._camera_worker is None:
            cam = self.desc.camera
            noise = None if self._pixel_noise is None else self._pixel_noise.apply
            self._camera_worker = CameraWorker(
                self.mujoco, self.model, self._render_onboard_from,
                lambda: self.mujoco.Renderer(self.model, height=cam.height, width=cam.width), noise)
        return self._camera_worker

    @property
    def camera_worker(self) -> CameraWorker | None:
        """The camera worker, once it has started (its ``seconds`` and ``frames``), else None."""
        return self._camera_worker

    def read_camera(self) -> CameraFrame | None:
        """Expose a frame now; deliver the newest one that has arrived: a frame arrives
        ``camera_timing.latency + U(0, latency_jitter)`` s after its exposure, and older frames are
        discarded with it.

        A delivered frame is lost with probability ``camera_timing.drop_probability``.  With
        :attr:`renders_async` the frame is made on the camera worker and waited for only when it
        is delivered; the random draws here (jitter, drop) are the same, in the same order (a
        renderer that fails raises then, at the delivery, not at the exposure).
        """
        timing, now, k = self.world.camera_timing, self.time(), self._captured
        self._captured += 1
        if self.renders_async:
            exposed: CameraFrame | PendingFrame = self._worker().submit(Capture.of(self.data, k))
        else:
            image = self.render_onboard()
            exposed = CameraFrame(now, image if self._pixel_noise is None else self._pixel_noise.apply(image, k))
        self._frames.append((now + camera_delay(timing, self._rng), now, exposed))
        ready = None
        for arrival, t, frame in self._frames:
            if arrival <= now + 1e-9:
                ready = (t, frame)  # the newest exposure among the arrived ones (frames are in exposure order)
        if ready is not None:
            while self._frames and self._frames[0][1] <= ready[0]:
                self._frames.popleft()
        if ready is None or (timing.drop_probability > 0 and self._rng.random() < timing.drop_probability):
            return None
        frame = ready[1]
        return frame.result() if isinstance(frame, PendingFrame) else frame

    def set_leg_torques(self, tau: np.ndarray) -> None:
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (12,):
            raise ConfigError(f"leg torques must have shape (12,), got {tau.shape}")
        clip_into(self._ctrl, self._leg_act, tau, self._leg_limit)

    def set_arm_torques(self, tau: np.ndarray) -> None:
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self._arm_shape:
            raise ConfigError(f"arm torques must have shape {self._arm_shape}, got {tau.shape}")
        clip_into(self._ctrl, self._arm_act, tau, self._arm_limit)

    def set_gripper(self, opening: float) -> None:
        """Command the opening (m, 0 closes; clipped to ``[0, max_opening]``): each finger joint's servo
        to its value at that opening (``robot.gripper.GripperLaw``)."""
        self.data.ctrl[self._grip_act] = self._grip_law.targets(opening)

    # ----------------------------------------------------------------------------- rendering
    def _renderer(self, width: int, height: int):
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = self.mujoco.Renderer(self.model, height=height, width=width)
        return self._renderers[key]

    def render_onboard(self) -> np.ndarray:
        """The onboard camera image now, (height, width, 3) uint8 RGB, without noise or latency."""
        cam = self.desc.camera
        return self._render_onboard_from(self._renderer(cam.width, cam.height), self.data)

    def _render_onboard_from(self, renderer, data) -> np.ndarray:
        """The onboard image of ``data`` (an ``MjData`` of this model) with ``renderer``."""
        option = self.mujoco.MjvOption()
        option.geomgroup[self.names.arm_geom_group] = int(self.onboard_sees_arm)
        renderer.update_scene(data, camera=self.onboard_camera, scene_option=option)
        return renderer.render().copy()

    def render_third_person(self) -> np.ndarray:
        """The third-person camera image (``world.third_person_size``), (h, w, 3) uint8 RGB."""
        w, h = self.world.third_person_size
        r = self._renderer(w, h)
        r.update_scene(self.data, camera=self.third_person_camera)
        return r.render().copy()

    def close(self) -> None:
        """Release the OpenGL contexts (the camera worker's after its frames in flight)."""
        if self._camera_worker is not None:
            self._camera_worker.close()
            self._camera_worker = None
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> MujocoWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class GroundTruth:
    """True state of the simulated world — for metrics, plots and explicit ablations only.

    All positions in the world frame (m), rotations ``R_I_X`` (3, 3), at the time ``world.time()``.
    """

    def __init__(self, sim: MujocoWorld):
        self._sim = sim

    @property
    def _d(self):
        return self._sim.data

    def base_position(self) -> np.ndarray:
        """Body frame origin (3,)."""
        return self._d.qpos[0:3].copy()

    def base_rotation(self) -> np.ndarray:
        """``R_I_B`` (3, 3)."""
        return quat_to_matrix(self._d.qpos[3:7])

    def base_linear_velocity(self) -> np.ndarray:
        """Velocity of the body origin in the world frame (m/s), (3,)."""
        return self._d.qvel[0:3].copy()

    def base_angular_velocity(self) -> np.ndarray:
        """Angular velocity in the body frame (rad/s), (3,)."""
        return self._d.qvel[3:6].copy()

    def target_position(self) -> np.ndarray:
        """Grasp point ``O_T`` (3,)."""
        return self._d.mocap_pos[self._sim.target_mocap].copy()

    def target_velocity(self) -> np.ndarray:
        """Grasp point velocity (m/s), (3,) (from the prescribed motion)."""
        return np.asarray(self._sim.motion.velocity(self._sim.time()), dtype=float)

    def object_position(self) -> np.ndarray:
        """Centre of the graspable object (3,) (equals the grasp point until it is released and moved)."""
        return self._d.xpos[self._sim.model.body("target_object").id].copy()

    def feature_points(self) -> np.ndarray:
        """The four feature points (marker centres) (4, 3)."""
        return self.target_position()[None, :] + feature_offsets(self._sim.world) @ self._R_I_T().T

    def marker_corners(self) -> np.ndarray:
        """Corners of markers 0..3 in ArUco order (4 markers, 4 corners, 3)."""
        return self.target_position()[None, None, :] + marker_corner_offsets(self._sim.world) @ self._R_I_T().T

    def _R_I_T(self) -> np.ndarray:
        """The target frame's orientation (3, 3): its fixed heading about z."""
        return rot_z(self._sim.motion.yaw)

    def end_effector_position(self) -> np.ndarray:
        """End effector E (DH frame 6) (3,)."""
        return self._d.site_xpos[self._sim.ee_site].copy()

    def end_effector_rotation(self) -> np.ndarray:
        """``R_I_E`` (3, 3)."""
        return self._d.site_xmat[self._sim.ee_site].reshape(3, 3).copy()

    def arm_base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) and ``R_I_S`` (3, 3) of the arm base frame S."""
        b = self._sim.arm_base_body
        return self._d.xpos[b].copy(), self._d.xmat[b].reshape(3, 3).copy()

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Optical centre (3,) and ``R_I_C`` (3, 3) of the onboard camera, OpenCV axes."""
        c = self._sim.onboard_camera
        R_I_M = self._d.cam_xmat[c].reshape(3, 3)
        return self._d.cam_xpos[c].copy(), opencv_from_mujoco(R_I_M)

    def foot_positions(self) -> np.ndarray:
        """Foot sphere centres (4, 3) in FR, FL, RR, RL order."""
        return self._d.geom_xpos[self._sim.foot_geoms].copy()

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot touches the ground, (4,) bool."""
        d, m = self._d, self._sim.model
        ground = m.geom("ground").id
        feet = set(self._sim.foot_geoms.tolist())
        out = np.zeros(4, dtype=bool)
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
            if ground in (g1, g2):
                other = g2 if g1 == ground else g1
                if other in feet:
                    out[self._sim.foot_geoms.tolist().index(other)] = True
        return out

