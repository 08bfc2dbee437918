"""``quadtrack bench sim``: physics steps per second of the full model and onboard-camera frame rate.

The robot holds its standing pose (joint PD in Python at every step, as a controller would
run), so contacts and constraint counts are those of real use.
"""

from __future__ import annotations

import argparse
import time

from quadtrack import validation


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=validation.bounded_int(1, 10_000_000), default=5000,
                        help="physics steps to time")
    parser.add_argument("--frames", type=validation.bounded_int(1, 100_000), default=60,
                        help="onboard frames to render")


def run(args: argparse.Namespace) -> dict:
    import os

    from quadtrack.experiments.run.scenarios import scenario_world
    from quadtrack.mujoco_runtime import import_mujoco
    from quadtrack.sim.standing import hold_standing

    mujoco = import_mujoco()
    world = scenario_world("line-0.3")
    m, d = world.model, world.data
    hold_standing(world, 200)  # settle the contacts first

    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=args.steps)  # raw physics with the last torques held
    raw = args.steps / (time.perf_counter() - t0)

    world.reset()
    hold_standing(world, 200)
    t0 = time.perf_counter()
    world.step(args.steps)
    stepped = args.steps / (time.perf_counter() - t0)

    world.reset()
    t0 = time.perf_counter()
    hold_standing(world, args.steps)
    with_pd = args.steps / (time.perf_counter() - t0)
    standing = abs(world.ground_truth.base_position()[2] - world.desc.nominal_height) < 0.03

    world.render_onboard()  # create the GL context outside the timing
    t0 = time.perf_counter()
    for _ in range(args.frames):
        world.render_onboard()
    fps = args.frames / (time.perf_counter() - t0)
    cam = world.desc.camera
    figures = {
        "physics_steps_per_s": round(raw),
        "world_steps_per_s": round(stepped),
        "world_steps_per_s_with_python_pd": round(with_pd),
        "timestep_s": world.dt,
        "real_time_factor_physics": round(raw * world.dt, 1),
        "onboard_fps": round(fps, 1),
        "onboard_resolution": f"{cam.width}x{cam.height}",
        "contacts": int(d.ncon),
        "constraint_rows": int(d.nefc),
        "still_standing": bool(standing),
        "mujoco": mujoco.__version__,
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
    }
    world.close()
    return figures
