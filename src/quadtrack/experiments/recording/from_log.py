"""Recordings of a finished run from its ``log.npz`` and ``config.json`` (``quadtrack export``).

The run's world is rebuilt from its configuration and put, row by row, in the logged state
(``qpos``, ``qvel``, the target carrier's ``mocap_pos``, the time), then fed to the same writers as
a live ``--record``.  The onboard image is rendered from that state: the camera's view without the
run's image noise or latency.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.experiments.recording import Recording
from quadtrack.experiments.run.config import RunConfig

#: the channels a log needs for a recording (``RunLog.record_state``)
STATE_CHANNELS = ("qpos", "qvel", "mocap_pos", "imu_gyro", "q_legs", "grf", "pixels")


def world_of(config: RunConfig):
    """The ``MujocoWorld`` a dynamic run of ``config`` ran in (as ``run_dynamic`` builds it)."""
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.target_motion import motion_from_dict

    sim = config.sim
    if config.detector == "bbox" and sim.target_kind == "markers":
        sim = dataclasses.replace(sim, target_kind="object")
    from quadtrack.robot.catalog import resolve_robot

    return MujocoWorld(motion_from_dict(config.target), config.robot, dataclasses.replace(sim, seed=config.seed),
                       robot=resolve_robot(config.robot_model))


def restore(world, log: dict, k: int) -> None:
    """Put ``world`` in the logged state of row ``k`` and recompute its kinematics."""
    d = world.data
    d.qpos[:] = log["qpos"][k]
    d.qvel[:] = log["qvel"][k]
    d.mocap_pos[:] = log["mocap_pos"][k].reshape(d.mocap_pos.shape)
    if "ctrl" in log:  # the commands the actuators held (a log made before the channel existed: zero)
        d.ctrl[:] = log["ctrl"][k]
    d.time = float(log["t"][k])
    world.mujoco.mj_forward(world.model, d)


def export(config: RunConfig, log: dict, out_dir: Path, formats: tuple[str, ...]) -> list[Path]:
    """Write the recordings ``formats`` of a run into ``out_dir``; returns their paths."""
    if config.world != "dynamic":
        raise ConfigError(f"recordings need a full-dynamics run (world dynamic), this one is {config.world!r}")
    missing = [c for c in STATE_CHANNELS if c not in log]
    if missing:
        raise ConfigError(f"log.npz lacks {', '.join(missing)} (a run made before recordings existed); "
                          "repeat it with quadtrack run --config DIR/config.json")
    world = world_of(config)
    import json

    from quadtrack.experiments.run.config import to_dict

    recording = Recording(formats, out_dir, config.scenario, json.dumps(to_dict(config), indent=2))
    try:
        for k in range(len(log["t"])):
            restore(world, log, k)
            recording.on_tick(world, log, k, world.render_onboard())
    finally:
        recording.close()
        world.close()
    return recording.paths


def load_log(path: Path) -> dict[str, np.ndarray]:
    """A run's ``log.npz``; a damaged file is a ``ConfigError`` naming it."""
    from quadtrack.validation import read_npz

    return read_npz(path, "log")
