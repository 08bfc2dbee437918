"""``quadtrack run SCENARIO``: run one experiment and write config, log, plots and metrics."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from quadtrack import interrupt, validation
from quadtrack.cli import options
from quadtrack.cli.command import QUADTRACK_CLI
from quadtrack.errors import ConfigError
from quadtrack.experiments.run.config import (
    BEHAVIOUR_MODES,
    DETECTORS,
    FEATURES,
    OBSERVERS,
    SENSORS,
    WORLDS,
    RunConfig,
    read_config_file,
    resolve,
)
from quadtrack.experiments.run.run_scenario import check_renderer, execute
from quadtrack.output_dir import AtomicOutputDir

#: how ``--via`` starts the controller node (this interpreter, this package's command line)
CONTROL_NODE = [*QUADTRACK_CLI, "node", "control"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario name (see `quadtrack scenarios`)")
    parser.add_argument("--robot", type=options.robot, default=None, metavar="NAME|FILE.yaml",
                        help=options.ROBOT_HELP)
    parser.add_argument("--world", choices=WORLDS, default=None,
                        help="world to run in (default dynamic: MuJoCo, images)")
    parser.add_argument("--observer", choices=OBSERVERS, default=None,
                        help="kalman (default: the target track), sto (the paper's STO) or none (woSTO)")
    parser.add_argument("--behaviours", choices=BEHAVIOUR_MODES, default=None,
                        help="full (search/approach/track/lost), paper (the paper's law alone); "
                             "auto (default): paper for sto/none, full for kalman")
    parser.add_argument("--seed", type=validation.seed, default=None, help="random seed (default 0)")
    parser.add_argument("--duration", type=validation.positive_float, default=None,
                        help="simulated time in s (default: scenario's)")
    parser.add_argument("--settle", type=validation.non_negative_float, default=None,
                        help="metrics average over t >= settle s (10)")
    parser.add_argument("--target", type=Path, default=None, help="target motion file (YAML or JSON)")
    parser.add_argument("--config", type=Path, default=None,
                        help="a config.json written by a run, or a partial one (JSON or YAML) overriding the "
                             "scenario's defaults")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default runs/NAME)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out folder")
    parser.add_argument("--features", choices=FEATURES, default=None,
                        help="image (detector on the rendered image, default) or ground-truth (ablation)")
    parser.add_argument("--no-virtual-camera", action="store_true", default=None,
                        help="ablation: h_t in the real, trotting camera frame (roll and pitch not removed; "
                             "ibvs.virtual_camera = false)")
    parser.add_argument("--detector", choices=DETECTORS, default=None, help="markers (ArUco) or bbox")
    parser.add_argument("--video", action="store_true", default=None,
                        help="write video.mp4 (onboard + third-person; dynamic world)")
    parser.add_argument("--sensors", choices=SENSORS, default=None,
                        help="ideal (exact readings, default) or realistic (datasheet noise and bias, camera latency "
                             "and drops, model mismatch, estimated attitude; dynamic world)")
    parser.add_argument("--latency", type=validation.non_negative_float, default=None,
                        help="camera latency (s; dynamic world)")
    parser.add_argument("--drop", type=validation.probability, default=None,
                        help="camera frame-drop probability in [0, 1) (dynamic world)")
    parser.add_argument("--pixel-noise", type=validation.non_negative_float, default=None,
                        help="image noise (grey levels, dynamic) or feature noise (px, kinematic), std")
    parser.add_argument("--compare-baseline", action="store_true",
                        help="also run woSTO and plot both (paper Fig. 5b / 6a)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--record", default=None, metavar="FORMATS",
                        help="also write recording.rrd (rerun) and/or recording.mcap (ROS 2, Foxglove): rrd, mcap "
                             "or rrd,mcap (dynamic world; pip install -e '.[record]')")
    parser.add_argument("--via", choices=("dds", "zenoh"), default=None,
                        help="run the controller as a ROS 2 node in a second process, the simulator as another, "
                             "over DDS or Zenoh on loopback (pip install -e '.[ros2]'; docs/ros2.md)")


def command_line_layer(args: argparse.Namespace) -> dict[str, Any]:
    """The command-line options as a config override (only those given)."""
    from quadtrack.sim.target_motion import load_motion

    layer: dict[str, Any] = {}
    if args.target is not None:
        layer["target"] = load_motion(args.target).to_dict()
    if args.robot is not None:
        layer["robot_model"] = args.robot
    if (args.observer is not None or args.world is not None) and args.behaviours is None:
        layer["behaviours"] = "auto"  # resolved again for the observer and world asked for
    for name in ("world", "observer", "behaviours", "seed", "duration", "settle", "features", "detector", "sensors",
                 "video"):
        value = getattr(args, name)
        if value is not None:
            layer[name] = value
    timing = {k: v for k, v in (("latency", args.latency), ("drop_probability", args.drop)) if v is not None}
    if timing:
        layer["sim"] = {"camera_timing": timing}
    if args.no_virtual_camera:
        layer["ibvs"] = {"virtual_camera": False}
    if args.pixel_noise is not None:
        layer.setdefault("sim", {})["noise"] = {"pixel": args.pixel_noise}
        layer["kinematic"] = {"pixel_noise": args.pixel_noise}
    return layer


def resolve_config(args: argparse.Namespace) -> RunConfig:
    """The scenario's defaults, overridden by a config file and then by the command-line options."""
    layers = [read_config_file(args.config)] if args.config is not None else []
    layers.append(command_line_layer(args))
    scenario = args.scenario
    if scenario is None and args.config is None and args.target is not None:
        scenario = "custom"
    return resolve(layers, scenario)


