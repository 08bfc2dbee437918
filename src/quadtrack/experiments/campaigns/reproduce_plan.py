"""What ``quadtrack reproduce`` runs: every experiment of the paper, its baseline and ablations.

Each *part* is one ``quadtrack run`` (a figure) or a sweep (a table), written under
``DIR/<part key>/``; all their trials go through the sweep backends together
(``experiments.sweep_backends``), so a rerun skips what is finished and ``--backend ray``
spreads the runs out.

| part | what | paper |
|---|---|---|
| ``fig5-line-0.3`` | line at 0.3 m/s, STO and woSTO: velocity estimate (Fig. 5a), distance (5b) | Fig. 5a/b |
| ``fig5-accel-0.03`` | ramp at 0.03 m/s²: velocity estimate (Fig. 5c) | Fig. 5c |
| ``fig6-s-curve`` | S-shaped path, STO and woSTO: ground-plane paths, distance, velocity (Fig. 6a–c) | Fig. 6 |
| ``fig8-grasp-0.1`` | grasp at 0.1 m/s: centroids, ``e``, joint and base velocities (Fig. 8a–f) | Fig. 8 |
| ``wosto-line-0.5`` | line at 0.5 m/s, STO and woSTO (woSTO loses the target) | text |
| ``table-grasp-static``, ``table-grasp-0.1`` | the 50-trial grasp tables | text |
| ``ablation-*`` | ground-truth features, no virtual camera, explicit STO, arm centering off | beyond the paper |
| ``realistic-line-0.3`` | line at 0.3 m/s with the realistic sensing profile | beyond the paper |
| ``motions`` | the motion-family sweep (``experiments.motion_sweep``) | beyond the paper |
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from quadtrack.experiments.campaigns.sweep_trials import Trial
from quadtrack.experiments.run.config import RunConfig, resolve, with_sensors

#: the paper's grasp results on hardware (text of Sec. IV-B): success rate, mean grasp error (m)
PAPER_GRASP = {"grasp-static": (0.96, 0.03), "grasp-0.1": (0.82, 0.06)}
#: the seeds of the two grasp tables (as in the README's sweep commands)
GRASP_SEEDS = {"grasp-static": 0, "grasp-0.1": 100}
MOTION_SEED = 0
#: the start-offset half-range of the grasp tables (m), the sweep's default
GRASP_OFFSET = 0.15


@dataclass(frozen=True)
class Part:
    """One figure or table of the report.

    Attributes:
        key: its folder under the report's directory.
        kind: ``"run"``, ``"grasp"`` (a grasp table) or ``"motions"`` (the motion-family sweep).
        title: heading in the report.
        trials: the runs it needs.
        command: the ``quadtrack`` command that makes the same files.
        figures: ``(file in the part's folder, caption)`` of each figure it shows.
        paper: what the paper reports for it.
    """

    key: str
    kind: str
    title: str
    trials: tuple[Trial, ...]
    command: str
    figures: tuple[tuple[str, str], ...] = ()
    paper: str = ""
    scenario: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def _config(scenario: str, duration: float | None, **layer: Any) -> RunConfig:
    """The paper's setting (the STO observer, whatever the project's default) of ``scenario``."""
    from quadtrack.experiments.run.scenarios import get_scenario

    layer.setdefault("observer", "sto")
    if duration is not None:
        layer["duration"] = min(duration, get_scenario(scenario).duration)
    return resolve([layer], scenario)


def _run(key: str, title: str, config: RunConfig, command: str, figures, paper: str, baseline: bool = False) -> Part:
    trial = Trial(config, folder=key, plots=True, compare_baseline=baseline)
    return Part(key, "run", title, (trial,), command, tuple(figures), paper, config.scenario)


def build_plan(grasp_trials: int = 50, motion_trials: int = 6, duration: float | None = None) -> list[Part]:
    """The report's parts; ``duration`` (s) caps every run's simulated time (a quick look, not the
    paper's experiment); ``grasp_trials`` / ``motion_trials`` size the sweeps (0 leaves one out)."""
    from quadtrack.experiments.campaigns.sweep_trials import trial_config

    cap = "" if duration is None else f" --duration {duration:g}"
    parts = [
        _run("fig5-line-0.3", "Fig. 5a/b — straight line at 0.3 m/s", _config("line-0.3", duration),
             f"quadtrack run line-0.3 --observer sto --compare-baseline{cap}",
             [("velocity.png", "Fig. 5a: estimated vs true target velocity (STO)"),
              ("distance.png", "Fig. 5b: end-effector–target distance, STO and woSTO")],
             "The STO estimates the unknown 0.3 m/s accurately (Fig. 5a); with it the end effector tracks "
             "the target, while woSTO fails to keep up (Fig. 5b).", baseline=True),
        _run("fig5-accel-0.03", "Fig. 5c — straight line accelerating at 0.03 m/s²",
             _config("accel-0.03", duration), f"quadtrack run accel-0.03 --observer sto --compare-baseline{cap}",
             [("velocity.png", "Fig. 5c: estimated vs true target velocity under 0.03 m/s² (STO)"),
              ("distance.png", "distance, STO and woSTO")],
             "The STO follows the changing velocity accurately (Fig. 5c).", baseline=True),
        _run("fig6-s-curve", "Fig. 6 — S-shaped path", _config("s-curve", duration),
             f"quadtrack run s-curve --observer sto --compare-baseline{cap}",
             [("trajectory_xy.png", "Fig. 6a: ground-plane paths of the target and the end effector, STO and "
               "woSTO"), ("distance.png", "Fig. 6b: end-effector–target distance"),
              ("velocity.png", "Fig. 6c: estimated vs true target velocity")],
             "With the STO the robot tracks the S-shaped path with the smaller error (Fig. 6a/b) and "
             "estimates its velocity (Fig. 6c).", baseline=True),
        _run("fig8-grasp-0.1", "Fig. 8 — grasping a target moving at 0.1 m/s", _config("grasp-0.1", duration),
             f"quadtrack run grasp-0.1 --observer sto{cap}",
             [("centroids.png", "Fig. 8a/b: h_o and h_t on the sphere"),
              ("visual_error.png", "Fig. 8c: visual error e"),
              ("commands.png", "Fig. 8d–f: arm joint velocities, base linear and angular velocity")],
             "h_o and h_t converge, e goes to zero and the grasp is made (Fig. 8, on hardware with YOLO)."),
        _run("wosto-line-0.5", "woSTO at 0.5 m/s", _config("line-0.5", duration),
             f"quadtrack run line-0.5 --observer sto --compare-baseline{cap}",
             [("distance.png", "distance at 0.5 m/s, STO and woSTO")],
             "woSTO fails at 0.5 m/s: the visual error diverges and the target leaves the camera's view.",
             baseline=True),
        _run("ablation-ground-truth", "Ablation — ground-truth features (no detector)",
             _config("line-0.3", duration, features="ground-truth"),
             f"quadtrack run line-0.3 --observer sto --features ground-truth{cap}",
             [("distance.png", "distance, ground-truth features")], ""),
        _run("ablation-no-virtual-camera", "Ablation — no virtual camera (h_t in the trotting camera's frame)",
             _config("line-0.3", duration, ibvs={"virtual_camera": False}),
             f"quadtrack run line-0.3 --observer sto --no-virtual-camera{cap}",
             [("distance.png", "distance without the virtual camera"),
              ("visual_error.png", "visual error e without the virtual camera")],
             "The paper builds the virtual camera because under a trot the base's roll and pitch are "
             "uncontrollable and \"seriously affect the operation accuracy of the manipulator's end-effector\" "
             "(Sec. I, III-B); it reports no run without it."),
        _run("ablation-explicit-sto", "Ablation — explicit STO discretisation",
             _config("line-0.3", duration, ibvs={"sto": {"discretization": "explicit"}}),
             f"quadtrack run --config DIR/ablation-explicit-sto/config.json{cap}",
             [("velocity.png", "velocity estimate, explicit STO")], ""),
        _run("ablation-no-arm-centering", "Ablation — arm centering off (the paper's law), 0.5 m/s",
             _config("line-0.5", duration, ibvs={"law": {"arm_centering_gain": 0.0}}),
             f"quadtrack run --config DIR/ablation-no-arm-centering/config.json{cap}",
             [("distance.png", "distance at 0.5 m/s without arm centering")], ""),
        _run("realistic-line-0.3", "Realistic sensing profile — line at 0.3 m/s",
             with_sensors(_config("line-0.3", duration), "realistic"),
             f"quadtrack run line-0.3 --observer sto --sensors realistic{cap}",
             [("velocity.png", "velocity estimate with realistic sensors")], ""),
    ]
    for name in ("grasp-static", "grasp-0.1") if grasp_trials > 0 else ():
        key, seed = f"table-{name}", GRASP_SEEDS[name]
        base = _config(name, duration, seed=seed)
        trials = tuple(Trial(trial_config(base, i, GRASP_OFFSET), folder=f"{key}/trial_{seed + i:04d}")
                       for i in range(grasp_trials))
        rate, err = PAPER_GRASP[name]
        parts.append(Part(key, "grasp", f"Grasp table — {name}, {grasp_trials} trials", trials,
                          f"quadtrack sweep {name} --trials {grasp_trials} --workers 2 --seed {seed} "
                          f"--observer sto{cap}",
                          (("summary.png", f"{name}: grasp error per trial (green: success)"),),
                          f"On hardware: success {rate:.0%}, grasp error mean {err} m.", name))
    if motion_trials > 0:
        from quadtrack.experiments.campaigns import motion_sweep

        configs = motion_sweep.trial_configs("motions", motion_trials, MOTION_SEED, duration=duration)
        trials = tuple(Trial(c, folder=f"motions/trial_{c.seed:04d}") for c in configs)
        parts.append(Part("motions", "motions", f"Motion families — {motion_trials} random motions", trials,
                          f"quadtrack sweep motions --trials {motion_trials} --seed {MOTION_SEED}{cap}",
                          (), "Beyond the paper: random motions across the envelope.", "motions"))
    return parts
