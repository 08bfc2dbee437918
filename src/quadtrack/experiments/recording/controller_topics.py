"""The controller's topics: its commands and internals as standard ROS 2 messages, built in one
place for the controller node (``quadtrack.ros2.control_node``, on the wire) and for the in-process
recording (``recording.mcap``), so that both carry the same topics with the same content.

Commands, one ``std_msgs/Float64MultiArray`` per command interface (the message ros2_control's
forward command controllers take, docs/ros2.md):

* ``/leg_effort_controller/commands`` — the 12 leg torques (N m, joint order of ``/joint_states``);
* ``/arm_effort_controller/commands`` — the arm's ``dof`` torques (N m);
* ``/gripper_controller/commands`` — the finger opening (m); empty: keep the last one.

Internals, stamped with the camera tick's time ``t``:

* ``/quadtrack/target_velocity`` (``geometry_msgs/TwistStamped``, world) — the observer's ``v_T_hat``;
* ``/quadtrack/body_command`` (``TwistStamped``, world) — the servo's body command ``v_B^d`` (m/s)
  and its angular rate ``omega_B^d`` (rad/s, body frame);
* ``/quadtrack/behaviour`` (``diagnostic_msgs/DiagnosticArray``) — the behaviour's name as the
  status message and the servo's row of the run log (``RunLog.SERVO_CHANNELS``: the visual error
  ``e`` (3,), ``h_o``, ``h_t``, the arm's joint-rate command ``q_arm_dot_cmd``, ...) as exact decimal
  floats (``repr``: a float read back is the float sent), plus the loss ``reason``;
* ``/quadtrack/mpc_solve_time`` (``std_msgs/Float64``) — the last MPC update's build + solve time (ms);
* ``/quadtrack/contact_forces`` (``Float64MultiArray``, 4 x 3, dims ``feet`` and ``xyz``) — the
  MPC's ground reaction forces (N, world frame; FL, FR, RL, RR as the locomotion controller orders
  its feet).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from quadtrack.experiments.measure.run_log import RunLog
from quadtrack.experiments.recording.cdr_template import CdrTemplate
from quadtrack.experiments.recording.ros_messages import header

LEG_CMD, ARM_CMD, GRIPPER_CMD = "/leg_effort_controller/commands", "/arm_effort_controller/commands", \
    "/gripper_controller/commands"
TARGET_VELOCITY, BODY_COMMAND = "/quadtrack/target_velocity", "/quadtrack/body_command"
BEHAVIOUR, MPC_TIME, CONTACT_FORCES = "/quadtrack/behaviour", "/quadtrack/mpc_solve_time", "/quadtrack/contact_forces"
F64 = "std_msgs/msg/Float64MultiArray"
TWIST = "geometry_msgs/msg/TwistStamped"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
#: topic -> ROS 2 message type
COMMAND_TYPES = {LEG_CMD: F64, ARM_CMD: F64, GRIPPER_CMD: F64}
INTERNAL_TYPES = {TARGET_VELOCITY: TWIST, BODY_COMMAND: TWIST, BEHAVIOUR: DIAGNOSTICS,
                  MPC_TIME: "std_msgs/msg/Float64", CONTACT_FORCES: F64}
WORLD_FRAME = "world"
#: the run log's channels of the servo's row that the internals carry
ROW_CHANNELS = RunLog.SERVO_CHANNELS


def ns(t: float) -> int:
    """Seconds as integer ns (the stamps of the messages)."""
    return int(round(t * 1e9))


def vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def array_msg(values, *dims: tuple[str, int]) -> dict:
    """``std_msgs/Float64MultiArray`` of ``values`` (row-major) with the dimensions ``(label, size)``
    (one dimension of all the values when none is given)."""
    v = np.asarray(values, float).reshape(-1)
    dims = dims or (("data", v.size),)
    strides = np.cumprod([size for _, size in dims][::-1])[::-1]
    return {"layout": {"dim": [{"label": label, "size": int(size), "stride": int(stride)}
                               for (label, size), stride in zip(dims, strides, strict=True)], "data_offset": 0},
            "data": v}


def twist_msg(t: float, frame: str, linear, angular) -> dict:
    return {"header": header(ns(t), frame), "twist": {"linear": vec(linear), "angular": vec(angular)}}


def diagnostic_msg(t: float, name: str, message: str, values: Mapping) -> dict:
    """``diagnostic_msgs/DiagnosticArray`` with one status; floats as ``repr`` (exact round trip)."""
    def text(v) -> str:
        if isinstance(v, np.ndarray | list | tuple):
            return " ".join(repr(float(x)) for x in np.asarray(v, float).reshape(-1))
        return repr(float(v)) if isinstance(v, float | np.floating) else str(v)

    return {"header": header(ns(t), ""), "status": [{"level": 0, "name": name, "message": message,
                                                      "hardware_id": "quadtrack",
                                                      "values": [{"key": k, "value": text(v)}
                                                                 for k, v in values.items()]}]}


def command_messages(tau_legs, tau_arm, gripper: float | None) -> dict[str, dict]:
    """The three command arrays: leg torques (12,), arm torques (dof,) (N m), the gripper opening (m;
    ``None``: no new one, an empty array)."""
    return {LEG_CMD: array_msg(tau_legs, ("legs", 12)),
            ARM_CMD: array_msg(tau_arm, ("arm", int(np.size(tau_arm)))),
            GRIPPER_CMD: array_msg([] if gripper is None else [gripper], ("gripper", 0 if gripper is None else 1))}


class CommandEncoder:
    """The CDR bytes of the three command arrays, each physics step: ``command_messages``' content,
    from one ``CdrTemplate`` per array layout (label and size), so that the torque loop writes only
    the new values instead of serializing the same layout 500 times a second.

    Args:
        ser: the serializer (``ros_messages.Serializer``).
    """

    def __init__(self, ser):
        self.ser = ser
        self._templates: dict[tuple[str, int], CdrTemplate] = {}

    def _template(self, label: str, size: int) -> CdrTemplate:
        key = (label, size)
        if key not in self._templates:
            message = self.ser.build(F64, array_msg(np.zeros(size), (label, size)))
            self._templates[key] = CdrTemplate(self.ser, F64, message, ("data",))
        return self._templates[key]

    def encode(self, tau_legs, tau_arm, gripper: float | None, with_gripper: bool = True) -> dict[str, bytes]:
        """Topic -> CDR bytes of the three command arrays (as ``command_messages``); without
        ``with_gripper`` only the legs' and the arm's."""
        out = {}
        arrays = ((LEG_CMD, "legs", tau_legs), (ARM_CMD, "arm", tau_arm),
                  (GRIPPER_CMD, "gripper", [] if gripper is None else [gripper]))
        for topic, label, values in arrays[:3 if with_gripper else 2]:
            v = np.array(values, dtype=np.float64).reshape(-1)
            out[topic] = self._template(label, v.size).encode({"data": v})
        return out


def behaviour_name(state: int) -> str:
    """The behaviour's name of a log's ``state`` index (``servo.behaviours.BEHAVIOURS``)."""
    from quadtrack.servo.behaviours import BEHAVIOURS

    return BEHAVIOURS[int(state)] if 0 <= int(state) < len(BEHAVIOURS) else str(int(state))


def internal_messages(row: Mapping[str, np.ndarray], reason: str, grf, mpc_ms: float) -> dict[str, dict]:
    """The internals of one camera tick from the servo's row of the run log (``row``: at least
    ``ROW_CHANNELS``, values of that row), the loss ``reason``, the MPC's ground reaction forces
    ``grf`` (4, 3) (N, world) and its last update time ``mpc_ms``."""
    t = float(row["t"])
    values = {name: row[name] for name in ROW_CHANNELS}
    return {TARGET_VELOCITY: twist_msg(t, WORLD_FRAME, row["v_T_hat"], np.zeros(3)),
            BODY_COMMAND: twist_msg(t, WORLD_FRAME, row["v_B_cmd"], row["omega_B_cmd"]),
            BEHAVIOUR: diagnostic_msg(t, "behaviour", behaviour_name(row["state"]), {**values, "reason": reason}),
            MPC_TIME: {"data": float(mpc_ms)},
            CONTACT_FORCES: array_msg(grf, ("feet", 4), ("xyz", 3))}
