"""A run as MCAP with ROS 2 messages (``recording.mcap``): Foxglove and ``ros2 bag`` read it.

Messages are CDR-encoded by the project's one serializer (``recording.ros_messages``, rosbags:
the bytes the ROS 2 nodes of ``quadtrack.ros2`` send) against the ROS 2 Humble message
definitions, the same text ``ros2 bag record`` writes as the schema.  Stamps and log times are the
wall-clock time of the recording's start (``epoch_ns`` in the MCAP metadata ``quadtrack``) plus
the simulated time, so the viewers show a date, not 1970; the run's configuration is the MCAP
metadata ``config`` (``config_json``), whose ``recording`` settings (``RecordingConfig``) choose the
image rate, the JPEG quality and the chunks' compression.  One message per 30 Hz tick on each
topic of ``TOPICS`` but the images:

* ``/camera/image/compressed`` — the onboard image (JPEG of quality ``recording.jpeg_quality``),
  frame ``camera_optical`` (OpenCV axes), at ``recording.image_rate`` (the first tick with an image
  at or after each period; ``experiments.recording.settings`` says why 10 Hz by default);
* ``/camera/camera_info`` — the pinhole model (``K``, ``P``, no distortion) of each image;
* ``/joint_states`` — leg and arm encoders and the two fingers, position (rad, m), velocity
  (rad/s), effort (the actuators' joint forces, N m, N);
* ``/imu`` — orientation, angular velocity (rad/s), specific force (m/s^2), frame ``base``;
* ``/base/pose``, ``/target/pose``, ``/end_effector/pose`` — the simulator's poses, frame ``world``;
* ``/base/twist``, ``/target/twist``, ``/end_effector/twist`` — the simulator's velocities in the
  world frame (the end effector's: backward difference of its logged path);
* ``/target/twist_estimated`` — the observer's estimate ``v_T_hat`` (world frame);
* ``/markers`` — target and end-effector paths, as one new segment per tick (line strips of two
  points, ids 1, 2, ...; each stays), so a run's markers grow linearly with its length; the target's
  feature points (spheres, id 0, replaced each tick);
* ``/tf`` — a tree that follows the model's chain: each moving body (with a joint, or the target's
  carrier) relative to its parent body (``world`` for the roots);
* ``/tf_static`` — once: the bodies fixed to their parent, and ``camera_optical`` (OpenCV axes) on
  the camera's body;
* ``/robot_description`` — once: the robot's MJCF (``std_msgs/String``; ROS 2 tools that expect a
  URDF see the text);
* the controller's topics, as the controller node publishes them (``recording.controller_topics``,
  the one builder of both): the three command arrays (the commands the actuators hold at the tick,
  i.e. of the last physics step; the gripper's as the opening its servos hold), the target
  estimate, the body command, the behaviour with the visual error ``e`` and the servo's row, the
  MPC's last update time and its contact forces.  The loss ``reason`` is empty here (the log keeps
  it per episode, not per row); ``/quadtrack/base_estimate`` is the node's only (the log has no
  estimated yaw).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.experiments.recording import controller_topics as C
from quadtrack.experiments.recording.scene import body_names, matrix_to_xyzw, velocity, xyzw

#: topic -> ROS 2 message type
TOPICS = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/imu": "sensor_msgs/msg/Imu",
    "/base/pose": "geometry_msgs/msg/PoseStamped",
    "/target/pose": "geometry_msgs/msg/PoseStamped",
    "/end_effector/pose": "geometry_msgs/msg/PoseStamped",
    "/base/twist": "geometry_msgs/msg/TwistStamped",
    "/target/twist": "geometry_msgs/msg/TwistStamped",
    "/target/twist_estimated": "geometry_msgs/msg/TwistStamped",
    "/end_effector/twist": "geometry_msgs/msg/TwistStamped",
    "/markers": "visualization_msgs/msg/MarkerArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    **C.COMMAND_TYPES,
    **C.INTERNAL_TYPES,
}
#: ROS distribution whose message definitions are written as the schemas
DISTRO = "ROS2_HUMBLE"
ZERO9 = [0.0] * 9


def _vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q_xyzw) -> dict:
    return {"x": float(q_xyzw[0]), "y": float(q_xyzw[1]), "z": float(q_xyzw[2]), "w": float(q_xyzw[3])}


def _header(t: float, frame: str) -> dict:
    ns = int(round(t * 1e9))
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": frame}


def _transform(t: float, child: str, p, q_xyzw, parent: str = "world") -> dict:
    return {"header": _header(t, parent), "child_frame_id": child,
            "transform": {"translation": _vec(p), "rotation": _quat(q_xyzw)}}


def relative_pose(p_parent, R_parent, p_child, R_child) -> tuple[np.ndarray, np.ndarray]:
    """The child's pose in its parent's frame: ``(R_p^T (p_c - p_p), R_p^T R_c)``, (3,), (3, 3)."""
    R_parent = np.asarray(R_parent, float).reshape(3, 3)
    return R_parent.T @ (np.asarray(p_child, float) - p_parent), R_parent.T @ np.asarray(R_child, float).reshape(3, 3)


def _marker(t: float, ns: str, kind: int, points: np.ndarray, rgba, scale: float, marker_id: int = 0) -> dict:
    """A ``visualization_msgs/Marker`` drawing ``points`` (world frame); kind 4 line strip, 7 sphere list."""
    return {"header": _header(t, "world"), "ns": ns, "id": marker_id, "type": kind, "action": 0,
            "pose": {"position": _vec((0, 0, 0)), "orientation": _quat((0, 0, 0, 1))},
            "scale": _vec((scale, scale, scale)),
            "color": dict(zip("rgba", map(float, rgba), strict=True)),
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False,
            "points": [_vec(p) for p in points], "colors": [],
            "texture_resource": "", "texture": {"header": _header(t, ""), "format": "", "data": b""},
            "uv_coordinates": [], "text": "", "mesh_resource": "",
            "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False}


def _restamp(message, epoch_ns: int):
    """``message`` with every header stamp moved by ``epoch_ns`` (the wall-clock start)."""
    if isinstance(message, dict):
        out = {k: _restamp(v, epoch_ns) for k, v in message.items()}
        stamp = out.get("stamp")
        if isinstance(stamp, dict) and set(stamp) == {"sec", "nanosec"} and "frame_id" in out:
            ns = epoch_ns + stamp["sec"] * 1_000_000_000 + stamp["nanosec"]
            out["stamp"] = {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}
        return out
    if isinstance(message, list):
        return [_restamp(m, epoch_ns) for m in message]
    return message


def _robot_xml(world) -> str:
    """The robot's MJCF (its spec, as ``quadtrack robot export`` writes it)."""
    from quadtrack.robot.mjcf_export import exact_xml

    return exact_xml(world.robot.spec(world.desc))


