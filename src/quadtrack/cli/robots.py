"""``quadtrack robots``: list the built-in robots, one a line, name first (``--robot NAME``)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def main(args: argparse.Namespace) -> int:
    from quadtrack.robot.catalog import catalog_lines

    for line in catalog_lines():
        print(line)
    return 0
