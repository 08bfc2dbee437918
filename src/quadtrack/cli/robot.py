"""``quadtrack robot export --out DIR``: a robot as MJCF plus its mapping file;
``quadtrack robot check FILE.yaml``: validate a robot and print what quadtrack reads from it.

``DIR/<name>.xml`` is the robot's MJCF (bodies, joints, actuators, sensors, written so it compiles
to the same model bit for bit) and ``DIR/<name>.yaml`` its mapping file, so ``quadtrack run
SCENARIO --robot DIR/<name>.yaml`` runs the exported robot as a user's own MJCF, and a copy of the
two files is the start of a mapping for another robot.

``check`` loads the robot as a run would (a refusal: exit status 2 and one line naming the field,
the value found and what is allowed) and prints ``experiments.robot_check.robot_report``: masses,
leg lengths, arm reach and ready pose (solved when the mapping gives none), gripper range, camera
field of view, the fall limits; ``--json`` prints it as JSON.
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
    check = sub.add_parser("check", help="validate a robot (mapping file or built-in) and print what is read from it")
    check.add_argument("robot", type=options.robot, metavar="NAME|FILE.yaml", help=options.ROBOT_HELP)
    check.add_argument("--json", action="store_true", help="print the report as JSON")


def main(args: argparse.Namespace) -> int:
    if args.robot_command == "check":
        return _check(args)
    from pathlib import Path

    from quadtrack.output_dir import writable_dir
    from quadtrack.robot.catalog import resolve_robot
    from quadtrack.robot.mjcf_export import export_robot

    robot = resolve_robot(args.robot)
    xml, mapping = export_robot(robot, writable_dir(Path(args.out)))
    print(f"wrote {xml}")
    print(f"wrote {mapping}  (quadtrack run SCENARIO --robot {mapping})")
    return 0


def _check(args: argparse.Namespace) -> int:
    import json

    from quadtrack.experiments.debug.robot_check import report_lines, robot_report

    report = robot_report(args.robot)
    print(json.dumps(report, indent=2) if args.json else "\n".join(report_lines(report)))
    return 0
