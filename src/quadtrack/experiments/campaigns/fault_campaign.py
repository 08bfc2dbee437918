"""The fault campaign (``quadtrack faults``): each fault class injected into the full loop.

Each class is a short full-dynamics run of ``line-0.3`` (the target moving, the servo active) with
one or more ``sim.faults.FaultSpec`` — from ground-truth features where images are not the point,
from rendered images where they are (camera and detector faults) — or, for the configuration
class, a set of malformed configurations.  A class *survives* when

1. nothing raised out of the run (no crash);
2. no NaN, infinity or out-of-range torque reached MuJoCo, no non-finite state came out of it and
   MuJoCo raised none of its bad-state warnings (``FaultyRobot.violations`` is empty);
3. the robot ends standing (true base height >= ``STANDING_FRACTION`` of the robot's standing height
   ``RobotDescription.nominal_height``, tilt <= ``STANDING_TILT``) or
   in a latched safe stop that the metrics record (``safe_stop``: when, cause, action);
4. the loop did what that fault calls for (``FaultClass.expect``): e.g. a NaN reading latches a
   ``non_finite`` stop and the robot still stands; one missing frame is bridged; a target gone for
   good stops the commands.

The command writes ``DIR/faults.json``: ``classes`` (``{name, survived, detail, wall_s}``),
``survived_all``, ``wall_time_s``; and ``DIR/nan_dump/`` (the dump that the replay class replays).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadtrack.errors import ConfigError
from quadtrack.sim.faults import FaultSpec
from quadtrack.sim.rates import Rates

#: lowest true base height at the end that counts as standing, as a fraction of the robot's
#: standing height (0.28 m of the reference robot's 0.40 m), and the largest tilt (rad)
STANDING_FRACTION = 0.7
STANDING_TILT = 0.35
#: when the faults start (s): the robot trots and the arm servos by then
T_FAULT = 1.5
#: simulated time of each run (s)
DURATION = 3.0
#: the servo period of the campaign's runs (s): the default rates' (``sim.rates``)
SERVO_DT = Rates().servo_dt


@dataclass
class Result:
    """One run of a class: its metrics (``compute_metrics`` plus the dynamic outcome) and 30 Hz log."""

    metrics: dict[str, Any]
    log: dict[str, np.ndarray]
    faults: dict[str, Any]
    #: the robot's standing height (m), ``RobotDescription.nominal_height``
    nominal_height: float
    out_dir: Path | None = None


@dataclass(frozen=True)
class FaultClass:
    """A fault class of the campaign.

    Attributes:
        name: its name in ``faults.json``.  what: one line on the fault.
        faults: what is injected.  features, detector: the run's feature path.
        expect: ``f(result) -> None`` when the loop did what this fault calls for, else why not.
        overrides: extra ``RunConfig`` changes (e.g. an MPC time budget).
        run: the class's own check in place of a run (``f(out_dir) -> detail``; raises on failure).
        duration: simulated time of its run (s).
        profiles: the sensing profiles it applies to (the realistic IMU reports no attitude).
    """

    name: str
    what: str
    faults: tuple[FaultSpec, ...] = ()
    features: str = "ground-truth"
    detector: str = "markers"
    expect: Callable[[Result], str | None] | None = None
    overrides: Callable[[Any], Any] | None = None
    run: Callable[[Path], str] | None = None
    duration: float = DURATION
    profiles: tuple[str, ...] = ("ideal", "realistic")


# ---------------------------------------------------------------------------------------- expectations
def _stop(r: Result) -> dict | None:
    return r.metrics.get("safe_stop")


def latched(cause: str, action: str = "stand", standing: bool = True):
    """The safe stop latched for ``cause`` at or after the fault, with ``action``; and, for a
    stand, the robot still stands at the end."""

    def expect(r: Result) -> str | None:
        stop = _stop(r)
        if stop is None:
            return f"no safe stop latched (expected cause {cause})"
        if stop["cause"] != cause or stop["action"] != action:
            return f"safe stop {stop['cause']}/{stop['action']}, expected {cause}/{action}"
        if stop["t_s"] < T_FAULT - 1e-6:
            return f"safe stop latched at {stop['t_s']:.3f} s, before the fault"
        if standing and not _standing(r):
            return "latched, but the robot does not stand at the end"
        return None

    return expect


def no_stop(extra: Callable[[Result], str | None] | None = None):
    """No safe stop, the robot stands at the end, and ``extra`` holds."""

    def expect(r: Result) -> str | None:
        if _stop(r) is not None:
            return f"unexpected safe stop: {_stop(r)['detail']}"
        if not _standing(r):
            return "the robot does not stand at the end"
        return extra(r) if extra else None

    return expect


def _standing(r: Result) -> bool:
    f = r.faults
    return f["final_base_height_m"] >= STANDING_FRACTION * r.nominal_height and f["final_tilt_rad"] <= STANDING_TILT


def _lost(r: Result) -> np.ndarray:
    return r.log["lost"] > 0.5


def bridged(r: Result) -> str | None:
    """The missing frames were bridged: counted as dropout, never a lost target."""
    if r.metrics["dropout_frames"] < 1:
        return "no dropout recorded"
    if r.metrics["target_lost"]:
        return "the target was declared lost"
    return None


def lost_then_found(r: Result) -> str | None:
    """Lost (with zero commands while lost), then found again by the end."""
    lost = _lost(r)
    if not r.metrics["target_lost"]:
        return "the target was never declared lost"
    if lost[-1]:
        return "the target was not found again"
    return _zero_while_lost(r)


def lost_for_good(r: Result) -> str | None:
    lost = _lost(r)
    if not (r.metrics["target_lost"] and lost[-1]):
        return "the target is not lost at the end"
    return _zero_while_lost(r)


def _zero_while_lost(r: Result) -> str | None:
    lost = _lost(r)
    if np.any(r.log["v_B_cmd"][lost] != 0) or np.any(r.log["q_arm_dot_cmd"][lost] != 0):
        return "nonzero commands while the target was lost"
    return None


def tracking(min_in_view: float):
    def expect(r: Result) -> str | None:
        if r.metrics["target_in_view_fraction"] < min_in_view:
            return f"features in only {r.metrics['target_in_view_fraction']:.2f} of the frames (< {min_in_view})"
        if _lost(r)[-1]:
            return "the target is lost at the end"
        return None

    return expect


def every_frame_detected(r: Result) -> str | None:
    """Outliers in the image cost no detection: features in every frame the camera delivered (its
    own latency and drops, in the realistic profile, aside), and the target never lost."""
    n = len(r.log["t"])
    undetected = round((1.0 - r.metrics["target_in_view_fraction"]) * n) - r.metrics["frames_missing"]
    if undetected > 0:
        return f"{undetected} delivered frames without features (of {n})"
    if r.metrics["target_lost"]:
        return "the target was lost"
    return None


def fallbacks(minimum: int):
    def expect(r: Result) -> str | None:
        n = r.metrics["mpc_failures"]
        return None if n >= minimum else f"{n} MPC fallbacks, expected >= {minimum}"

    return expect


def speed_clamped(r: Result) -> str | None:
    """Out-of-range body commands did not drive the body beyond the locomotion's 1 m/s cap (plus
    the trot's ripple on the estimate), yet the robot did run at the cap."""
    speed = np.linalg.norm(r.log["v_B"][:, :2], axis=1)
    if speed.max() > 1.15:
        return f"body speed {speed.max():.2f} m/s beyond the 1.0 m/s cap"
    if speed.max() < 0.9:
        return f"body speed only {speed.max():.2f} m/s: the command never reached the cap"
    return None


