"""The nodes' topics, their standard ROS 2 types, and the conversions between the project's plain
types (``quadtrack.state``) and those messages.

Sensors (the simulator or a robot driver publishes them):

| topic | type | content |
|---|---|---|
| ``/clock`` | ``rosgraph_msgs/Clock`` | simulated time, every physics step (``use_sim_time``) |
| ``/joint_states`` | ``sensor_msgs/JointState`` | legs (12), arm (dof), fingers (2): position, velocity, effort |
| ``/imu`` | ``sensor_msgs/Imu`` | gyro (rad/s), specific force (m/s^2), frame ``base`` (1) |
| ``/camera/image_raw`` | ``sensor_msgs/Image`` | ``rgb8``, stamp = exposure; 0 x 0: no new frame this tick |
| ``/camera/features`` | ``geometry_msgs/PolygonStamped`` | the detected points (u, v, 0) px, stamp = exposure (2) |
| ``/camera/camera_info`` | ``sensor_msgs/CameraInfo`` | pinhole ``K``, ``P``, no distortion, frame ``camera_optical`` |

(1) orientation covariance[0] = -1 when the IMU gives no orientation (ROS's convention).
(2) instead of the image with ``features = "ground-truth"``: a detector elsewhere (the simulator
projects the true points), so that rendering and detection are not in the loop; no points: no
detection.  Units SI:
rad, rad/s, N m; the fingers' positions in m.

Commands and internals (the controller publishes them) are built in
``experiments.recording.controller_topics``, for the node and for ``recording.mcap`` alike: one
``std_msgs/Float64MultiArray`` per command interface (``/leg_effort_controller/commands``,
``/arm_effort_controller/commands``, ``/gripper_controller/commands``: what ros2_control's forward
command controllers take), and at each camera tick ``/quadtrack/target_velocity``,
``/quadtrack/body_command``, ``/quadtrack/behaviour``, ``/quadtrack/mpc_solve_time`` and
``/quadtrack/contact_forces``.  This module adds the node's ``/quadtrack/base_estimate``
(``nav_msgs/Odometry``: pose in ``world``; twist.linear the world-frame velocity, twist.angular
the body-frame rate, as the servo takes them) and ``/quadtrack/loop`` (the torque loop's
deadline misses, compute per step, latency per topic; once, at the end).
"""

from __future__ import annotations

import numpy as np

from quadtrack.experiments.recording import controller_topics as C
from quadtrack.experiments.recording.controller_topics import (
    ARM_CMD,
    BEHAVIOUR,
    BODY_COMMAND,
    CONTACT_FORCES,
    F64,
    GRIPPER_CMD,
    LEG_CMD,
    MPC_TIME,
    TARGET_VELOCITY,
    array_msg,
    diagnostic_msg,
    ns,
    twist_msg,
    vec,
)
from quadtrack.experiments.recording.ros_messages import header, stamp_ns, time_msg
from quadtrack.state import CameraFrame, FeatureFrame, ImuReading, JointReading

__all__ = ["ARM_CMD", "BEHAVIOUR", "BODY_COMMAND", "CONTACT_FORCES", "F64", "GRIPPER_CMD", "LEG_CMD", "MPC_TIME",
           "TARGET_VELOCITY", "array_msg", "diagnostic_msg", "ns", "time_msg", "twist_msg", "vec"]
CLOCK, JOINTS, IMU = "/clock", "/joint_states", "/imu"
IMAGE, CAMERA_INFO, FEATURES = "/camera/image_raw", "/camera/camera_info", "/camera/features"
BASE_ESTIMATE, LOOP = "/quadtrack/base_estimate", "/quadtrack/loop"
#: topic -> ROS 2 message type
TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock", JOINTS: "sensor_msgs/msg/JointState", IMU: "sensor_msgs/msg/Imu",
    IMAGE: "sensor_msgs/msg/Image", CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
    FEATURES: "geometry_msgs/msg/PolygonStamped",
    **C.COMMAND_TYPES, **C.INTERNAL_TYPES,
    BASE_ESTIMATE: "nav_msgs/msg/Odometry", LOOP: "diagnostic_msgs/msg/DiagnosticArray",
}
SENSOR_TOPICS = (CLOCK, JOINTS, IMU, IMAGE, FEATURES, CAMERA_INFO)
#: what the controller node subscribes to (the lockstep waits for a subscriber of each): the image,
#: or with ``features = "ground-truth"`` the feature points (``control_inputs``)
CONTROL_INPUTS = (CLOCK, JOINTS, IMU, IMAGE)


def control_inputs(features: str) -> tuple[str, ...]:
    """The controller's input topics for a run's ``features``: ``"image"`` reads
    ``/camera/image_raw``, ``"ground-truth"`` the points on ``/camera/features``."""
    return CONTROL_INPUTS if features == "image" else (CLOCK, JOINTS, IMU, FEATURES)
COMMAND_TOPICS = tuple(C.COMMAND_TYPES)
INTERNAL_TOPICS = (*C.INTERNAL_TYPES, BASE_ESTIMATE)
BASE_FRAME, CAMERA_FRAME, WORLD_FRAME = "base", "camera_optical", "world"






def xyzw_dict(q_xyzw) -> dict:
    return {"x": float(q_xyzw[0]), "y": float(q_xyzw[1]), "z": float(q_xyzw[2]), "w": float(q_xyzw[3])}


def clock_msg(t: float) -> dict:
    return {"clock": time_msg(ns(t))}


