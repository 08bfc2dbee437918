"""``quadtrack node sim|control``: the simulator or the controller as a ROS 2 node (docs/ros2.md).

``quadtrack node sim SCENARIO --transport dds`` serves the scenario's world; ``quadtrack node
control --transport dds --robot R`` (or ``--config DIR/config.json``) runs the controller against
whatever publishes the sensors (the sim node, a robot driver).  Loopback only unless ``--lan``.
``--bag PATH`` also writes the node's traffic to an MCAP bag (``ros2.bag``); ``quadtrack node
control --from BAG.mcap`` replays such a bag into the controller and compares its commands with
the recorded ones (``ros2.replay``; exit 1 when they differ by more than the tolerance).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from quadtrack import validation
from quadtrack.cli import options
from quadtrack.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("role", choices=("sim", "control"), help="which node")
    parser.add_argument("scenario", nargs="?", help="scenario name (default: the config's, or line-0.3)")
    parser.add_argument("--config", type=Path, default=None, help="a run's config.json (or a partial one)")
    parser.add_argument("--robot", type=options.robot, default=None, metavar="NAME|FILE.yaml", help=options.ROBOT_HELP)
    parser.add_argument("--duration", type=validation.positive_float, default=None, help="simulated time in s")
    parser.add_argument("--seed", type=validation.seed, default=None, help="random seed")
    parser.add_argument("--features", choices=("image", "ground-truth"), default=None,
                        help="image (the simulator publishes /camera/image_raw) or ground-truth (the true "
                             "points on /camera/features, geometry_msgs/PolygonStamped: no rendering in the loop)")
    parser.add_argument("--transport", choices=("dds", "zenoh"), default="dds", help="middleware (default dds)")
    parser.add_argument("--domain-id", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    parser.add_argument("--zenoh-mode", choices=("peer", "router", "client"), default="peer")
    parser.add_argument("--zenoh-listen", action="append", default=None, metavar="ENDPOINT",
                        help="Zenoh endpoint to listen on (tcp/127.0.0.1:PORT unless --lan)")
    parser.add_argument("--zenoh-connect", action="append", default=None, metavar="ENDPOINT",
                        help="Zenoh endpoint to connect to (default tcp/127.0.0.1:7447, rmw_zenohd's)")
    parser.add_argument("--lan", action="store_true",
                        help="reach other hosts (DDS on --interface with multicast; Zenoh endpoints as given): "
                             "anyone on that network can then command the robot (docs/ros2.md)")
    parser.add_argument("--interface", default="lo", help="DDS network interface with --lan (e.g. eth0)")
    parser.add_argument("--realtime", action="store_true",
                        help="sim: pace the simulator by the wall clock; control: the robot is on the wall clock "
                             "(take the newest sensors when behind, docs/ros2.md)")
    parser.add_argument("--harness", action="store_true",
                        help="control: wait for a subscriber of the internals too (quadtrack run --via)")
    parser.add_argument("--bag", type=Path, default=None, metavar="PATH.mcap",
                        help="also write every message this node sends and receives to an MCAP bag")
    parser.add_argument("--from", dest="from_bag", type=Path, default=None, metavar="BAG.mcap",
                        help="control: replay a node's bag (--bag) and compare the commands with the recorded ones")
    parser.add_argument("--timeout", type=validation.positive_float, default=60.0,
                        help="seconds to wait for the other node (default 60)")


def transport_config(args: argparse.Namespace):
    from quadtrack.ros2.transport import TransportConfig

    connect = tuple(args.zenoh_connect) if args.zenoh_connect else ("tcp/127.0.0.1:7447",)
    if args.zenoh_mode == "router" and not args.zenoh_connect:
        connect = ()
    return TransportConfig(kind=args.transport, domain_id=args.domain_id, lan=args.lan, interface=args.interface,
                           zenoh_mode=args.zenoh_mode, zenoh_listen=tuple(args.zenoh_listen or ()),
                           zenoh_connect=connect)


def run_config(args: argparse.Namespace):
    from quadtrack.experiments.run.config import read_config_file, resolve

    layers = [read_config_file(args.config)] if args.config is not None else []
    layer = {k: getattr(args, k) for k in ("duration", "seed", "features") if getattr(args, k) is not None}
    if args.robot is not None:
        layer["robot_model"] = args.robot
    layers.append(layer)
    scenario = args.scenario or (None if args.config is not None else "line-0.3")
    return resolve(layers, scenario)


def replay(args: argparse.Namespace) -> int:
    """``node control --from BAG``: 0 when the replayed commands match the recorded ones, else 1."""
    from quadtrack.experiments.run.config import resolve
    from quadtrack.ros2.replay import bag_config
    from quadtrack.ros2.replay import replay as run_replay

    if args.role != "control":
        raise ConfigError("--from replays a bag into the controller: use it with node control")
    if args.bag is not None or args.config is not None or args.robot is not None or args.scenario is not None:
        raise ConfigError("--from takes the run's configuration from the bag: drop --bag, --config, --robot "
                          "and SCENARIO")
    layer = {k: getattr(args, k) for k in ("duration", "seed") if getattr(args, k) is not None}
    config = resolve([bag_config(args.from_bag), layer])
    report = run_replay(args.from_bag, config)
    print(json.dumps(report, indent=2))
    return 0 if report["replay"]["match"] else 1


def open_node_transport(args: argparse.Namespace, config, node: str):
    """The node's transport; with ``--bag``, tapped into the bag (``ros2.bag``)."""
    from quadtrack.ros2.transport import open_transport

    transport = open_transport(transport_config(args), node)
    if args.bag is None:
        return transport
    from quadtrack.experiments.run.config import to_dict
    from quadtrack.ros2.bag import BagTransport

    try:
        return BagTransport(transport, args.bag, json.dumps(to_dict(config), indent=2))
    except OSError as exc:
        transport.close()
        raise ConfigError(f"--bag {args.bag}: cannot write it ({exc.strerror})") from None


def main(args: argparse.Namespace) -> int:
    if args.from_bag is not None:
        if args.realtime:
            raise ConfigError("--realtime: a replay runs on the bag's clock, not the wall clock")
        return replay(args)
    transport_config(args)  # bad transport settings first
    config = run_config(args)
    if args.role == "control":
        from quadtrack.ros2.control_node import run_control

        with open_node_transport(args, config, "quadtrack_control") as transport:
            report = run_control(config, transport, timeout_s=args.timeout, harness=args.harness,
                                 realtime=args.realtime)
        print(json.dumps(report, indent=2))
        return 0
    from quadtrack.ros2.control_node import check_node_config
    from quadtrack.ros2.sim_node import SimNode

    check_node_config(config)
    with open_node_transport(args, config, "quadtrack_sim") as transport:
        node = SimNode(config, transport, realtime=args.realtime, timeout_s=args.timeout)
        try:
            outcome = node.run()
        finally:
            node.close()
    print(json.dumps({"steps": outcome.steps, "wall_s": outcome.wall_s, "fell": outcome.fell,
                      "command_steps": outcome.command_steps, "late_command_steps": outcome.late_command_steps,
                      "latency_ms": outcome.latency, "controller": outcome.controller}, indent=2))
    return 0
