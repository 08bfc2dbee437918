"""One sweep trial, from its configuration to the files in its own directory.

A trial runs in a scratch directory of whichever machine executes it (a local process or a Ray
worker on another host) and hands back the files it wrote as bytes; only the process that drives
the sweep writes into ``OUT/trial_SSSS/``, each file atomically (a temporary name, then a rename),
``metrics.json`` last.  So ``metrics.json`` in a trial directory means the trial finished, a worker
killed half way leaves nothing behind, and a trial run twice (a retry racing a late original)
writes the same bytes twice and still counts once: the summary is built from the directories.

*Resume.*  A rerun into the same folder keeps a trial only when it is whole and its own
(:func:`damage`): ``config.json`` is this trial's configuration byte for byte, ``metrics.json``
(or ``error.json``) parses and names that configuration's SHA-256 (so a ``metrics.json`` from
another sweep's trial with the same seed is not taken for this one), and ``log.npz`` reads back,
every array.  A trial with another configuration is rerun silently (a changed command); a damaged
one (a truncated file, a bit flip, another run's result) is reported and rerun; neither stops the sweep.

*Disk errors.*  A file that cannot be written (a full disk, a folder made read-only) leaves no
temporary file behind and is raised as an ``OSError`` naming the final file, which stops the sweep.

A trial whose simulation raises is a recorded failure (``error.json``), as deterministic as a
success; a failure of the machinery around it (I/O, memory) is raised, so that the backend retries
the trial on a fresh worker.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadtrack.experiments.run.config import RunConfig, config_digest, to_dict
from quadtrack.validation import npz_problem

#: the file whose presence says a trial finished; written last
METRICS = "metrics.json"
#: a trial whose simulation raised: {"seed", "error"}
ERROR = "error.json"
#: exceptions that are the machine's fault, not the trial's: retried, never recorded as results
TRANSIENT = (OSError, MemoryError)
#: how often a trial is re-run after its worker died or hit a transient error
MAX_RETRIES = 3
#: metrics that measure the machine (wall-clock time), not the run: they differ between two runs
#: of the same seed and are left out when two sweeps are compared (``comparable``)
TIMING_FIELDS = ("wall_time_s", "real_time_factor", "kernel_warmup_s", "mpc_solve_ms_median", "mpc_solve_ms_p99")
#: the same for the channels of ``log.npz``: the MPC's update time at each tick (ms)
TIMING_CHANNELS = ("mpc_ms",)
#: the per-trial metrics a summary row keeps
ROW_KEYS = ("seed", "ee_target_distance_mean_m", "velocity_error_mean_mps", "target_lost", "fell", "safe_stop",
            "grasp_success", "grasp_error_m", "grasp_closed_at_s", "acquisitions", "convergence_time_s",
            "tracked_fraction", "search_time_s", "wall_time_s")


@dataclass(frozen=True)
class Trial:
    """One trial of a sweep: its configuration and its directory under the sweep's folder.

    Attributes:
        config: the run.
        folder: the directory, relative to the sweep's folder (default ``trial_SSSS``, from the seed).
        plots: also write the run's figures (``quadtrack run`` without ``--no-plots``).
        compare_baseline: also run woSTO and draw it in the figures (``--compare-baseline``).
    """

    config: RunConfig
    folder: str | None = None
    plots: bool = False
    compare_baseline: bool = False

    @property
    def name(self) -> str:
        return self.folder or f"trial_{self.config.seed:04d}"

    @property
    def config_text(self) -> str:
        """``config.json`` as written by ``save_config``: what a finished trial is matched against."""
        return json.dumps(to_dict(self.config), indent=2) + "\n"


def run_trial(trial: Trial) -> dict[str, bytes]:
    """Run one trial in a scratch directory; return ``{file name: contents}`` of what it wrote.

    The scratch directory is removed before returning, so nothing is left on a worker machine.
    """
    from quadtrack.experiments.run.run_scenario import execute

    config = trial.config
    with tempfile.TemporaryDirectory(prefix=f"quadtrack-trial{config.seed}-") as scratch:
        run_dir = Path(scratch) / "run"
        run_dir.mkdir()
        try:
            execute(config, run_dir, plots=trial.plots, compare_baseline=trial.compare_baseline)
        except TRANSIENT:
            raise
        except Exception as exc:  # the trial's own failure: a result like any other
            return error_files(config.seed, f"{type(exc).__name__}: {exc}", traceback.format_exc())
        return {p.name: p.read_bytes() for p in sorted(run_dir.iterdir()) if p.is_file()}


def error_files(seed: int, error: str, detail: str = "") -> dict[str, bytes]:
    """The files of a failed trial."""
    return {ERROR: (json.dumps({"seed": seed, "error": error, "detail": detail}, indent=2) + "\n").encode()}


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees either the old file or the whole new one.
    On failure the temporary file is removed and the ``OSError`` names ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None


def damage(trial: Trial, out: Path) -> str | None:
    """Why the trial's folder does not hold a whole result of this very trial (None: it does)."""
    trial_dir = out / trial.name
    marker = METRICS if (trial_dir / METRICS).is_file() else ERROR
    try:
        result = json.loads((trial_dir / marker).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"{marker} unreadable ({type(exc).__name__})"
    if not isinstance(result, dict):
        return f"{marker} holds no record"
    if marker == ERROR:
        return None if isinstance(result.get("error"), str) else f"{ERROR} holds no error"
    if "config_sha256" not in result:
        return f"{METRICS} names no configuration (written before resumes checked it)"
    if result["config_sha256"] != config_digest(trial.config_text):
        return f"{METRICS} is another run's"
    if (trial_dir / "log.npz").exists():
        problem = npz_problem(trial_dir / "log.npz")
        if problem is not None:
            return f"log.npz unreadable ({problem.split(':')[0]})"
    return None


def prepare(trial: Trial, out: Path) -> tuple[bool, str | None]:
    """Make the trial's directory ready: ``(done, damaged)`` — done if it already holds this
    trial's whole result (resume), else the reason it was damaged (None: no result, or a result
    of another configuration, which is a changed command, not damage).  Anything else in the folder
    is removed before this trial's configuration is written."""
    trial_dir = out / trial.name
    trial_dir.mkdir(parents=True, exist_ok=True)
    config_path = trial_dir / "config.json"
    try:
        ours = config_path.read_text() == trial.config_text
    except (OSError, UnicodeDecodeError):
        ours = False
    has_result = (trial_dir / METRICS).is_file() or (trial_dir / ERROR).is_file()
    damaged = damage(trial, out) if has_result and ours else None
    if has_result and ours and damaged is None:
        return True, None
    for stale in trial_dir.iterdir():
        if stale.is_file() or stale.is_symlink():
            stale.unlink()
    write_atomic(config_path, trial.config_text.encode())
    return False, damaged


def commit(trial: Trial, out: Path, files: dict[str, bytes]) -> None:
    """Write a finished trial's files into its directory, the result (``metrics.json`` or
    ``error.json``) last; the trial's ``config.json`` is the sweep's own and is kept."""
    trial_dir = out / trial.name
    marker = METRICS if METRICS in files else ERROR
    for name, data in files.items():
        if name not in (marker, "config.json"):
            write_atomic(trial_dir / name, data)
    (trial_dir / (ERROR if marker == METRICS else METRICS)).unlink(missing_ok=True)
    write_atomic(trial_dir / marker, files[marker])


def row(trial: Trial, out: Path) -> dict[str, Any]:
    """The summary row of a trial, read from its directory."""
    trial_dir = out / trial.name
    start = trial.config.target.get("start")
    if (trial_dir / METRICS).is_file():
        metrics = json.loads((trial_dir / METRICS).read_text())
        return {k: metrics.get(k) for k in ROW_KEYS} | {"start": start}
    if (trial_dir / ERROR).is_file():
        error = json.loads((trial_dir / ERROR).read_text())["error"]
    else:
        error = "no result"
    return {"seed": trial.config.seed, "error": error, "grasp_success": False}


def comparable(record: dict[str, Any]) -> dict[str, Any]:
    """A metrics record (or a summary, row by row) without its wall-clock fields, for comparing sweeps."""
    drop = {k: v for k, v in record.items() if k not in TIMING_FIELDS}
    if isinstance(drop.get("rows"), list):
        drop["rows"] = [comparable(r) for r in drop["rows"]]
    return drop


def trial_config(base: RunConfig, index: int, offset: float) -> RunConfig:
    """The config of trial ``index``: seed ``base.seed + index`` and a shifted target start."""
    seed = base.seed + index
    rng = np.random.default_rng(seed)
    shift = rng.uniform(-offset, offset, 3) * np.array([1.0, 1.0, 0.2])
    target = json.loads(json.dumps(base.target))
    if "start" in target:
        target["start"] = (np.asarray(target["start"]) + shift).tolist()
    else:
        target["waypoints"] = [[w[0], *(np.asarray(w[1:]) + shift)] for w in target["waypoints"]]
    return dataclasses.replace(base, seed=seed, target=target)