def within_joint_limits(r: Result) -> str | None:
    """A joint-rate command towards the joint limits stopped at them: every arm joint within its
    limits up to 0.02 rad (the reference stops at the limit; the arm, arriving at the clamped
    1.5 rad/s, overshoots it by about 0.01 rad), and one of them at its limit (the command pushed)."""
    from quadtrack.robot.arm_kinematics import ArmKinematics
    from quadtrack.robot.description import RobotDescription

    kin = ArmKinematics(RobotDescription().arm)
    q = r.log["q_arm"]
    over = np.maximum(q - kin.upper, kin.lower - q)  # > 0 outside the limits
    if over.max() > 0.02:
        return f"an arm joint left its limits by {over.max():.3f} rad"
    if over.max() < -0.02:
        return f"no arm joint reached its limit (closest {-over.max():.3f} rad)"
    return None


# ---------------------------------------------------------------------------------------- special classes
def invalid_configs(out_dir: Path, command_line: Callable[[list[str]], int] | None = None) -> str:
    """Malformed configurations: each refused with a ``ConfigError`` that names the field; and, given
    the ``quadtrack`` entry point ``command_line`` (argv -> exit status), one through the command line."""
    from quadtrack.experiments.run.config import RunConfig, from_dict, merge, scenario_defaults, to_dict

    cases = [
        ({"scenario": "static", "duration": -1.0}, "duration"),
        ({"scenario": "static", "observer": "ekf"}, "observer"),
        ({"scenario": "static", "locomotion": {"mpc": {"solve_budget_ms": -2.0}}}, "solve_budget_ms"),
        ({"scenario": "static", "locomotion": {"max_speed": 0.0}}, "max_speed"),
        ({"scenario": "static", "faults": [{"kind": "meteor"}]}, "faults.kind"),
        ({"scenario": "static", "faults": [{"kind": "sensor", "channel": "lidar"}]}, "faults.channel"),
        ({"scenario": "static", "faults": [{"kind": "sensor", "channel": "gyro", "value": "7"}]}, "faults.value"),
        ({"scenario": "static", "gains": 3}, "gains"),
    ]
    base = to_dict(scenario_defaults("static"))
    from_dict(RunConfig, base)  # the complete, valid config each case spoils in one field
    for data, name in cases:
        try:
            from_dict(RunConfig, merge(base, data))
        except ConfigError as exc:
            if name not in str(exc):
                raise AssertionError(f"{data}: the error does not name {name!r}: {exc}") from None
        else:
            raise AssertionError(f"{data} was accepted")
    if command_line is None:
        return f"{len(cases)} malformed configs refused naming the field"
    # through the command line: exit status 2, one line, no traceback
    bad = out_dir / "bad_config.json"
    bad.write_text(json.dumps({"scenario": "static", "locomotion": {"mpc": {"solve_budget_ms": -2.0}}}))
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = command_line(["run", "--config", str(bad), "--out", str(out_dir / "bad_run")])
    lines = err.getvalue().strip().splitlines()
    if rc != 2 or len(lines) != 1 or "solve_budget_ms" not in lines[0]:
        raise AssertionError(f"quadtrack run --config (bad): exit {rc}, stderr {lines}")
    return f"{len(cases)} malformed configs refused naming the field; the CLI exits 2 with one line"


