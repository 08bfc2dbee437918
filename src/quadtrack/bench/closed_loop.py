"""``quadtrack bench closed-loop``: wall time of the full-dynamics loop, from images and from
ground-truth features, against bare physics, and (``--profile``) where every second goes.

Each mode first runs a short warm-up (``warmup_s`` of wall, reported): it loads the compiled
kernels (``quadtrack.jit``; on a machine's very first run it compiles them) and the renderer, a
once-per-process cost that is not the loop's speed.  The timed figure is the closed loop itself
(``run_dynamic``'s wall time, model building excluded).

``bare_physics_s``: the same number of physics steps of the same model with the last torques held
(``mj_step``, no controller, the robot standing): the floor the loop cannot go below.
``replayed_physics_s`` (with ``--profile``): the physics of the ground-truth loop's own states,
stepped again one by one without the controllers: the gait's contacts and solver iterations,
without the loop's interference.  With ``--profile`` the loop is timed stage by stage in the
runner's own loop (``sim.stage_clock``:
physics, sensors, each controller loop, the servo's camera, render, detection, observer, law and
behaviours, logging, and the runner's own Python as ``python overhead``); ``unaccounted_s`` is the
loop's wall time less the stages' sum, ``timer_cost_s`` the timers' own estimated share (inside the stages).
``--modes`` picks the loops to time (default both); ``--video`` writes each run's video as ``quadtrack run
--video`` does (its stages: ``video render``, ``video encode``).  ``cpu_s``: the process's CPU time
over the timed loop (all threads); on a shared machine its ratios (``cpu_over_bare_physics_cpu``,
and the profile with ``--clock cpu``) move far less with the load than wall times do.

Where the image loop makes its frames on the camera worker (``sim.camera_worker``: a camera
latency, ``--sensors realistic``), ``image.worker.*`` are the worker's own seconds (render, pixel
noise, detection, on its thread) and the loop's waits for it, and the same loop is run again with
the frames made in the loop (``render_async off``), its stages timed: ``image-serial.*``, whose
``render_s`` + ``detection_s`` is the issue's "render + detect".  ``image.over_max_render_detect_gt``
is the image loop's wall time over the larger of that and the ground-truth loop's (bound 1.15);
with the frames made in the loop (the ideal profile, ``--profile``),
``image.over_sum_render_detect_gt`` is it over their sum (bound 1.1).  ``loop_thread_cpu_s`` is the
CPU time of the loop's own thread (without the worker's and the renderer's threads): on a loaded
machine, with ``image.worker.render_cpu_s`` and ``post_cpu_s``, what each thread needed, apart
from what it waited."""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from quadtrack import validation

MODES = ("image", "ground-truth")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="line-0.3")
    parser.add_argument("--duration", type=validation.positive_float, default=20.0)
    parser.add_argument("--profile", action="store_true", help="time every stage of the loop")
    parser.add_argument("--modes", default=",".join(MODES),
                        help=f"comma-separated loops to time, of {', '.join(MODES)}")
    parser.add_argument("--sensors", choices=("ideal", "realistic"), default="ideal",
                        help="the sensor profile of the timed runs (realistic: camera latency, noise)")
    parser.add_argument("--video", action="store_true",
                        help="write the run's video too (into a temporary folder): its rendering and encoding timed")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="the profile's time source: wall (perf_counter) or this process's CPU time "
                             "(process_time: all its threads, the renderer's included; steadier on a loaded machine)")


def _modes(text: str) -> list[str]:
    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        from quadtrack.errors import ConfigError

        raise ConfigError(f"--modes: {text!r} names {bad or 'nothing'}; allowed: {', '.join(MODES)}")
    return modes


