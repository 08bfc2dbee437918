"""``quadtrack bench mpc``: time of one MPC update (build + solve) per QP backend on a trot.

The sequence of MPC inputs (state, feet, contact table, command, reference origin) is recorded from
a closed-loop trot in the MuJoCo world (``--record-seconds`` of walking at ``--vx``), or, with
``--synthetic``, generated from the gait schedule with a body moving at ``--vx`` and small
roll/pitch oscillations.  Every backend then replays the same sequence with a fresh controller
(warm start as in closed loop).  Reported per backend: median and p99 of one update (build, solve
and the controller's glue), of the build (reference, lever arms, condensed QP) and of the solve
(ms), failures, and the largest difference of the applied forces from the first backend's (N).

Before timing, each backend replays the first updates once untimed: the first call of a compiled
kernel (``quadtrack.jit``) compiles it or loads it from Numba's cache, and backends import lazily.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from quadtrack import validation
from quadtrack.locomotion.mpc import STATUS_OK


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vx", type=validation.finite_float, default=0.4, help="forward velocity of the trot (m/s)")
    parser.add_argument("--record-seconds", type=validation.positive_float, default=3.0,
                        help="walking time recorded (s)")
    parser.add_argument("--synthetic", action="store_true", help="synthetic trot instead of a MuJoCo recording")
    parser.add_argument("--repeat", type=validation.bounded_int(1, 1000), default=3,
                        help="replays of the sequence per backend")
    parser.add_argument("--backends", default="", help="comma-separated backends (default: all installed)")


def record_trot(vx: float, seconds: float) -> list[tuple]:
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.runner import MultiRateRunner
    from quadtrack.sim.target_motion import SegmentMotion

    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    ctrl = LocomotionController(world.desc)
    ctrl.set_command(vx, 0.0, 0.0)
    calls: list[tuple] = []
    inner = ctrl.mpc.update

    def recording(t, x0, feet, contacts, command, origin=None):
        calls.append((t, np.array(x0), np.array(feet), np.array(contacts), command,
                      None if origin is None else np.array(origin)))
        return inner(t, x0, feet, contacts, command, origin)

    ctrl.mpc.update = recording
    MultiRateRunner(world, ctrl).run(ctrl.config.stand_time + seconds)
    return [c for c in calls if c[0] >= ctrl.config.stand_time]


def synthetic_trot(vx: float, seconds: float) -> list[tuple]:
    from quadtrack.geometry import GRAVITY
    from quadtrack.locomotion.gait import PhaseGait
    from quadtrack.locomotion.mpc_problem import BodyCommand
    from quadtrack.locomotion.srb_model import com_state

    gait = PhaseGait()
    hips = np.array([[0.24, -0.134], [0.24, 0.134], [-0.24, -0.134], [-0.24, 0.134]])
    calls = []
    for k in range(int(seconds * 100)):
        t = 0.01 * k
        p = np.array([vx * t, 0.0, 0.46])
        rp = 0.02 * np.sin(2 * np.pi * t / gait.config.period + np.array([0.0, 1.0]))
        # the loop's own state builder (plan_inputs): the CoM at the frame's origin, level heading
        x0 = com_state(np.array([rp[0], rp[1], 0.0]), p, np.array([vx, 0.0, 0.0]), np.eye(3),
                       np.array([0.1 * rp[1], 0.1 * rp[0], 0.0]), np.zeros(3), GRAVITY)
        feet = np.zeros((4, 3))
        feet[:, :2] = p[:2] + hips
        contacts = gait.schedule(t, 10, 0.03)
        calls.append((t, x0, feet, contacts, BodyCommand(vx=vx, height=0.46), None))
    return calls


def run(args: argparse.Namespace) -> dict:
    from quadtrack.locomotion.blas_threads import limit_blas_threads
    from quadtrack.locomotion.mpc import ConvexMpc, MpcConfig
    from quadtrack.locomotion.qp_solvers import DEFAULT_BACKEND, available_backends
    from quadtrack.locomotion.srb_model import SrbParams

    blas_pinned = limit_blas_threads(1)
    t0 = time.perf_counter()
    calls = synthetic_trot(args.vx, args.record_seconds) if args.synthetic else record_trot(args.vx,
                                                                                            args.record_seconds)
    record_s = time.perf_counter() - t0
    srb, _ = SrbParams.from_description()
    backends = [b for b in args.backends.split(",") if b] or available_backends()
    figures: dict = {"sequence": "synthetic" if args.synthetic else "mujoco trot recording",
                     "updates": len(calls), "repeat": args.repeat, "record_s": round(record_s, 2),
                     "blas_single_thread": blas_pinned, "default_backend": DEFAULT_BACKEND}
    reference: list[np.ndarray] = []
    for name in backends:
        warm_up = ConvexMpc(srb, MpcConfig(backend=name))
        for (t, x0, feet, contacts, command, origin) in calls[:20]:
            warm_up.update(t, x0, feet, contacts, command, origin)
        total, build, solve, forces, failures = [], [], [], [], 0
        for r in range(args.repeat):
            mpc = ConvexMpc(srb, MpcConfig(backend=name))
            for (t, x0, feet, contacts, command, origin) in calls:
                t1 = time.perf_counter()
                out = mpc.update(t, x0, feet, contacts, command, origin)
                total.append((time.perf_counter() - t1) * 1e3)
                build.append(out.build_ms)
                solve.append(out.solve_ms)
                failures += out.status != STATUS_OK
                if r == 0:
                    forces.append(out.forces)
        if not reference:
            reference = forces
        diff = max(float(np.abs(a - b).max()) for a, b in zip(forces, reference, strict=True))
        figures[name] = {"update_ms_median": round(float(np.median(total)), 3),
                         "update_ms_p99": round(float(np.percentile(total, 99)), 3),
                         "build_ms_median": round(float(np.median(build)), 3),
                         "build_ms_p99": round(float(np.percentile(build, 99)), 3),
                         "solve_ms_median": round(float(np.median(solve)), 3),
                         "solve_ms_p99": round(float(np.percentile(solve, 99)), 3),
                         "failures": int(failures),
                         f"max_force_diff_vs_{backends[0]}_N": round(diff, 4)}
    ranked = sorted(backends, key=lambda b: figures[b]["update_ms_median"])
    figures["fastest_by_median"] = ranked[0]
    return figures
