"""``quadtrack robot export --out DIR``: a robot as MJCF plus its mapping file.

``DIR/<name>.xml`` is the robot's MJCF (bodies, joints, actuators, sensors, written so it compiles
to the same model bit for bit) and ``DIR/<name>.yaml`` its mapping file, so ``quadtrack run
SCENARIO --robot DIR/<name>.yaml`` runs the exported robot as a user's own MJCF, and a copy of the
two files is the start of a mapping for another robot.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from quadtrack.cli import options
    from quadtrack.robot.catalog import DEFAULT_ROBOT

    sub = parser.add_subparsers(dest="robot_command", required=True)
    export = sub.add_parser("export", help="write a robot as MJCF plus its mapping file (for --robot FILE.yaml)")
    export.add_argument("--out", required=True, metavar="DIR", help="folder to write NAME.xml and NAME.yaml into")
    export.add_argument("--robot", type=options.robot, default=DEFAULT_ROBOT, metavar="NAME|FILE.yaml",
                        help=options.ROBOT_HELP)


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from quadtrack.output_dir import writable_dir
    from quadtrack.robot.catalog import resolve_robot
    from quadtrack.robot.mjcf_export import export_robot

    robot = resolve_robot(args.robot)
    xml, mapping = export_robot(robot, writable_dir(Path(args.out)))
    print(f"wrote {xml}")
    print(f"wrote {mapping}  (quadtrack run SCENARIO --robot {mapping})")
    return 0
