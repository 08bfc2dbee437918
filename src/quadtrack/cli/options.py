"""Argument types shared by several commands (the robot catalog is above the base utilities of
``quadtrack.validation``, so its ``--robot`` type lives here)."""

from __future__ import annotations

import argparse

from quadtrack.errors import ConfigError


def robot(text: str) -> str:
    """A robot for ``--robot``: a built-in robot's name (``quadtrack robots``) or a mapping file
    (``.yaml`` / ``.yml``) of a user's MJCF."""
    from quadtrack.robot.catalog import check_robot

    try:
        return check_robot(text, "--robot")
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--robot: ")) from None


#: The help of every command's ``--robot`` option.
ROBOT_HELP = "robot: a built-in name (`quadtrack robots`; default aliengo-kinova) or a mapping file of your own MJCF"


def add_ray_options(parser: argparse.ArgumentParser, address_help: str) -> None:
    """``--address`` and ``--connect-timeout``, shared by the commands that can run on Ray."""
    from quadtrack import validation
    from quadtrack.experiments.campaigns.sweep_ray import CONNECT_TIMEOUT_S

    parser.add_argument("--address", default=None, help=address_help)
    parser.add_argument("--connect-timeout", type=validation.positive_float, default=CONNECT_TIMEOUT_S,
                        metavar="S", help=f"with --address: give up when the cluster does not answer within S "
                                          f"seconds (default {CONNECT_TIMEOUT_S:g})")
