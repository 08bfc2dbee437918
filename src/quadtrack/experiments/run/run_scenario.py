"""One experiment, start to end: simulate a ``RunConfig`` in its world and write config, log, plots
and ``metrics.json`` (what ``quadtrack run`` and every sweep trial do)."""

from __future__ import annotations

import dataclasses
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np

from quadtrack import interrupt
from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import RunConfig, config_digest, save_config


def simulate(config: RunConfig, out_dir: Path | None = None, recorder=None):
    """Run ``config`` in its world: ``(log, wall_s, extra metrics)``; ``recorder`` sees each tick."""
    if config.world == "kinematic":
        from quadtrack.experiments.run.kinematic_run import run_kinematic

        log, wall = run_kinematic(config, out_dir=out_dir)
        return log, wall, {}
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    log, wall, outcome = run_dynamic(config, out_dir=out_dir, recorder=recorder)
    ms = np.asarray(outcome.mpc_ms) if outcome.mpc_ms else np.array([np.nan])
    extra = {
        "fell": outcome.fell, "safe_stop": outcome.safe_stop,
        "grasp_success": outcome.grasp_success, "grasp_error_m": outcome.grasp_error_m,
        "grasp_closed_at_s": outcome.grasp_closed_at, "grasp_attempts": outcome.grasp_attempts,
        "mpc_solve_ms_median": float(np.median(ms)), "mpc_solve_ms_p99": float(np.percentile(ms, 99)),
        "mpc_failures": outcome.mpc_failures, "camera_frames_missing": outcome.frames_missing,
        "estimator_velocity_rmse_mps": outcome.estimator_velocity_rmse_mps,
        "estimator_position_drift_fraction": outcome.estimator_position_drift_fraction,
        "sensors": config.sensors, "model_mismatch": outcome.model_mismatch,
        "features": config.features, "detector": config.detector,
        # loading (or, on a machine's first run, compiling) the kernels, before the timed loop
        "kernel_warmup_s": outcome.warmup_s,
    }
    if outcome.faults is not None:  # injected faults (config.faults): what acted, what reached the simulator
        extra["faults"] = outcome.faults
    return log, wall, extra



def rendering_needs(config: RunConfig, record: tuple[str, ...] = ()) -> str | None:
    """What in ``config`` renders images ("image features", "--video", "--record"), or None."""
    if config.world != "dynamic":
        return None
    needs = [name for name, on in (("image features", config.features == "image"), ("--video", config.video),
                                   ("--record", bool(record))) if on]
    return " and ".join(needs) or None


def check_renderer(config: RunConfig, record: tuple[str, ...] = ()) -> None:
    """Before the clock starts: a run that renders needs a working ``MUJOCO_GL`` (``ConfigError``)."""
    needs = rendering_needs(config, record)
    if needs is not None:
        from quadtrack.mujoco_runtime import require_renderer

        require_renderer(needs)


def execute(config: RunConfig, out_dir: Path, plots: bool = True, compare_baseline: bool = False,
            record: tuple[str, ...] = (), simulator=None) -> dict[str, Any]:
    """Run ``config``, write everything to ``out_dir`` (an existing folder) and return the metrics;
    ``record``: the recording formats to write as well (``experiments.recording.FORMATS``);
    ``simulator``: ``f(config, out_dir, recorder) -> (log, wall_s, extra metrics)`` in place of
    :func:`simulate` (``quadtrack.ros2``'s run with the controller in another process).

    ``status`` is ``"interrupted"`` when a SIGINT ended the run early (:mod:`.interrupt`); the log
    and the metrics then cover the time simulated until then."""
    from quadtrack.experiments.measure.metrics import compute_metrics

    if record and config.world != "dynamic":
        raise ConfigError(f"--record needs the dynamic world (MuJoCo), not {config.world!r}")
    check_renderer(config, record)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = None
    save_config(config, out_dir / "config.json")
    if record:
        from quadtrack.experiments.recording import Recording

        recorder = Recording(record, out_dir, config.scenario, (out_dir / "config.json").read_text())
    try:
        log, wall, extra = (simulator or simulate)(config, out_dir, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    status = "interrupted" if interrupt.requested() else "complete"
    log.save(out_dir)
    metrics: dict[str, Any] = {
        "status": status,
        "scenario": config.scenario, "world": config.world, "observer": config.observer, "seed": config.seed,
        "duration_s": config.duration, "settle_s": config.settle, "control_rate_hz": config.rates.servo_hz,
    }
    # a grasp run may end early: the real-time factor is of the time actually simulated
    simulated = float(log.data["t"][-1] + config.rates.servo_dt) if len(log.data["t"]) else 0.0
    metrics.update(simulated_s=simulated, wall_time_s=wall,
                   real_time_factor=simulated / wall if wall > 0 else float("inf"))
    recorded = len(log.data["t"]) > 0
    if recorded:
        metrics.update(compute_metrics(log, config.settle))
        metrics["features_lost_fraction"] = 1.0 - metrics["target_in_view_fraction"]
    metrics.update(extra)
    metrics["platform"] = platform.platform()
    # which configuration these metrics are of: a resumed sweep keeps a trial only if they match
    metrics["config_sha256"] = config_digest((out_dir / "config.json").read_text())
    if recorder is not None:
        metrics["recordings"] = [p.name for p in recorder.paths]
    if plots and recorded:
        from quadtrack.experiments.measure.plots import plot_run

        baseline = None
        if compare_baseline and config.observer != "none" and status == "complete":
            baseline, _, baseline_extra = simulate(dataclasses.replace(config, observer="none", video=False))
            if interrupt.requested():
                metrics["status"] = "interrupted"
            if len(baseline.data["t"]):
                metrics["baseline_woSTO"] = {**compute_metrics(baseline, config.settle), **baseline_extra}
            else:
                baseline = None
        title = f"{config.scenario} ({config.world}, {config.observer})"
        metrics["plots"] = [p.name for p in plot_run(log, out_dir, title, baseline)]
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics
