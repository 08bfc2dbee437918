"""``quadtrack view SCENARIO --out FILE.png``: the onboard and third-person views side by side."""

from __future__ import annotations

import argparse
from pathlib import Path

from quadtrack import validation
from quadtrack.cli import options

#: Longest standing time before the picture (s).
MAX_TIME = 600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario name (see `quadtrack scenarios`)")
    parser.add_argument("--robot", type=options.robot, default="aliengo-kinova", metavar="NAME|FILE.yaml",
                        help=options.ROBOT_HELP)
    parser.add_argument("--out", default="view.png", help="output PNG (default view.png)")
    parser.add_argument("--time", type=validation.non_negative_float, default=0.0,
                        help="seconds to simulate (standing still under a joint hold) before the picture")
    parser.add_argument("--target", choices=("markers", "object"), default="markers",
                        help="what the target carries: ArUco markers or a textured household box")
    parser.add_argument("--hide-arm", action="store_true",
                        help="ablation: do not render the arm in the onboard camera")
    parser.add_argument("--video", default=None,
                        help="also write an MP4 of both views over --time (30 frames/s)")


def main(args: argparse.Namespace) -> int:
    from quadtrack.errors import ConfigError
    from quadtrack.experiments.run.scenarios import scenario_world
    from quadtrack.mujoco_runtime import require_renderer
    from quadtrack.output_dir import check_output_file
    from quadtrack.robot.catalog import resolve_robot
    from quadtrack.sim.standing import hold_standing
    from quadtrack.sim.video import VideoWriter, side_by_side, write_png
    from quadtrack.sim.world_config import WorldConfig

    if args.time > MAX_TIME:
        raise ConfigError(f"--time {args.time} is out of range; allowed: 0 to {MAX_TIME:g} s")
    for flag, name, suffix in (("--out", args.out, ".png"), ("--video", args.video, ".mp4")):
        if name is not None:
            check_output_file(Path(name), flag, suffix)
    require_renderer("quadtrack view")
    world = scenario_world(args.scenario, world=WorldConfig(target_kind=args.target),
                           onboard_sees_arm=not args.hide_arm, robot=resolve_robot(args.robot))
    with world:
        per_frame = max(1, int(round(1.0 / (30.0 * world.dt))))
        frames = int(round(args.time / (per_frame * world.dt)))
        if args.video:
            with VideoWriter(args.video, fps=30.0) as video:
                video.append(side_by_side(world.render_onboard(), world.render_third_person()))
                for _ in range(frames):
                    hold_standing(world, per_frame)
                    video.append(side_by_side(world.render_onboard(), world.render_third_person()))
            print(f"wrote {args.video} ({video.frames} frames)")
        else:
            hold_standing(world, frames * per_frame)
        path = write_png(args.out, side_by_side(world.render_onboard(), world.render_third_person()))
    print(f"wrote {path} (t = {world.time():.3f} s; left: onboard camera, right: third person)")
    return 0
