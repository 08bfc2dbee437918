"""Replaying a NaN dump (``experiments.debug.nan_dump``): the run again from its configuration, to
the same latch, every array of the dump compared with the rerun's.

Apart from the dump's writer, which the full-dynamics run calls: the replay runs that run.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

from quadtrack.errors import ConfigError
from quadtrack.experiments.debug.nan_dump import DUMP_NAME, compare_dumps, load_dump


def replay(path: Path) -> dict:
    """Rerun the dump at ``path``; returns ``{"identical", "t_s", "step", "max_abs_difference": {...}}``."""
    from quadtrack.experiments.run.config import RunConfig, from_dict
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    dump = load_dump(path)
    try:
        data = json.loads(str(dump["config_json"]))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"dump {path}: config_json is not valid JSON: {exc}") from None
    config = from_dict(RunConfig, data, f"{path}:config")
    t_latch = float(dump["t"])
    # to the latch and one servo period beyond it (the latch happens inside that run, at the same step)
    config = dataclasses.replace(config, duration=t_latch + 2.0 / config.rates.servo_hz, settle=0.0, video=False)
    with tempfile.TemporaryDirectory(prefix="quadtrack-replay-") as tmp:
        run_dynamic(config, out_dir=Path(tmp))
        again = Path(tmp) / DUMP_NAME
        if not again.exists():
            return {"identical": False, "t_s": t_latch, "step": int(dump["step"]),
                    "why": "the rerun did not latch a NaN safe stop", "max_abs_difference": {}}
        diff = compare_dumps(dump, load_dump(again))
    return {"identical": all(v == 0.0 for v in diff.values()), "t_s": t_latch, "step": int(dump["step"]),
            "max_abs_difference": diff}
