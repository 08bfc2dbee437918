"""The safe stop's limits and gains, and the arm's hold, in one record (``sim.runner``'s safe stop).

A run's ``config.json`` carries them as its ``safe_stop`` block (``experiments.config.RunConfig``),
so what latched a stop and how the robot then stood is in the file the run wrote.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ConfigError, require


@dataclass(frozen=True)
class SafeStopLimits:
    """Attributes:
        tilt_limit: estimated |roll| or |pitch| (rad) that latches the safe stop.
        max_mpc_failures: consecutive MPC fallbacks (infeasible or late QPs) that latch it.
        safe_damping: joint damping of a damping stop (N m s/rad).
        safe_stand_kp, safe_stand_kd: leg PD gains of the safe stand (N m/rad, N m s/rad).
        safe_stand_time: time (s) over which the safe stand's reference moves to the standing pose.
        brake_speed: estimated planar speed (m/s) below which a braking safe stop stands.
        brake_timeout: longest braking (s) before the stand.
        arm_kp, arm_kd: the arm's hold PD gains per joint (N m/rad, N m s/rad), (dof,): the arm
            without a computed-torque controller, and after a stop.
    """

    tilt_limit: float = 0.7
    max_mpc_failures: int = 10
    safe_damping: float = 2.0
    safe_stand_kp: float = 300.0
    safe_stand_kd: float = 6.0
    safe_stand_time: float = 0.5
    brake_speed: float = 0.1
    brake_timeout: float = 3.0
    arm_kp: tuple[float, ...] = (150.0, 150.0, 150.0, 20.0, 20.0, 20.0)
    arm_kd: tuple[float, ...] = (6.0, 6.0, 6.0, 0.5, 0.5, 0.5)

    def __post_init__(self) -> None:
        require(0 < self.tilt_limit < 1.6, ConfigError,
                f"safe_stop.tilt_limit must be in (0, 1.6) rad, got {self.tilt_limit}")
        for name in ("safe_damping", "safe_stand_kp", "safe_stand_kd"):
            v = getattr(self, name)
            require(v >= 0, ConfigError, f"safe_stop.{name} must be >= 0, got {v}")
        require(self.safe_stand_time > 0, ConfigError,
                f"safe_stop.safe_stand_time must be > 0 s, got {self.safe_stand_time}")
        require(self.brake_speed > 0 and self.brake_timeout >= 0, ConfigError,
                f"safe_stop.brake_speed must be > 0 m/s and brake_timeout >= 0 s, got {self.brake_speed}, "
                f"{self.brake_timeout}")
        require(self.max_mpc_failures >= 1, ConfigError,
                f"safe_stop.max_mpc_failures must be >= 1, got {self.max_mpc_failures}")
        require(len(self.arm_kp) == len(self.arm_kd) and all(g >= 0 for g in self.arm_kp + self.arm_kd),
                ConfigError, f"safe_stop.arm_kp and arm_kd must be gains >= 0 of the same length, got "
                             f"{self.arm_kp}, {self.arm_kd}")
