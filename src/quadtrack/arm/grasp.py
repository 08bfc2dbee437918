"""When to close the gripper (the paper's grasp, made explicit).

The controller closes the gripper once the servo has held the end effector on the target: the arm
is servoing and the metric visual error ``|L_t^-1 e|`` (m — the displacement between the virtual
points and the target's features that ``e`` encodes) has stayed below ``close_distance`` for
``dwell`` s.  After closing it keeps the gripper shut and asks the servo to stop.

Success and the grasp error are judged by the experiment from ground truth (``experiments``), not
here: a grasp succeeds when the object is still between the fingers ``hold_time`` s after closing.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ConfigError


@dataclass(frozen=True)
class GraspConfig:
    """Attributes:
        close_distance: metric error (m) under which the end effector counts as on the target.
        dwell: how long (s) it must stay there before the gripper closes.
        open_width: finger opening while approaching (m).
        hold_time: time (s) the object must stay held for a success.
    """

    close_distance: float = 0.015
    dwell: float = 0.3
    open_width: float = 0.08
    hold_time: float = 1.0

    def __post_init__(self) -> None:
        if not (self.close_distance > 0 and self.dwell >= 0 and self.open_width > 0 and self.hold_time > 0):
            raise ConfigError("grasp close_distance, open_width and hold_time must be > 0 and dwell >= 0")


class GraspController:
    """States: ``approach`` (open) -> ``closed`` (shut, servo stopped)."""

    def __init__(self, config: GraspConfig | None = None):
        self.config = config or GraspConfig()
        self.state = "approach"
        self.closed_at: float | None = None
        self._on_target_since: float | None = None

    def update(self, t: float, metric_error: float | None, arm_active: bool) -> float:
        """Gripper opening command (m) at time ``t``; ``metric_error`` None when the target is lost."""
        if self.state == "closed":
            return 0.0
        on_target = metric_error is not None and arm_active and metric_error <= self.config.close_distance
        if not on_target:
            self._on_target_since = None
        elif self._on_target_since is None:
            self._on_target_since = t
        elif t - self._on_target_since >= self.config.dwell:
            self.state, self.closed_at = "closed", t
            return 0.0
        return self.config.open_width

    @property
    def closed(self) -> bool:
        return self.state == "closed"