def nan_dump_replay(out_dir: Path) -> str:
    """A NaN in the gyro latches the stop and writes a dump; ``quadtrack replay`` reproduces it."""
    from quadtrack.experiments.debug.nan_dump import DUMP_NAME
    from quadtrack.experiments.debug.nan_replay import replay

    dump_dir = out_dir / "nan_dump"
    r = _run(FaultClass("nan_dump", "", (FaultSpec("sensor", T_FAULT, 0.1, channel="gyro", index=1),)), dump_dir)
    problem = _survival(r) or latched("non_finite")(r)
    if problem:
        raise AssertionError(problem)
    dump = dump_dir / DUMP_NAME
    if not dump.exists():
        raise AssertionError("no nan_dump.npz written at the NaN latch")
    result = replay(dump)
    if not result["identical"]:
        raise AssertionError(f"the replay differs: {result}")
    keys = ", ".join(result["max_abs_difference"])
    return f"dump at t={result['t_s']:.3f} s replayed: every array identical ({keys})"


# ---------------------------------------------------------------------------------------- the classes
def _sensor(channel: str, value: str, index: int = -1, duration: float = 0.1) -> FaultClass:
    where = "every entry" if index < 0 else f"entry {index}"
    return FaultClass(f"sensor_{value.replace('-', 'neg')}_{channel}", f"{value} in {where} of the {channel} stream "
                                                                       f"for {duration} s",
                      (FaultSpec("sensor", T_FAULT, duration, channel=channel, value=value, index=index),),
                      expect=latched("non_finite"),
                      # the realistic IMU has no attitude output: the controller estimates it
                      profiles=("ideal",) if channel == "attitude" else ("ideal", "realistic"))


def _budget(config):
    loco = config.locomotion
    return dataclasses.replace(config, locomotion=dataclasses.replace(
        loco, mpc=dataclasses.replace(loco.mpc, solve_budget_ms=5.0)))


