"""The NaN dump: what a run leaves when a non-finite value latches its safe stop, to replay it.

When the runner latches a safe stop whose cause is ``non_finite`` (a NaN or infinity in a reading,
the estimate or a torque), the run writes ``nan_dump.npz`` into its output folder, at the latch:

* ``config_json``: the run's resolved configuration (``RunConfig``: gains, rates, target motion,
  faults) — with ``seed``, everything the run depends on;
* ``t``, ``step``: the time (s) and the physics step of the latch;
* ``mj_state``: MuJoCo's full physics state (``mj_getState``, ``mjSTATE_FULLPHYSICS``: time, qpos,
  qvel, act, warm start, mocap, equality activations ...) and ``ctrl``, the actuator commands;
* ``estimator_x``, ``estimator_P``: the Kalman estimator's state and covariance; ``grf``: the MPC's
  forces; ``command``: the locomotion command applied; ``safe_stop_json``: the latch record.

``quadtrack replay DUMP`` (``experiments.debug.nan_replay``) reruns the configuration from its
start, deterministically (the same seed, no wall-clock dependence when the MPC has no time
budget), to the same latch, and compares every array of the dump with the rerun's
(``compare_dumps``).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError

log = logging.getLogger(__name__)

DUMP_NAME = "nan_dump.npz"
#: the arrays a replay must reproduce exactly
STATE_KEYS = ("t", "step", "mj_state", "ctrl", "estimator_x", "estimator_P", "grf", "command")


def capture(config, world, runner, stop) -> dict[str, np.ndarray]:
    """The dump's contents now (at the latch ``stop``, a ``SafeStop``)."""
    from quadtrack.experiments.run.config import to_dict

    mj, m, d = world.mujoco, world.model, world.data
    spec = mj.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mj.mj_stateSize(m, spec))
    mj.mj_getState(m, d, state, spec)
    est = runner.ctrl.estimator
    return {
        "config_json": np.array(json.dumps(to_dict(config))),
        "safe_stop_json": np.array(json.dumps(stop.to_dict())),
        "seed": np.array(config.seed),
        "t": np.array(world.time()), "step": np.array(runner.steps),
        "mj_state": state, "ctrl": d.ctrl.copy(),
        "estimator_x": np.array(est.x, float), "estimator_P": np.array(est.P, float),
        "grf": np.array(runner.ctrl.grf, float), "command": runner.ctrl.command,
    }


def dump_on_non_finite(config, world, runner, out_dir: Path):
    """The runner's ``on_safe_stop`` hook that writes ``out_dir / nan_dump.npz`` on a NaN latch."""

    def on_safe_stop(stop) -> None:
        if stop.cause != "non_finite":
            return
        try:
            write_dump(out_dir / DUMP_NAME, capture(config, world, runner, stop))
        except OSError as exc:  # the robot's loop must go on: the dump is for the debugging after it
            log.warning("could not write the NaN dump to %s: %s", out_dir / DUMP_NAME, exc)

    return on_safe_stop


def write_dump(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` (.npz) through a temporary file, so a dump is whole or absent."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def load_dump(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a dump; ``ConfigError`` naming what is wrong with the file."""
    from quadtrack.validation import read_npz

    path = Path(path)
    arrays = read_npz(path, "dump")
    missing = [k for k in ("config_json", *STATE_KEYS) if k not in arrays]
    if missing:
        raise ConfigError(f"dump {path}: not a NaN dump, missing {', '.join(missing)}")
    return arrays


def compare_dumps(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    """For each of ``STATE_KEYS``, the largest absolute difference between the two dumps: 0.0 when
    identical (NaN where both hold NaN counts as equal), ``inf`` when shapes or NaN patterns differ."""
    out = {}
    for key in STATE_KEYS:
        x, y = np.asarray(a[key], float), np.asarray(b[key], float)
        if x.shape != y.shape:
            out[key] = float("inf")
        elif np.array_equal(x, y, equal_nan=True):
            out[key] = 0.0
        else:
            with np.errstate(invalid="ignore"):
                diff = np.abs(x - y)
            out[key] = float(np.max(np.where(np.isnan(diff), np.inf, diff)))
    return out
