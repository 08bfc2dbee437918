"""The loop rates of a run, in one record (ARCHITECTURE.md "Rates").

A run's ``config.json`` carries them as its ``rates`` block (``experiments.config.RunConfig``);
every loop takes its rate from there: the physics step of the MuJoCo world
(``WorldConfig.timestep = 1 / physics_hz``), the leg and arm torque loop and the MPC
(``sim.runner.RunnerConfig``), the state estimator (``EstimatorConfig.rate_hz``) and the camera,
servo and observer (``sim.servo_loop``; the kinematic world's step).  The defaults are the paper's
low level: 1 kHz physics, 500 Hz torques, 400 Hz estimator, 100 Hz MPC, 30 Hz servo (the
authors' released code runs IBVS at 30 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtrack.errors import ConfigError, require

#: Bounds of each rate (Hz): the physics step MuJoCo is given (0.1 to 10 ms); the loops ride on it.
RATE_BOUNDS = {"physics_hz": (100.0, 10_000.0), "torque_hz": (1.0, 10_000.0), "estimator_hz": (10.0, 10_000.0),
               "mpc_hz": (1.0, 10_000.0), "servo_hz": (1.0, 1000.0)}


@dataclass(frozen=True)
class Rates:
    """Attributes (Hz):
        physics_hz: the simulator's step (its inverse is ``WorldConfig.timestep``, s).
        torque_hz: the leg torques and the arm's computed torque.
        estimator_hz: the base state estimator (``locomotion.estimator``).
        mpc_hz: the convex SRB MPC's update.
        servo_hz: camera, detector, visual servo and observer (the log's rate).

    A loop runs every ``round(physics_hz / rate)`` physics steps at the most often once a step
    (``sim.runner.steps_per_tick``); a rate above ``physics_hz`` runs once a step.
    """

    physics_hz: float = 1000.0
    torque_hz: float = 500.0
    estimator_hz: float = 400.0
    mpc_hz: float = 100.0
    servo_hz: float = 30.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in RATE_BOUNDS.items():
            value = getattr(self, name)
            require(lo <= value <= hi, ConfigError, f"rates.{name} must lie in [{lo:g}, {hi:g}] Hz, got {value}")

    @property
    def physics_dt(self) -> float:
        """The physics step (s)."""
        return 1.0 / self.physics_hz

    @property
    def servo_dt(self) -> float:
        """The servo's period (s)."""
        return 1.0 / self.servo_hz
