"""``quadtrack bench observer``: explicit vs semi-implicit discretisation of the STO (eq:STO).

Two measurements per scheme, both at the paper's gains and the servo's 30 Hz:

* open loop: a target at a fixed geometry (``L_o = L_t``) moving at a constant 0.3 m/s; the time for
  ``|y - v_T|`` to fall below 1 % of ``|v_T|`` and the ripple (RMS of ``y - v_T``) after 5 s;
* closed loop: the ``line-0.3`` scenario in the kinematic world, velocity error mean and final.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from quadtrack import validation


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rate", type=validation.positive_float, default=30.0, help="observer rate (Hz)")


def open_loop(discretization: str, rate: float) -> dict[str, float]:
    from quadtrack.servo.super_twisting_observer import StoConfig, SuperTwistingObserver
    from quadtrack.vision.spherical_features import centroid, interaction_matrix, spherical_projection

    points = np.array([[0.1, 0.1, 0.6], [-0.1, 0.1, 0.6], [-0.1, -0.1, 0.6], [0.1, -0.1, 0.6]])
    L = interaction_matrix(points)
    v_T = np.array([0.3, 0.0, 0.0])
    obs = SuperTwistingObserver(StoConfig(discretization=discretization))
    dt = 1.0 / rate
    h = centroid(spherical_projection(points))
    obs.reset(h)
    errors, times = [], []
    for k in range(int(15.0 * rate)):
        y = obs.update(h, np.zeros(3), np.zeros(3), L, dt)
        h = h + dt * (L @ v_T)  # eq:ho_dot with v_c = 0, Omega_c = 0, constant L
        errors.append(np.linalg.norm(y - v_T))
        times.append((k + 1) * dt)
    errors, times = np.array(errors), np.array(times)
    above = np.nonzero(errors > 0.01 * np.linalg.norm(v_T))[0]
    converged = float(times[above[-1] + 1]) if len(above) and above[-1] + 1 < len(times) else float("nan")
    if not len(above):
        converged = float(times[0])
    return {"convergence_time_s": converged, "ripple_rms_mps": float(np.sqrt(np.mean(errors[times > 5.0] ** 2)))}


def closed_loop(discretization: str) -> dict[str, float]:
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.config import RunConfig
    from quadtrack.experiments.run.kinematic_run import run_kinematic
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.servo.ibvs_controller import IbvsConfig
    from quadtrack.servo.super_twisting_observer import StoConfig

    scenario = get_scenario("line-0.3")
    config = RunConfig(scenario=scenario.name, world="kinematic", duration=scenario.duration,
                       target=scenario.motion.to_dict(),
                       ibvs=dataclasses.replace(IbvsConfig(), sto=StoConfig(discretization=discretization)))
    log, _ = run_kinematic(config)
    m = compute_metrics(log, config.settle)
    return {"line_0.3_velocity_error_mean_mps": m["velocity_error_mean_mps"],
            "line_0.3_ee_target_distance_mean_m": m["ee_target_distance_mean_m"]}


def run(args: argparse.Namespace) -> dict[str, Any]:
    figures: dict[str, Any] = {"rate_hz": args.rate}
    for scheme in ("explicit", "semi_implicit"):
        for key, value in {**open_loop(scheme, args.rate), **closed_loop(scheme)}.items():
            figures[f"{scheme}.{key}"] = round(value, 6)
    return figures