def bare_physics_s(scenario: str, steps: int) -> tuple[float, float]:
    """Wall and CPU time (s) of ``steps`` physics steps of ``scenario``'s world, standing, torques held."""
    from quadtrack.experiments.run.scenarios import scenario_world
    from quadtrack.mujoco_runtime import import_mujoco
    from quadtrack.sim.standing import hold_standing

    mujoco = import_mujoco()
    world = scenario_world(scenario)
    hold_standing(world, 200)  # settle the contacts first
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(world.model, world.data, nstep=steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    world.close()
    return wall, cpu


def replayed_physics_s(config) -> tuple[float, int]:
    """Physics alone on the states a closed loop went through: ``config`` is run (its servo, its
    controllers), the simulator's whole state recorded before each physics step; each state is then
    set again and its step (``MujocoWorld.step``: integrate, move the target, recompute) timed on its
    own.  Returns (seconds of those steps, steps): the trot's own contacts and solver iterations,
    without the controllers' Python running between the steps (what the bare figure lacks is the
    gait; what the loop's physics stage adds on top of this is the rest of the loop's interference)."""
    import numpy as np

    from quadtrack.experiments.run.dynamic_run import build_stack, build_world
    from quadtrack.robot.catalog import resolve_robot

    model = resolve_robot(config.robot_model)
    world, _, sim_cfg = build_world(config, config.robot, model)
    stack = build_stack(config, config.robot, world, sim_cfg, model)
    mj, m, d = world.mujoco, world.model, world.data
    spec = mj.mjtState.mjSTATE_INTEGRATION  # everything mj_step reads, the solver's warm start included
    states = []
    step = world.step

    def recording_step(n: int = 1) -> None:
        state = np.empty(mj.mj_stateSize(m, spec))
        mj.mj_getState(m, d, state, spec)
        states.append(state)
        step(n)

    world.step = recording_step
    stack.runner.run(config.duration)
    total = 0.0
    for state in states:
        mj.mj_setState(m, d, state, spec)
        mj.mj_step1(m, d)  # what the loop's previous step left for the integration
        t0 = time.perf_counter()
        step()
        total += time.perf_counter() - t0
    world.close()
    return total, len(states)


def profile_figures(clock, wall: float, prefix: str) -> dict[str, Any]:
    """The stage table of one profiled run as flat figures ``PREFIX.profile.STAGE_s`` (largest
    first) with the unaccounted time and the timers' own cost."""
    out: dict[str, Any] = {}
    for row in clock.table():
        name = row["stage"].replace(" ", "_")
        out[f"{prefix}.profile.{name}_s"] = round(row["seconds"], 4)
        if row["us_per_call"] is not None:
            out[f"{prefix}.profile.{name}_us_per_call"] = round(row["us_per_call"], 2)
    accounted = sum(clock.seconds.values())
    out[f"{prefix}.unaccounted_s"] = round(wall - accounted, 4)
    out[f"{prefix}.unaccounted_fraction"] = round((wall - accounted) / wall, 4)
    out[f"{prefix}.timer_cost_s"] = round(clock.cost_per_call() * sum(clock.calls.values()), 4)
    return out


def serial_image_reference(config) -> dict[str, Any]:
    """The image loop ``config`` again with its frames made in the loop (``sim.render_async``
    off), each stage timed on the wall clock: ``image-serial.wall_s`` and its ``render_s``,
    ``detection_s`` and ``camera_s`` (the camera model: pixel noise, latency queue)."""
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.sim.stage_clock import StageClock

    clock = StageClock()
    serial = dataclasses.replace(config, video=False, sim=dataclasses.replace(config.sim, render_async="off"))
    _, wall, _ = run_dynamic(serial, clock=clock)
    s = clock.seconds
    return {"image-serial.wall_s": round(wall, 3), "image-serial.render_s": round(s.get("render", 0.0), 3),
            "image-serial.detection_s": round(s.get("detection", 0.0), 3),
            "image-serial.camera_s": round(s.get("camera (noise, latency)", 0.0), 3)}


def image_loop_ratios(figures: dict[str, Any]) -> dict[str, Any]:
    """The issue's bounds on the image loop, from figures of one bench run (module docstring):
    against max(render + detect, ground-truth loop) where the frames were made on the worker, else
    (profiled) against their sum.  Empty where a figure is missing."""
    gt, image = figures.get("ground-truth.wall_s"), figures.get("image.wall_s")
    if gt is None or image is None:
        return {}
    if "image-serial.render_s" in figures:
        render_detect = figures["image-serial.render_s"] + figures["image-serial.detection_s"]
        return {"image.render_detect_s": round(render_detect, 3),
                "image.over_max_render_detect_gt": round(image / max(render_detect, gt), 3),
                "image.serial_over_worker": round(figures["image-serial.wall_s"] / image, 3)}
    if "image.profile.render_s" in figures:
        render_detect = figures["image.profile.render_s"] + figures.get("image.profile.detection_s", 0.0)
        return {"image.render_detect_s": round(render_detect, 3),
                "image.over_sum_render_detect_gt": round(image / (render_detect + gt), 3)}
    return {}


def run(args: argparse.Namespace) -> dict[str, Any]:
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.sim.stage_clock import StageClock

    scenario = get_scenario(args.scenario)
    # the machine's load when the bench started: wall times on a shared machine are upper bounds
    figures: dict[str, Any] = {"scenario": scenario.name, "simulated_s": args.duration, "sensors": args.sensors,
                               "load_average_1min": round(os.getloadavg()[0], 2)}
    base = RunConfig(scenario=scenario.name, duration=args.duration, settle=args.duration / 2,
                     target=scenario.motion.to_dict())
    if args.sensors != "ideal":
        from quadtrack.experiments.run.config import with_sensors

        base = with_sensors(base, args.sensors)
    for features in _modes(args.modes):
        config = dataclasses.replace(base, features=features, video=args.video)
        t0 = time.perf_counter()
        run_dynamic(dataclasses.replace(config, duration=0.6, settle=0.3, video=False))
        figures[f"{features}.warmup_s"] = round(time.perf_counter() - t0, 2)
        clock = None
        if args.profile:
            clock = StageClock(now=time.process_time if args.clock == "cpu" else time.perf_counter)
        with tempfile.TemporaryDirectory(prefix="quadtrack-bench-") as scratch:
            c0 = time.process_time()
            _, wall, outcome = run_dynamic(config, out_dir=Path(scratch) if args.video else None, clock=clock)
        figures[f"{features}.wall_s"] = round(wall, 3)
        figures[f"{features}.cpu_s"] = round(time.process_time() - c0, 3)
        figures[f"{features}.loop_thread_cpu_s"] = round(outcome.loop_thread_cpu_s, 3)
        figures[f"{features}.real_time_factor"] = round(args.duration / wall, 3)
        if clock is not None:
            figures.update(profile_figures(clock, clock.wall_s if args.clock == "cpu" else wall, features))
        if outcome.camera_worker is not None:
            figures.update({f"{features}.worker.{k}": round(v, 3) if isinstance(v, float) else v
                            for k, v in outcome.camera_worker.items()})
            figures.update(serial_image_reference(config))
    figures.update(image_loop_ratios(figures))
    steps = int(round(args.duration / base.sim.timestep))
    if args.profile:
        replayed, n = replayed_physics_s(dataclasses.replace(base, features="ground-truth"))
        figures["replayed_physics_s"] = round(replayed * steps / n, 3)
    bare, bare_cpu = bare_physics_s(scenario.name, steps)
    figures["bare_physics_s"], figures["bare_physics_cpu_s"] = round(bare, 3), round(bare_cpu, 3)
    for features in _modes(args.modes):
        figures[f"{features}.wall_over_bare_physics"] = round(figures[f"{features}.wall_s"] / bare, 2)
        figures[f"{features}.cpu_over_bare_physics_cpu"] = round(figures[f"{features}.cpu_s"] / bare_cpu, 2)
        physics = figures.get(f"{features}.profile.physics_s")
        if physics is not None:
            figures[f"{features}.physics_in_loop_over_bare"] = round(physics / (bare_cpu if args.clock == "cpu"
                                                                                 else bare), 2)
    return figures
