"""``quadtrack scenarios``: list the named experiments."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pass


def main(args: argparse.Namespace) -> int:
    from quadtrack.experiments.run.scenarios import SCENARIOS

    for s in SCENARIOS.values():
        print(f"{s.name:14s} {s.duration:5.0f} s  {s.summary}")
    return 0