def recording_settings(config_json: str):
    """The ``recording`` settings of a run's configuration text (the defaults where it has none)."""
    import json

    from quadtrack.experiments.recording.settings import RecordingConfig
    from quadtrack.experiments.run.config import from_dict

    data = json.loads(config_json) if config_json.strip() else {}
    return from_dict(RecordingConfig, data.get("recording", {}), "config.recording")


class McapWriter:
    """Streams a run to ``path`` (see the module docstring)."""

    def __init__(self, path: Path, title: str, config_json: str = "{}", epoch_ns: int | None = None):
        import time

        from mcap.writer import CompressionType, Writer

        from quadtrack.experiments.recording.ros_messages import Serializer

        self.settings = recording_settings(config_json)
        self.path = path
        self._file = open(path, "wb")  # noqa: SIM115 (closed in close())
        self.writer = Writer(self._file, compression=CompressionType[self.settings.compression.upper()])
        self._next_image_t = -np.inf
        self.writer.start(profile="ros2", library="quadtrack")
        self.ser = Serializer(DISTRO)
        self.epoch_ns = time.time_ns() if epoch_ns is None else int(epoch_ns)
        self.writer.add_metadata("quadtrack", {"title": title, "epoch_ns": str(self.epoch_ns),
                                               "stamps": "epoch_ns + simulated time"})
        self.writer.add_metadata("config", {"config_json": config_json})
        schemas = {m: self.writer.register_schema(m, "ros2msg", self.ser.msgdef(m).encode())
                   for m in sorted(set(TOPICS.values()))}
        self.channels = {topic: self.writer.register_channel(topic, "cdr", schemas[m]) for topic, m in TOPICS.items()}
        self.title = title
        self._started = False

    def _write(self, topic: str, t: float, message: dict) -> None:
        self._write_cdr(topic, t, self.ser.serialize(TOPICS[topic], _restamp(message, self.epoch_ns)))

    def _write_cdr(self, topic: str, t: float, cdr: bytes) -> None:
        ns = self.epoch_ns + int(round(t * 1e9))
        self.writer.add_message(self.channels[topic], log_time=ns, data=cdr, publish_time=ns)

    def _start(self, world) -> None:
        import cv2

        self.cv2 = cv2
        self.bodies = body_names(world.model)
        m = world.model
        grip = list(world.names.gripper_joints)
        self.joint_names = list(world.leg_joints) + list(world.arm_joints) + grip
        self.finger_qadr = np.array([int(m.joint(j).qposadr[0]) for j in grip])
        self.finger_vadr = np.array([int(m.joint(j).dofadr[0]) for j in grip])
        self.effort_adr = np.array([int(m.joint(j).dofadr[0]) for j in self.joint_names])
        names = world.names
        self.actuators = [np.array([int(m.actuator(a).id) for a in group], dtype=int)
                          for group in (names.leg_motors, names.arm_motors, names.gripper_servos)]
        self.gripper_law = world.desc.gripper.law
        self.commands = C.CommandEncoder(self.ser)
        from quadtrack.vision.camera import PinholeCamera

        cam = world.desc.camera
        self.camera = (PinholeCamera(cam).K, cam.width, cam.height)
        # the TF tree of the model's chain: moving bodies (a joint, or mocap) each tick, the rest once
        self.parents = [int(m.body_parentid[b]) for b in range(m.nbody)]
        self.moving = [b for b in range(1, m.nbody) if m.body_jntnum[b] > 0 or m.body_mocapid[b] >= 0]
        self.fixed = [b for b in range(1, m.nbody) if b not in self.moving]
        self.camera_body = int(m.cam_bodyid[world.onboard_camera])
        self.robot_xml = _robot_xml(world)
        from quadtrack.sim.target_scene import feature_offsets

        self.feature_offsets = feature_offsets(world.world)
        self._started = True

    def _tf(self, t: float, d, bodies) -> list[dict]:
        out = []
        for b in bodies:
            parent = self.parents[b]
            p, R = relative_pose(d.xpos[parent], d.xmat[parent], d.xpos[b], d.xmat[b])
            out.append(_transform(t, self.bodies[b], p, matrix_to_xyzw(R), self.bodies[parent] if parent else "world"))
        return out

    def _static(self, t: float, world) -> None:
        d, b = world.data, self.camera_body
        p_c, R_I_C = world.ground_truth.camera_pose()
        p, R = relative_pose(d.xpos[b], d.xmat[b], p_c, R_I_C)
        camera = _transform(t, "camera_optical", p, matrix_to_xyzw(R), self.bodies[b])
        self._write("/tf_static", t, {"transforms": [*self._tf(t, d, self.fixed), camera]})
        self._write("/robot_description", t, {"data": self.robot_xml})

    def on_tick(self, world, log: dict, k: int, image: np.ndarray | None) -> None:
        t, gt, d = float(log["t"][k]), world.ground_truth, world.data
        if not self._started:
            self._start(world)
            self._static(t, world)
        if image is not None and t + 1e-9 >= self._next_image_t:
            period = 1.0 / self.settings.image_rate
            self._next_image_t = t + period if self._next_image_t == -np.inf else self._next_image_t + period
            while self._next_image_t <= t + 1e-9:  # a gap of more than one period: the next one after t
                self._next_image_t += period
            ok, jpeg = self.cv2.imencode(".jpg", self.cv2.cvtColor(image, self.cv2.COLOR_RGB2BGR),
                                         [self.cv2.IMWRITE_JPEG_QUALITY, self.settings.jpeg_quality])
            if ok:
                self._write("/camera/image/compressed", t,
                            {"header": _header(t, "camera_optical"), "format": "jpeg", "data": jpeg.tobytes()})
                K, width, height = self.camera
                P = np.hstack([K, np.zeros((3, 1))])
                self._write("/camera/camera_info", t, {"header": _header(t, "camera_optical"), "height": height,
                                                       "width": width, "distortion_model": "plumb_bob",
                                                       "d": [0.0] * 5, "k": K.reshape(-1), "r": np.eye(3).reshape(-1),
                                                       "p": P.reshape(-1)})
        # the fingers and every effort from the world's state (the log keeps the arm and legs' encoders)
        q = np.concatenate([log["q_legs"][k], log["q_arm"][k], d.qpos[self.finger_qadr]])
        dq = np.concatenate([log["dq_legs"][k], log["dq_arm"][k], d.qvel[self.finger_vadr]])
        self._write("/joint_states", t, {"header": _header(t, "base"), "name": self.joint_names,
                                         "position": q.tolist(), "velocity": dq.tolist(),
                                         "effort": d.qfrc_actuator[self.effort_adr].tolist()})
        q_imu = log["imu_quat"][k]
        known = bool(np.all(np.isfinite(q_imu)))  # ROS: covariance[0] = -1 says "no orientation"
        self._write("/imu", t, {"header": _header(t, "base"),
                                "orientation": _quat(xyzw(q_imu) if known else (0.0, 0.0, 0.0, 1.0)),
                                "orientation_covariance": ZERO9 if known else [-1.0] + ZERO9[1:],
                                "angular_velocity": _vec(log["imu_gyro"][k]),
                                "angular_velocity_covariance": ZERO9,
                                "linear_acceleration": _vec(log["imu_accel"][k]),
                                "linear_acceleration_covariance": ZERO9})
        R_I_B = gt.base_rotation()
        target_q = xyzw(d.xquat[world.model.body("target").id])
        poses = (("/base/pose", gt.base_position(), matrix_to_xyzw(R_I_B)),
                 ("/target/pose", log["target"][k], target_q),
                 ("/end_effector/pose", log["ee"][k], matrix_to_xyzw(gt.end_effector_rotation())))
        for topic, p, quat in poses:
            self._write(topic, t, {"header": _header(t, "world"), "pose": {"position": _vec(p),
                                                                            "orientation": _quat(quat)}})
        twists = (("/base/twist", gt.base_linear_velocity(), R_I_B @ gt.base_angular_velocity()),
                  ("/target/twist", log["target_velocity"][k], np.zeros(3)),
                  ("/target/twist_estimated", log["v_T_hat"][k], np.zeros(3)),
                  ("/end_effector/twist", velocity(log, "ee", k), np.zeros(3)))
        for topic, v, w in twists:
            self._write(topic, t, {"header": _header(t, "world"), "twist": {"linear": _vec(v), "angular": _vec(w)}})
        features = log["target"][k][None, :] + self.feature_offsets
        # the path's newest piece (rows k - 1 and k: a streamed log keeps only those), so that the
        # markers grow linearly with the run
        rows = range(max(0, k - 1), k + 1)
        target_piece, ee_piece = (np.array([log[name][i] for i in rows]) for name in ("target", "ee"))
        self._write("/markers", t, {"markers": [
            _marker(t, "target_path", 4, target_piece, (1.0, 0.55, 0.0, 1.0), 0.01, k + 1),
            _marker(t, "end_effector_path", 4, ee_piece, (0.16, 0.78, 0.31, 1.0), 0.01, k + 1),
            _marker(t, "features", 7, features, (1.0, 0.9, 0.0, 1.0), 0.03)]})
        self._write("/tf", t, {"transforms": self._tf(t, d, self.moving)})
        self._controller(t, world, log, k)

    def _controller(self, t: float, world, log: dict, k: int) -> None:
        """The controller's topics of row ``k`` (see the module docstring)."""
        ctrl = log["ctrl"][k] if "ctrl" in log else world.data.ctrl
        legs, arm, grip = (np.asarray(ctrl, float)[ids] for ids in self.actuators)
        for topic, cdr in self.commands.encode(legs, arm, self.gripper_law.opening(grip)).items():
            self._write_cdr(topic, t, cdr)
        if "omega_B_cmd" in log:  # a log made before the channel existed has no servo row to show
            row = {name: log[name][k] for name in C.ROW_CHANNELS}
            for topic, message in C.internal_messages(row, "", np.reshape(log["grf"][k], (4, 3)),
                                                      float(log["mpc_ms"][k])).items():
                self._write(topic, t, message)

    def close(self) -> None:
        self.writer.finish()
        self._file.close()