def campaign(command_line: Callable[[list[str]], int] | None = None) -> list[FaultClass]:
    """Every class of the campaign, in the order they run; ``command_line`` is the ``quadtrack`` entry
    point the configuration class also goes through (``invalid_configs``)."""
    exc = [FaultClass(f"exception_{ch}", f"the {ch} controller raises once",
                      (FaultSpec("exception", T_FAULT, channel=ch),),
                      # outside the locomotion loops the robot brakes before it stands (sim.runner)
                      expect=latched("exception", action="brake" if ch in ("arm", "servo") else "stand"))
           for ch in ("estimator", "mpc", "leg_torques", "arm", "servo")]
    return [
        _sensor("gyro", "nan"), _sensor("accel", "inf"), _sensor("attitude", "nan"),
        _sensor("q_legs", "nan", index=4), _sensor("dq_legs", "inf"), _sensor("q_arm", "-inf", index=2),
        _sensor("dq_arm", "nan"),
        FaultClass("features_nan", "NaN feature pixels for 0.5 s (the camera's feature stream)",
                   (FaultSpec("features", T_FAULT, 0.5, value="nan"),), expect=no_stop(lost_then_found)),
        *exc,
        FaultClass("qp_infeasible", "the MPC's QPs are infeasible for 0.05 s",
                   (FaultSpec("qp_infeasible", T_FAULT, 0.05),), expect=no_stop(fallbacks(3))),
        FaultClass("qp_infeasible_persistent", "every QP from the fault on is infeasible",
                   (FaultSpec("qp_infeasible", T_FAULT),), expect=latched("qp_failures")),
        FaultClass("qp_over_budget", "MPC solves 6 ms late against a 5 ms budget for 0.04 s",
                   (FaultSpec("qp_slow", T_FAULT, 0.04, magnitude=6.0),), overrides=_budget,
                   expect=no_stop(fallbacks(3))),
        FaultClass("frozen_frames", "the camera re-delivers one frame for 0.5 s (images)",
                   (FaultSpec("frozen_frames", T_FAULT, 0.5),), features="image", expect=no_stop(lost_then_found)),
        FaultClass("corrupt_frames", "the camera delivers NaN images for 0.5 s (images)",
                   (FaultSpec("corrupt_frames", T_FAULT, 0.5),), features="image", expect=no_stop(lost_then_found)),
        FaultClass("dropped_frames", "30 % of the camera frames are lost from 1 s on (images)",
                   (FaultSpec("drop_frames", 1.0, magnitude=0.3),), features="image", expect=no_stop(tracking(0.7))),
        FaultClass("target_lost_1_frame", "no detection for one frame",
                   (FaultSpec("hide_target", T_FAULT, SERVO_DT * 0.9),), expect=no_stop(bridged)),
        FaultClass("target_lost_15_frames", "no detection for 15 frames (0.5 s)",
                   (FaultSpec("hide_target", T_FAULT, 0.5),), expect=no_stop(lost_then_found)),
        FaultClass("target_lost_for_good", "no detection from the fault on",
                   (FaultSpec("hide_target", T_FAULT),), expect=no_stop(lost_for_good)),
        FaultClass("marker_outliers", "four ArUco markers with ids not on the target in the image (images)",
                   (FaultSpec("marker_outliers", 0.0, magnitude=4),), features="image",
                   expect=no_stop(every_frame_detected)),
        FaultClass("marker_duplicates", "copies of the target's four markers elsewhere in the image (images)",
                   (FaultSpec("marker_duplicates", 0.0, magnitude=4),), features="image",
                   expect=no_stop(every_frame_detected)),
        FaultClass("spurious_boxes", "three small blobs of the target's colour in the image (images, bbox)",
                   (FaultSpec("spurious_boxes", 0.0, magnitude=3),), features="image", detector="bbox",
                   expect=no_stop(every_frame_detected)),
        FaultClass("command_out_of_range", "the servo's body and arm commands x20 for 2.5 s",
                   (FaultSpec("command", T_FAULT, 2.5, magnitude=20.0),), duration=4.0,
                   expect=no_stop(speed_clamped)),
        FaultClass("arm_past_joint_limits", "arm joint-rate commands of 3 rad/s towards the limits of joints 2, 3",
                   (FaultSpec("arm_command", T_FAULT, 1.2, rates=(0.0, -3.0, 3.0, 0.0, 0.0, 0.0)),),
                   expect=no_stop(within_joint_limits)),
        FaultClass("arm_torque_out_of_range", "the arm's torque commands x50 for 0.05 s",
                   (FaultSpec("torque", T_FAULT, 0.05, channel="arm", magnitude=50.0),), expect=no_stop()),
        FaultClass("push_past_tilt", "a 0.2 s roll push past the 0.7 rad tilt limit",
                   (FaultSpec("push", T_FAULT, 0.2, wrench=(0.0, 300.0, 0.0, 150.0, 0.0, 0.0)),),
                   expect=latched("tilt", action="damp", standing=False)),
        FaultClass("invalid_config", "malformed configurations (CLI and file)",
                   run=functools.partial(invalid_configs, command_line=command_line)),
        FaultClass("nan_dump_replay", "a NaN latch's dump, replayed by quadtrack replay to the same state",
                   run=nan_dump_replay),
    ]


