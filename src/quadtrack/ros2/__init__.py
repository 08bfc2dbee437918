"""ROS 2 without a ROS install: the controller and the simulator as nodes over DDS or rmw_zenoh.

* ``transport`` — the one transport interface (``Transport``, ``open_transport``) and its settings;
  ``dds`` (Cyclone DDS) and ``zenoh_transport`` (rmw_zenoh's format, ``rmw_zenoh_format``)
  implement it.
* Messages are standard ROS 2 types, CDR-encoded by the project's one serializer
  (``quadtrack.experiments.recording.ros_messages``, rosbags), the same as in the recordings.

docs/ros2.md describes the topics, the security defaults and how to join a robot's graph.
"""

from quadtrack.ros2.transport import TRANSPORTS, Transport, TransportConfig, open_transport

__all__ = ["TRANSPORTS", "Transport", "TransportConfig", "open_transport"]