def main(args: argparse.Namespace) -> int:
    config = resolve_config(args)
    if args.compare_baseline and (config.observer == "none" or args.no_plots):
        raise ConfigError("--compare-baseline runs woSTO beside the run's observer for the plots: it needs "
                          "--observer sto or kalman and no --no-plots")
    out_dir = args.out or Path("runs") / f"{config.scenario}-{config.world}-{config.observer}-seed{config.seed}"
    record = ()
    if args.record is not None:
        from quadtrack.experiments.recording import parse_formats

        record = parse_formats(args.record)
        if config.world != "dynamic":
            raise ConfigError(f"--record needs the dynamic world (MuJoCo), not {config.world!r}")
    check_renderer(config, record)  # before the output folder and the clock
    with interrupt.stop_on_sigint():
        output = AtomicOutputDir(out_dir, overwrite=args.overwrite)
        with output as tmp:
            simulator = None
            if args.via is not None:
                from quadtrack.ros2.split_run import simulator_via

                simulator = simulator_via(args.via, CONTROL_NODE)
            metrics = execute(config, tmp, plots=not args.no_plots, compare_baseline=args.compare_baseline,
                              record=record, simulator=simulator)
            output.complete = metrics["status"] == "complete"
    if metrics["status"] == "interrupted":
        where = (f"{out_dir} still holds the previous run (an interrupted run never replaces one)"
                 if output.kept_old else f"the log and metrics so far are in {out_dir}")
        print(f"quadtrack: interrupted after {metrics['simulated_s']:.2f} s of {config.duration:g} s; {where}",
              file=sys.stderr)
        return 130
    keys = ["ee_target_distance_mean_m", "ee_target_distance_final_m", "velocity_error_mean_mps",
            "velocity_error_final_mps", "target_in_view_fraction", "target_lost", "real_time_factor"]
    keys += [k for k in ("fell", "grasp_success", "grasp_error_m", "mpc_solve_ms_median") if k in metrics]
    print(f"{config.scenario} [{config.world}, observer={config.observer}, seed={config.seed}] -> {out_dir}")
    for key in keys:
        value = metrics[key]
        print(f"  {key:32s} {value:.4f}" if isinstance(value, float) else f"  {key:32s} {value}")
    if metrics.get("safe_stop"):
        stop = metrics["safe_stop"]
        print(f"  safe stop: t={stop['t_s']:.3f} s, {stop['cause']} -> {stop['action']}: {stop['detail']}")
    return 0
