"""``quadtrack faults --out DIR``: the fault campaign (``experiments.fault_campaign``), each fault
class injected into the full loop; writes ``DIR/faults.json``.  Exit status 1 when a class fails."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from quadtrack.errors import ConfigError
from quadtrack.experiments.campaigns.fault_campaign import DURATION, T_FAULT, campaign, run_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/faults"), help="output folder (faults.json)")
    parser.add_argument("--only", default=None, help="comma-separated class names to run (default: all)")
    parser.add_argument("--sensors", choices=("ideal", "realistic"), default="ideal",
                        help="sensing profile of the runs (default ideal)")
    parser.add_argument("--list", action="store_true", help="list the classes and exit")



def main(args: argparse.Namespace) -> int:
    classes = campaign(args.command_line)  # the command line itself (cli.main), for the refusal checks
    if args.list:
        for fc in classes:
            print(f"{fc.name:28s} {fc.what}")
        return 0
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        if not names:
            raise ConfigError(f"--only {args.only!r} names no fault class; allowed: a comma-separated list of "
                              "the classes in quadtrack faults --list")
        known = {fc.name for fc in classes}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError(f"--only: unknown class(es) {', '.join(unknown)}; see quadtrack faults --list")
        classes = [fc for fc in classes if fc.name in names]
    from quadtrack.output_dir import locked_dir

    skipped = [{"name": fc.name, "why": f"not applicable to the {args.sensors} sensing profile"}
               for fc in classes if args.sensors not in fc.profiles]
    classes = [fc for fc in classes if args.sensors in fc.profiles]
    if not classes:  # "survived all" over no class would say nothing
        raise ConfigError(f"--only {args.only}: none of these classes applies to --sensors {args.sensors}; "
                          f"allowed: classes of that profile (quadtrack faults --list)")
    out: Path = args.out
    with locked_dir(out):
        # the MPC logs each fallback as a warning: here they are the point, and faults.json counts them
        logging.getLogger("quadtrack.locomotion.mpc").setLevel(logging.ERROR)
        t0 = time.perf_counter()
        rows = []
        for fc in classes:
            row = run_class(fc, out, args.sensors)
            rows.append(row)
            print(f"{'survived' if row['survived'] else 'FAILED  '} {fc.name:28s} {row['wall_s']:6.1f} s  "
                  f"{row['detail']}", flush=True)
        report = {"classes": rows, "survived_all": all(r["survived"] for r in rows), "n_classes": len(rows),
                  "wall_time_s": round(time.perf_counter() - t0, 1), "run_duration_s": DURATION,
                  "fault_start_s": T_FAULT, "sensors": args.sensors, "skipped": skipped}
        tmp = out / "faults.json.part"
        tmp.write_text(json.dumps(report, indent=2) + "\n")
        tmp.replace(out / "faults.json")
        print(f"{sum(r['survived'] for r in rows)}/{len(rows)} classes survived in {report['wall_time_s']} s "
              f"-> {out / 'faults.json'}")
        return 0 if report["survived_all"] else 1
