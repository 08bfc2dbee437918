"""Checks that several test modules state about a run (imported by the tests as ``checks``)."""

from __future__ import annotations

import numpy as np


def falls_behind(log, metrics: dict, settle: float, min_gap: float) -> None:
    """woSTO on a straight line along x: the loop keeps the target in view and on its line, but the
    hand trails it along the motion by more than ``min_gap`` (m) from ``settle`` (s) on.

    A run that loses the target, or one that keeps up (an observer at work), fails this.
    """
    assert not metrics["target_lost"] and metrics["target_in_view_fraction"] == 1.0
    d = log.data
    late = d["t"] >= settle
    gap = d["target"][late] - d["ee"][late]
    assert gap[:, 0].min() > min_gap
    assert np.abs(gap[:, 1]).max() < 0.05  # behind it on its line, not beside it