# ---------------------------------------------------------------------------------------- running
def _config(fc: FaultClass, sensors: str = "ideal"):
    from quadtrack.experiments.run.config import RunConfig, with_sensors
    from quadtrack.experiments.run.scenarios import get_scenario

    sc = get_scenario("line-0.3")
    # the paper's mode (its STO and law): a lost target stops the commands rather than being searched for
    config = RunConfig(scenario=f"faults:{fc.name}", duration=fc.duration, settle=0.0, target=sc.motion.to_dict(),
                       features=fc.features, detector=fc.detector, faults=fc.faults, observer="sto")
    config = with_sensors(config, sensors) if sensors != "ideal" else config
    return fc.overrides(config) if fc.overrides else config


def _run(fc: FaultClass, out_dir: Path | None = None, sensors: str = "ideal") -> Result:
    from quadtrack.experiments.measure.metrics import compute_metrics
    from quadtrack.experiments.run.dynamic_run import run_dynamic

    config = _config(fc, sensors)
    log, _, outcome = run_dynamic(config, out_dir=out_dir)
    metrics = compute_metrics(log, config.settle)
    metrics.update(safe_stop=outcome.safe_stop, mpc_failures=outcome.mpc_failures, fell=outcome.fell,
                   frames_missing=outcome.frames_missing)
    return Result(metrics, {k: np.asarray(v) for k, v in log.data.items()}, outcome.faults,
                  config.robot.nominal_height, out_dir)


def _survival(r: Result) -> str | None:
    """The campaign's common criteria (2 and 3 of the module docstring); None when they hold."""
    f = r.faults
    if f["violations"]:
        return "reached the simulator: " + "; ".join(f["violations"][:3])
    if not f["injected"]:
        return "the fault never acted"
    if _stop(r) is None and not _standing(r):
        return (f"not standing at the end (height {f['final_base_height_m']:.2f} m, tilt {f['final_tilt_rad']:.2f} rad)"
                " and no safe stop latched")
    return None


def _describe(r: Result) -> str:
    f, stop = r.faults, _stop(r)
    parts = [f"injected {', '.join(f['injected'])}"]
    parts.append(f"safe stop {stop['cause']}/{stop['action']} at {stop['t_s']:.3f} s" if stop else "no safe stop")
    parts.append(f"end: height {f['final_base_height_m']:.2f} m, tilt {f['final_tilt_rad']:.2f} rad")
    parts.append(f"lost {r.metrics['target_lost']}, in view {r.metrics['target_in_view_fraction']:.2f}, "
                 f"MPC fallbacks {r.metrics['mpc_failures']}")
    return "; ".join(parts)


def run_class(fc: FaultClass, out_dir: Path, sensors: str = "ideal") -> dict[str, Any]:
    """Run one class with the sensing profile ``sensors``; ``{name, survived, detail, wall_s}``.
    Any exception is a crash: not survived."""
    t0 = time.perf_counter()
    try:
        if fc.run is not None:
            detail, survived = fc.run(out_dir), True
        else:
            r = _run(fc, sensors=sensors)
            problem = _survival(r) or (fc.expect(r) if fc.expect else None)
            survived = problem is None
            detail = _describe(r) if survived else f"{problem} ({_describe(r)})"
    except AssertionError as exc:
        survived, detail = False, str(exc)
    except Exception as exc:  # noqa: BLE001 - a crash is this class's result, the campaign goes on
        survived = False
        detail = f"crash: {type(exc).__name__}: {exc} | " + traceback.format_exc(limit=3).replace("\n", " | ")
    return {"name": fc.name, "what": fc.what, "survived": survived, "detail": detail,
            "wall_s": round(time.perf_counter() - t0, 2)}


