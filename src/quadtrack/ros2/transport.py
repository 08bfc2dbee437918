"""One transport interface for the ROS 2 nodes, two middlewares: DDS (Cyclone DDS) and rmw_zenoh.

A transport moves serialized messages (CDR with its encapsulation header, from
``experiments.recording.ros_messages``) between ROS 2 nodes; it never sees a message's fields.
A publisher is ``transport.publisher(topic, msgtype).publish(cdr, t_ns)``; a subscription is
``transport.subscribe(topic, msgtype, callback)``, the callback ``f(cdr: bytes, info: Received)``
runs on the middleware's thread.

Security (docs/ros2.md): by default nothing is reachable off the host.  DDS runs on the loopback
interface with multicast off and unicast discovery of 127.0.0.1 only; Zenoh listens on 127.0.0.1
with multicast and gossip scouting off.  ``TransportConfig.lan`` opens the network interface
named in ``interface`` (DDS) or the endpoints given (Zenoh): an explicit choice, never a default.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

from quadtrack.errors import ConfigError, require
from quadtrack.ros2.rmw_zenoh_format import DEFAULT_QOS, Qos

TRANSPORTS = ("dds", "zenoh")
ZENOH_MODES = ("peer", "router", "client")
#: the port rmw_zenoh's router listens on by default
ZENOH_ROUTER_PORT = 7447


@dataclass(frozen=True)
class TransportConfig:
    """Attributes:
        kind: ``"dds"`` or ``"zenoh"``.
        domain_id: ROS_DOMAIN_ID (0..232 for DDS's port mapping).
        lan: reach other hosts: DDS on ``interface`` with multicast, Zenoh on ``zenoh_listen`` /
            ``zenoh_connect`` as given (off: loopback only, the default).
        interface: DDS network interface when ``lan`` (a name such as ``eth0``).
        zenoh_mode: ``"peer"``, ``"router"`` (what ``rmw_zenohd`` is) or ``"client"``.
        zenoh_listen, zenoh_connect: Zenoh endpoints such as ``tcp/127.0.0.1:7447``; without
            ``lan`` each must be on 127.0.0.1.
    """

    kind: str = "dds"
    domain_id: int = 0
    lan: bool = False
    interface: str = "lo"
    zenoh_mode: str = "peer"
    zenoh_listen: tuple[str, ...] = ()
    zenoh_connect: tuple[str, ...] = field(default=(f"tcp/127.0.0.1:{ZENOH_ROUTER_PORT}",))

    def __post_init__(self) -> None:
        require(self.kind in TRANSPORTS, ConfigError, f"transport {self.kind!r}: allowed {', '.join(TRANSPORTS)}")
        require(0 <= self.domain_id <= 232, ConfigError, f"domain_id must be in [0, 232], got {self.domain_id}")
        require(self.zenoh_mode in ZENOH_MODES, ConfigError,
                f"zenoh_mode {self.zenoh_mode!r}: allowed {', '.join(ZENOH_MODES)}")
        if not self.lan:
            for endpoint in self.zenoh_listen + self.zenoh_connect:
                require(endpoint.startswith(("tcp/127.0.0.1:", "udp/127.0.0.1:")), ConfigError,
                        f"zenoh endpoint {endpoint!r}: without lan only tcp/127.0.0.1:PORT is allowed")


@dataclass(frozen=True)
class Received:
    """What a subscription learns with a message besides its bytes.

    Attributes:
        source_ns: the publisher's wall-clock stamp at publishing (ns since the UNIX epoch).
        received_ns: the subscriber's wall clock when the message arrived (ns since the epoch).
    """

    source_ns: int
    received_ns: int

    @property
    def latency_s(self) -> float:
        """Publish-to-receive delay (s), both stamps from the same host's wall clock."""
        return (self.received_ns - self.source_ns) * 1e-9


class Publisher(ABC):
    """Sends the messages of one topic."""

    @abstractmethod
    def publish(self, cdr: bytes) -> None:
        """Send one message (CDR bytes with the encapsulation header), stamped with the wall clock."""

    @abstractmethod
    def matched(self) -> bool:
        """Whether a subscription has been discovered (messages sent before are lost: volatile QoS)."""


def wait_matched(publishers, timeout_s: float, alive=None) -> None:
    """Wait until every publisher has a subscription (a lockstep loop loses nothing after that);
    ``ConfigError`` after ``timeout_s`` s or as soon as ``alive()`` (if given) is false."""
    import time

    end = time.monotonic() + timeout_s
    for pub in publishers:
        while not pub.matched():
            if time.monotonic() > end or (alive is not None and not alive()):
                raise ConfigError(f"no subscriber of {getattr(pub, 'topic', 'a topic')} appeared in {timeout_s:.0f} s "
                                  "(is the other node running, on the same transport and domain?)")
            time.sleep(0.02)


Callback = Callable[[bytes, Received], None]


class Transport(ABC):
    """A ROS 2 participant (a node) on one middleware.

    Args:
        config: the middleware's settings.  node: the node's name (``quadtrack_sim``).
    """

    def __init__(self, config: TransportConfig, node: str):
        self.config = config
        self.node = node

    @abstractmethod
    def publisher(self, topic: str, msgtype: str, qos: Qos = DEFAULT_QOS) -> Publisher:
        """A publisher of ``msgtype`` (``sensor_msgs/msg/Image``) on ``topic`` (``/camera/image``)."""

    @abstractmethod
    def subscribe(self, topic: str, msgtype: str, callback: Callback, qos: Qos = DEFAULT_QOS) -> None:
        """Call ``callback(cdr, info)`` for each message of ``topic``."""

    @abstractmethod
    def close(self) -> None:
        """Leave the graph (idempotent)."""

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_transport(config: TransportConfig, node: str) -> Transport:
    """The transport of ``config.kind`` (needs the ``ros2`` extra: ``pip install 'quadtrack[ros2]'``)."""
    try:
        if config.kind == "dds":
            from quadtrack.ros2.dds import DdsTransport

            return DdsTransport(config, node)
        from quadtrack.ros2.zenoh_transport import ZenohTransport

        return ZenohTransport(config, node)
    except ImportError as exc:
        raise ConfigError(f"the {config.kind} transport needs the ros2 extra: pip install 'quadtrack[ros2]' "
                          f"({exc.name} missing)") from None
