"""The controller's readings of the per-step sensor messages (``/joint_states``, ``/imu``,
``/clock``), decoded by template from each topic's first message on.

Up to 700 sensor sets a second cross; ``rosbags`` decodes a ``JointState`` of 20 joints in about
50 us, reading every name.  The first message of each topic is decoded by the serializer, and
when the serializer's bytes of it are the bytes received (the same layout and padding), it becomes
that topic's ``CdrTemplate``: later messages of the same layout (same joint names, same array
lengths) are read at the template's byte ranges, and any other message goes through the
serializer again (and becomes the new template, up to ``MAX_TEMPLATES`` per topic).  The readings are the same as
``topics.joint_reading`` / ``imu_reading`` of the decoded message (``tests/test_cdr_template.py``).
"""

from __future__ import annotations

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording.cdr_template import CdrTemplate
from quadtrack.experiments.recording.ros_messages import stamp_ns
from quadtrack.ros2 import topics as T
from quadtrack.state import ImuReading, JointReading

#: templates a topic may need before it is decoded by the serializer only (a sender whose other
#: fields change too would otherwise cost a template build per message)
MAX_TEMPLATES = 3
#: the fields that change from one message to the next, per topic
FIELDS = {T.JOINTS: ("header.stamp", "position", "velocity", "effort"),
          T.IMU: ("header.stamp", "orientation", "orientation_covariance", "angular_velocity",
                  "linear_acceleration"),
          T.CLOCK: ("clock",)}


class SensorDecoder:
    """Decodes one robot's per-step sensor messages.

    Args:
        ser: the serializer (``experiments.recording.ros_messages.Serializer``).
        dof: the arm's joints (``/joint_states`` is legs, arm, fingers).
    """

    def __init__(self, ser, dof: int):
        self.ser, self.dof = ser, int(dof)
        self.templates: dict[str, CdrTemplate | None] = {}
        self.built: dict[str, int] = {}  # templates built per topic
        self.by_template = 0  # messages read by template (the others: by the serializer)

    def _values(self, topic: str, cdr: bytes):
        """(the fields of ``FIELDS[topic]`` by template, None) or (None, the decoded message)."""
        template = self.templates.get(topic)
        values = template.decode(cdr) if template is not None else None
        if values is not None:
            self.by_template += 1
            return values, None
        msgtype = T.TYPES[topic]
        msg = self.ser.deserialize(msgtype, cdr)
        if self.built.get(topic, 0) >= MAX_TEMPLATES:
            return None, msg
        self.built[topic] = self.built.get(topic, 0) + 1
        try:
            template = CdrTemplate(self.ser, msgtype, msg, FIELDS[topic])
        except ConfigError:
            template = None
        # only where the serializer gives the bytes received: another sender's padding would fail
        # every later check and cost a template build per message
        self.templates[topic] = template if template is not None and template.template == bytes(cdr) else None
        return None, msg

    def joints(self, cdr: bytes) -> tuple[JointReading, int]:
        """The ``JointReading`` (time: the stamp, s) of a ``/joint_states`` and its stamp (ns)."""
        v, msg = self._values(T.JOINTS, cdr)
        if msg is not None:
            return T.joint_reading(msg, self.dof), stamp_ns(msg.header.stamp)
        t_ns = v["header.stamp"]
        return T.joint_reading_of(t_ns, v["position"], v["velocity"], self.dof), t_ns

    def imu(self, cdr: bytes) -> tuple[ImuReading, int]:
        """The ``ImuReading`` of an ``/imu`` and its stamp (ns)."""
        v, msg = self._values(T.IMU, cdr)
        if msg is not None:
            return T.imu_reading(msg), stamp_ns(msg.header.stamp)
        t_ns = v["header.stamp"]
        return T.imu_reading_of(t_ns, v["orientation"], v["orientation_covariance"][0], v["angular_velocity"],
                                v["linear_acceleration"]), t_ns

    def clock(self, cdr: bytes) -> int:
        """A ``/clock``'s time (ns)."""
        v, msg = self._values(T.CLOCK, cdr)
        return stamp_ns(msg.clock) if msg is not None else v["clock"]
