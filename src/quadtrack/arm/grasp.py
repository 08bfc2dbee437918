"""When to close the gripper (the paper's grasp, made explicit).

The controller closes the gripper once the servo has held the end effector on the target: the arm
is servoing and the metric visual error ``|L_t^-1 e|`` (m — the displacement between the virtual
points and the target's features that ``e`` encodes) has stayed below ``close_distance`` for
``dwell`` s.  After closing it waits ``settle`` s for the fingers, then reads their opening (the
gripper's own encoder): above ``min_held_opening`` something is between them (``held``: the gripper
stays shut); below it the grasp missed, the fingers reopen and the servo re-approaches, up to
``max_attempts`` closes in all.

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
        open_width: finger opening while approaching (m), and all through a run that does not grasp.
        hold_time: time (s) the object must stay held for a success.
        settle: time (s) after closing at which the fingers' opening is read.
        min_held_opening: finger opening (m) above which the closed gripper holds something.
        max_attempts: closes tried before the gripper stays open for good.
    """

    close_distance: float = 0.015
    dwell: float = 0.3
    open_width: float = 0.08
    hold_time: float = 1.0
    settle: float = 0.3
    min_held_opening: float = 0.01
    max_attempts: int = 3

    def __post_init__(self) -> None:
        if not (self.close_distance > 0 and self.dwell >= 0 and self.open_width > 0 and self.hold_time > 0):
            raise ConfigError("grasp close_distance, open_width and hold_time must be > 0 and dwell >= 0")
        if not (self.settle > 0 and 0 <= self.min_held_opening < self.open_width and self.max_attempts >= 1):
            raise ConfigError("grasp settle must be > 0 s, min_held_opening in [0, open_width) m and "
                              "max_attempts >= 1")


class GraspController:
    """States: ``approach`` (open) -> ``closing`` (shut, waiting ``settle``) -> ``held`` (shut), or back
    to ``approach`` after a miss; ``attempts`` counts the closes, ``closed_at`` the latest (s)."""

    def __init__(self, config: GraspConfig | None = None):
        self.config = config or GraspConfig()
        self.state = "approach"
        self.closed_at: float | None = None
        self.attempts = 0
        self.missed_at: list[float] = []
        self._on_target_since: float | None = None

    def update(self, t: float, metric_error: float | None, arm_active: bool, opening: float | None = None) -> float:
        """Gripper opening command (m) at time ``t``; ``metric_error`` None when the target is lost;
        ``opening``: the fingers' measured opening (m), None without a gripper encoder (a close is
        then taken to hold)."""
        c = self.config
        if self.state == "held":
            return 0.0
        if self.state == "closing":
            if t - self.closed_at < c.settle:
                return 0.0
            if opening is None or opening >= c.min_held_opening:
                self.state = "held"
                return 0.0
            self.missed_at.append(t)
            self.state, self._on_target_since = "approach", None
        if self.attempts >= c.max_attempts:
            return c.open_width
        on_target = metric_error is not None and arm_active and metric_error <= c.close_distance
        if not on_target:
            self._on_target_since = None
        elif self._on_target_since is None:
            self._on_target_since = t
        elif t - self._on_target_since >= c.dwell:
            self.state, self.closed_at = "closing", t
            self.attempts += 1
            return 0.0
        return c.open_width

    @property
    def closed(self) -> bool:
        """The fingers are shut (closing or holding)."""
        return self.state in ("closing", "held")

    @property
    def held(self) -> bool:
        """The closed fingers hold something (their opening said so after ``settle``)."""
        return self.state == "held"
