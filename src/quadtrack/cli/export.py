"""``quadtrack export RUN_DIR --to rrd|mcap``: the recordings of a run made without ``--record``.

Reads the run's ``config.json`` and ``log.npz`` and writes ``recording.rrd`` and/or
``recording.mcap`` next to them (``experiments.recording.from_log``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="a run's folder (config.json, log.npz)")
    parser.add_argument("--to", required=True, metavar="FORMATS", help="rrd, mcap or rrd,mcap")


def main(args: argparse.Namespace) -> int:
    from quadtrack.errors import ConfigError
    from quadtrack.experiments.recording import parse_formats
    from quadtrack.experiments.recording.from_log import export, load_log
    from quadtrack.experiments.run.config import load_config
    from quadtrack.experiments.run.run_scenario import check_renderer
    from quadtrack.output_dir import writable_dir

    formats = parse_formats(args.to)
    log_path = args.run_dir / "log.npz"
    if not log_path.is_file():
        raise ConfigError(f"{args.run_dir}: no log.npz (give the folder a quadtrack run wrote)")
    config = load_config(args.run_dir / "config.json")
    log = load_log(log_path)
    check_renderer(config, formats)  # the recordings show the onboard camera, rendered from the log
    writable_dir(args.run_dir, "RUN_DIR")  # the recordings go beside the log
    for path in export(config, log, args.run_dir, formats):
        print(f"{path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0