def joint_state_msg(j: JointReading, names: list[str], fingers, efforts) -> dict:
    """``/joint_states`` of a reading: legs, arm, then the two fingers (positions ``fingers`` (2,),
    m); ``efforts`` (12 + dof + 2,) the actuators' last commands (N m, N)."""
    position, velocity, effort = joint_arrays(j, fingers, efforts)
    return {"header": header(ns(j.t), BASE_FRAME), "name": names, "position": position, "velocity": velocity,
            "effort": effort}


def joint_arrays(j: JointReading, fingers, efforts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``/joint_states``' position, velocity and effort arrays (12 + dof + 2,) of a reading (the
    fingers' velocities are not measured: 0)."""
    return (np.concatenate([j.q_legs, j.q_arm, fingers]), np.concatenate([j.dq_legs, j.dq_arm, np.zeros(2)]),
            np.asarray(efforts, float))


def joint_reading(msg, dof: int) -> JointReading:
    """The controller's ``JointReading`` of a decoded ``/joint_states`` (legs, arm, fingers order)."""
    return joint_reading_of(stamp_ns(msg.header.stamp), msg.position, msg.velocity, dof)


def joint_reading_of(t_ns: int, position, velocity, dof: int) -> JointReading:
    """The ``JointReading`` of ``/joint_states``' stamp (ns) and position and velocity arrays."""
    q, dq = np.asarray(position, float), np.asarray(velocity, float)
    grip = q[12 + dof:14 + dof]
    return JointReading(t_ns * 1e-9, q[:12].copy(), dq[:12].copy(), q[12:12 + dof].copy(),
                        dq[12:12 + dof].copy(), float(grip[0] + grip[1]))


def imu_msg(imu: ImuReading) -> dict:
    q, covariance = imu_orientation(imu)
    return {"header": header(ns(imu.t), BASE_FRAME), "orientation": xyzw_dict(q),
            "orientation_covariance": covariance,
            "angular_velocity": vec(imu.gyro), "linear_acceleration": vec(imu.accel)}


def imu_orientation(imu: ImuReading) -> tuple[tuple, list[float]]:
    """``/imu``'s orientation (x, y, z, w) and its covariance (9,): the reading's quaternion, or
    none (identity, covariance[0] = -1, ROS's convention for an IMU without orientation)."""
    if imu.quat is None:
        return (0.0, 0.0, 0.0, 1.0), [-1.0] + [0.0] * 8
    return (imu.quat[1], imu.quat[2], imu.quat[3], imu.quat[0]), [0.0] * 9


def imu_reading(msg) -> ImuReading:
    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return imu_reading_of(stamp_ns(msg.header.stamp), (o.x, o.y, o.z, o.w), msg.orientation_covariance[0],
                          (g.x, g.y, g.z), (a.x, a.y, a.z))


def imu_reading_of(t_ns: int, xyzw, covariance0: float, gyro, accel) -> ImuReading:
    """The ``ImuReading`` of ``/imu``'s stamp (ns), orientation (x, y, z, w), its covariance's first
    entry (-1: no orientation), angular velocity and linear acceleration (3,)."""
    x, y, z, w = xyzw
    quat = None if covariance0 == -1.0 else np.array([w, x, y, z], float)
    return ImuReading(t_ns * 1e-9, np.array(gyro, float), np.array(accel, float), quat)


def image_msg(frame: CameraFrame | None, t: float) -> dict:
    """``/camera/image_raw`` of a frame; ``None`` (no new frame at ``t``) as a 0 x 0 image stamped ``t``."""
    if frame is None:
        return {"header": header(ns(t), CAMERA_FRAME), "encoding": "rgb8"}
    h, w, _ = frame.image.shape
    return {"header": header(ns(frame.t), CAMERA_FRAME), "height": h, "width": w, "encoding": "rgb8",
            "step": 3 * w, "data": np.ascontiguousarray(frame.image).reshape(-1)}


def camera_frame(msg) -> CameraFrame | None:
    if msg.height == 0 or msg.width == 0:
        return None
    image = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.width, 3)
    return CameraFrame(stamp_ns(msg.header.stamp) * 1e-9, image)


def features_msg(t: float, pixels) -> dict:
    """``/camera/features``: the feature points detected in the image exposed at ``t``, as a
    ``geometry_msgs/PolygonStamped`` in frame ``camera_optical``: one ``Point32`` per point, x = u,
    y = v (px, float32: 1e-4 px at 1000 px), z = 0; no points: no detection in that image."""
    uv = np.zeros((0, 2)) if pixels is None else np.reshape(pixels, (-1, 2))
    points = [{"x": float(u), "y": float(v), "z": 0.0} for u, v in uv]
    return {"header": header(ns(t), CAMERA_FRAME), "polygon": {"points": points}}


def feature_frame(msg) -> FeatureFrame:
    """The ``FeatureFrame`` of a decoded ``/camera/features`` (stamp in s)."""
    pts = msg.polygon.points
    pixels = np.array([[p.x, p.y] for p in pts], float) if pts else None
    return FeatureFrame(stamp_ns(msg.header.stamp) * 1e-9, pixels)


def camera_info_msg(t: float, K: np.ndarray, width: int, height: int) -> dict:
    """``sensor_msgs/CameraInfo`` of a pinhole camera ``K`` (3, 3) px, no distortion."""
    K = np.asarray(K, float)
    P = np.hstack([K, np.zeros((3, 1))])
    return {"header": header(ns(t), CAMERA_FRAME), "height": height, "width": width, "distortion_model": "plumb_bob",
            "d": [0.0] * 5, "k": K.reshape(-1), "r": np.eye(3).reshape(-1), "p": P.reshape(-1)}








def diagnostic_values(msg) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.zeros(0)
