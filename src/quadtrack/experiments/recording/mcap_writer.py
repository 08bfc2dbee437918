"""A run as MCAP with ROS 2 messages (``recording.mcap``): Foxglove and ``ros2 bag`` read it.

Messages are CDR-encoded by ``mcap-ros2-support`` against the ROS 2 Humble message definitions
from ``rosbags``' type store (the same text ``ros2 bag record`` writes as the schema).  Stamps and
log times are the simulated time (from 0).  One message per 30 Hz tick on each topic of
``TOPICS``:

* ``/camera/image/compressed`` — the onboard image (JPEG), frame ``camera_optical`` (OpenCV axes);
  only on ticks that have an image;
* ``/joint_states`` — leg and arm encoders, position (rad) and velocity (rad/s);
* ``/imu`` — orientation, angular velocity (rad/s), specific force (m/s^2), frame ``base``;
* ``/base/pose``, ``/target/pose``, ``/end_effector/pose`` — the simulator's poses, frame ``world``;
* ``/base/twist``, ``/target/twist``, ``/end_effector/twist`` — the simulator's velocities in the
  world frame (the end effector's: backward difference of its logged path);
* ``/target/twist_estimated`` — the observer's estimate ``v_T_hat`` (world frame);
* ``/markers`` — target and end-effector paths (line strips), the target's feature points (spheres);
* ``/tf`` — ``world`` to every body of the model, and ``world`` to ``camera_optical``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtrack.experiments.recording.scene import PathTrace, body_names, matrix_to_xyzw, velocity, xyzw

JPEG_QUALITY = 85
#: topic -> ROS 2 message type
TOPICS = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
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


def _transform(t: float, child: str, p, q_xyzw) -> dict:
    return {"header": _header(t, "world"), "child_frame_id": child,
            "transform": {"translation": _vec(p), "rotation": _quat(q_xyzw)}}


def _marker(t: float, ns: str, kind: int, points: np.ndarray, rgba, scale: float) -> dict:
    """A ``visualization_msgs/Marker`` drawing ``points`` (world frame); kind 4 line strip, 7 sphere list."""
    return {"header": _header(t, "world"), "ns": ns, "id": 0, "type": kind, "action": 0,
            "pose": {"position": _vec((0, 0, 0)), "orientation": _quat((0, 0, 0, 1))},
            "scale": _vec((scale, scale, scale)),
            "color": dict(zip("rgba", map(float, rgba), strict=True)),
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False,
            "points": [_vec(p) for p in points], "colors": [],
            "texture_resource": "", "texture": {"header": _header(t, ""), "format": "", "data": b""},
            "uv_coordinates": [], "text": "", "mesh_resource": "",
            "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False}


class McapWriter:
    """Streams a run to ``path`` (see the module docstring)."""

    def __init__(self, path: Path, title: str):
        from mcap_ros2.writer import Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self._file = open(path, "wb")  # noqa: SIM115 (closed in close())
        self.writer = Writer(self._file)
        store = get_typestore(getattr(Stores, DISTRO))
        self.schemas = {}
        for msg_type in sorted(set(TOPICS.values())):
            text, _ = store.generate_msgdef(msg_type, ros_version=2)
            self.schemas[msg_type] = self.writer.register_msgdef(msg_type, text)
        self.title = title
        self._started = False
        self.traces = {name: PathTrace(name) for name in ("target", "ee")}  # drawn as they grow

    def _write(self, topic: str, t: float, message: dict) -> None:
        ns = int(round(t * 1e9))
        self.writer.write_message(topic, self.schemas[TOPICS[topic]], message, log_time=ns, publish_time=ns)

    def _start(self, world) -> None:
        import cv2

        self.cv2 = cv2
        self.bodies = body_names(world.model)
        self.joint_names = list(world.leg_joints) + list(world.arm_joints)
        from quadtrack.sim.target_scene import feature_offsets

        self.feature_offsets = feature_offsets(world.world)
        self._started = True

    def on_tick(self, world, log: dict, k: int, image: np.ndarray | None) -> None:
        if not self._started:
            self._start(world)
        t, gt, d = float(log["t"][k]), world.ground_truth, world.data
        if image is not None:
            ok, jpeg = self.cv2.imencode(".jpg", self.cv2.cvtColor(image, self.cv2.COLOR_RGB2BGR),
                                         [self.cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if ok:
                self._write("/camera/image/compressed", t,
                            {"header": _header(t, "camera_optical"), "format": "jpeg", "data": jpeg.tobytes()})
        q = np.concatenate([log["q_legs"][k], log["q_arm"][k]])
        dq = np.concatenate([log["dq_legs"][k], log["dq_arm"][k]])
        self._write("/joint_states", t, {"header": _header(t, "base"), "name": self.joint_names,
                                         "position": q.tolist(), "velocity": dq.tolist(), "effort": []})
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
        self._write("/markers", t, {"markers": [
            _marker(t, "target_path", 4, self.traces["target"].update(log, k), (1.0, 0.55, 0.0, 1.0), 0.01),
            _marker(t, "end_effector_path", 4, self.traces["ee"].update(log, k), (0.16, 0.78, 0.31, 1.0), 0.01),
            _marker(t, "features", 7, features, (1.0, 0.9, 0.0, 1.0), 0.03)]})
        p_c, R_I_C = gt.camera_pose()
        tfs = [_transform(t, name, d.xpos[b], xyzw(d.xquat[b])) for b, name in enumerate(self.bodies) if b > 0]
        tfs.append(_transform(t, "camera_optical", p_c, matrix_to_xyzw(R_I_C)))
        self._write("/tf", t, {"transforms": tfs})

    def close(self) -> None:
        self.writer.finish()
        self._file.close()
