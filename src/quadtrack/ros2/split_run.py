"""``quadtrack run SCENARIO --via dds|zenoh``: the simulator node here, the controller node in a
second process, the whole loop across the middleware, on the simulator's clock.

The controller process is ``quadtrack node control --config DIR/config.json``; its
output goes to ``DIR/control_node.log``.  DDS: both on a domain id of their own (so parallel runs
on one host do not meet), loopback only.  Zenoh: this process's session is the router (on
127.0.0.1 and a free port), the controller's a peer that connects to it.

The metrics are computed from the joined log exactly as in process (``experiments.metrics``), plus
the latency of every topic (p50 / p99, ms, wall clock, at the receiving node) and the controller's
loop report (deadline misses, compute per step).
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
from pathlib import Path

from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import RunConfig
from quadtrack.ros2.transport import TransportConfig, open_transport


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def transports(kind: str) -> tuple[TransportConfig, list[str]]:
    """The simulator's transport settings and the controller's command-line options for them."""
    if kind == "dds":
        domain = 1 + os.getpid() % 200
        return TransportConfig(kind="dds", domain_id=domain), ["--transport", "dds", "--domain-id", str(domain)]
    if kind == "zenoh":
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        sim = TransportConfig(kind="zenoh", zenoh_mode="router", zenoh_listen=(endpoint,), zenoh_connect=())
        return sim, ["--transport", "zenoh", "--zenoh-mode", "peer", "--zenoh-connect", endpoint]
    raise ConfigError(f"--via {kind!r}: allowed dds, zenoh")


def simulator_via(kind: str, control_command: list[str], realtime: bool = False):
    """The ``simulator`` argument of ``experiments.run.run_scenario.execute`` for a run across ``kind``;
    ``control_command``: the command line that starts ``quadtrack node control`` (the caller's,
    e.g. ``[python, -m, <the command-line package>, node, control]``)."""

    def simulate(config: RunConfig, out_dir: Path, recorder=None):
        from quadtrack.ros2.control_node import check_node_config
        from quadtrack.ros2.sim_node import SimNode

        check_node_config(config)
        if recorder is not None:
            raise ConfigError("--record with --via: record the topics instead (docs/ros2.md), or run in process")
        sim_cfg, options = transports(kind)
        cmd = [*control_command, "--config", str(out_dir / "config.json"), "--harness", *options,
               *(["--realtime"] if realtime else [])]
        transport = open_transport(sim_cfg, "quadtrack_sim")
        node = None
        with open(out_dir / "control_node.log", "w") as log_file:
            child = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT, env=_child_env())
            try:
                node = SimNode(config, transport, realtime=realtime)
                node.inbox.alive = lambda: child.poll() is None
                start = time.perf_counter()
                outcome = node.run()
                wall = time.perf_counter() - start
                child.wait(timeout=30)
            finally:
                if child.poll() is None:
                    child.terminate()
                    child.wait(timeout=10)
                if node is not None:
                    node.close()
                transport.close()
        if child.returncode != 0:
            raise ConfigError(f"the controller node exited with {child.returncode}: see {out_dir / 'control_node.log'}")
        extra = {"via": kind, "fell": outcome.fell, "physics_steps": outcome.steps,
                 "command_steps": outcome.command_steps, "late_command_steps": outcome.late_command_steps,
                 "latency_ms": {**outcome.latency, **_controller_latency(outcome.controller)},
                 "controller_loop": {k: _number(v) for k, v in outcome.controller.items()
                                     if not k.startswith("latency ")}}
        return outcome.log, wall, extra

    return simulate


def _controller_latency(report: dict) -> dict:
    out = {}
    for key, value in report.items():
        if key.startswith("latency "):
            p50, p99, n = value.split()
            out[key.removeprefix("latency ")] = {"messages": int(n), "p50_ms": float(p50), "p99_ms": float(p99)}
    return out


def _number(text: str):
    """A report value as it was (int, float or text)."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _child_env() -> dict:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def run_on_threads(config: RunConfig, sim_transport, control_transport, timeout_s: float = 600.0,
                   realtime: bool = False):
    """Both nodes of ``config`` in this process: the simulator node on a thread of its own (its world
    renders there, and is closed there: an EGL context belongs to its thread), the controller node
    on this one, each on its transport (``ros2.memory_transport``, or two middleware sessions);
    ``realtime``: both on the wall clock.  Returns (the controller's report, the
    simulator's ``SimOutcome``)."""
    import threading

    from quadtrack.ros2.control_node import run_control
    from quadtrack.ros2.sim_node import SimNode

    outcome, errors = {}, []

    def simulate() -> None:
        try:
            node = SimNode(config, sim_transport, realtime=realtime, timeout_s=timeout_s)
            try:
                outcome["sim"] = node.run()
            finally:
                node.close()
        except Exception as exc:  # noqa: BLE001 - raised again on the caller's thread
            errors.append(exc)

    sim = threading.Thread(target=simulate, name="quadtrack_sim")
    sim.start()
    try:
        report = run_control(config, control_transport, timeout_s=timeout_s, harness=True, realtime=realtime)
    finally:
        sim.join(timeout=timeout_s)
    if errors:
        raise errors[0]
    return report, outcome["sim"]
