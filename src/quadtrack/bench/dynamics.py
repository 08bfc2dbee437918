"""``quadtrack bench dynamics``: the legs' mass matrix and bias forces, hand-written kernels against
MuJoCo on the controller's model, per torque-loop tick, on the same states.

* **hand-written** (what the leg controller uses): for each of the four legs the compiled
  ``leg_kernels.mass_matrix`` (CRBA, closed form) and ``leg_kernels.nonlinear_torques`` (RNEA
  with zero joint acceleration), fixed base in B, gravity ``R_I_B^T g`` — one compiled call per tick.
* **MuJoCo** (what the arm uses): ``arm.dynamics_model.ControllerDynamics.update`` on the
  controller's robot-only model — the state written, then ``mj_kinematics, mj_comPos, mj_crb,
  mj_fullM, mj_comVel, mj_rne`` — which gives ``M`` (nv, nv) and ``n`` (nv,) of the whole
  floating-base robot, legs and arm, in one pass.

The states are the controller's own at each torque tick (estimated base, joint encoders) during a
closed-loop trot in the MuJoCo world (``--record-seconds`` at ``--vx``).  Agreement is checked on
those states with the base at rest (the hand-written model is fixed-base, as eq:swing_leg_control):
the legs' blocks of MuJoCo's ``M`` and ``n`` against the kernels'.  With the base moving, MuJoCo's
``n`` also holds the base's velocity terms that the leg model leaves out; their size is reported
apart (a modelling difference, not a numerical one).  The timings run the two models tick by
tick, back to back, over ``--repeat`` passes of the sequence (after one untimed pass) and report
the median and 90th percentile of one tick (us), each call timed with ``perf_counter_ns``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from quadtrack import validation
from quadtrack.geometry import GRAVITY
from quadtrack.jit import jit
from quadtrack.locomotion import leg_kernels as K

#: gravity in the world frame (m/s^2), as the controller's MuJoCo model has it
GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vx", type=validation.finite_float, default=0.4, help="forward velocity of the trot (m/s)")
    parser.add_argument("--record-seconds", type=validation.positive_float, default=2.0,
                        help="walking time recorded (s): its torque ticks are the states")
    parser.add_argument("--repeat", type=validation.bounded_int(1, 1000), default=5,
                        help="timed passes over the states, per model")


@jit
def hand_tick(params, q, dq, g_body, M, n):
    """The four legs' ``M`` (4, 3, 3) and ``n`` (4, 3) by the hand-written kernels, written in place."""
    for leg in range(4):
        prm = params[leg]
        q0, q1, q2 = q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]
        m = K.mass_matrix(prm, q1, q2)
        for k in range(9):
            M[leg, k // 3, k % 3] = m[k]
        t = K.nonlinear_torques(prm, q0, q1, q2, dq[3 * leg], dq[3 * leg + 1], dq[3 * leg + 2],
                                g_body[0], g_body[1], g_body[2])
        n[leg, 0], n[leg, 1], n[leg, 2] = t[0], t[1], t[2]


def record_states(vx: float, seconds: float) -> list[tuple[np.ndarray, ...]]:
    """``(p_B, R_I_B, v_B, omega_B, q_legs, dq_legs, q_arm, dq_arm)`` at each torque tick of a
    closed-loop trot, as the controller sees them (its estimate and the encoders)."""
    from quadtrack.locomotion.controller import LocomotionController
    from quadtrack.sim.mujoco_world import MujocoWorld
    from quadtrack.sim.runner import MultiRateRunner
    from quadtrack.sim.target_motion import SegmentMotion

    world = MujocoWorld(SegmentMotion(np.array([-30.0, 30.0, 3.0]), []))
    ctrl = LocomotionController(world.desc)
    ctrl.set_command(vx, 0.0, 0.0)
    states: list[tuple[np.ndarray, ...]] = []
    inner = ctrl.leg_torques

    def recording(t, joints):
        est = ctrl.estimate
        if t >= ctrl.config.stand_time:
            states.append(tuple(np.array(a, dtype=float) for a in (
                est.position, est.R_I_B, est.velocity, est.omega_body, joints.q_legs, joints.dq_legs,
                joints.q_arm, joints.dq_arm)))
        return inner(t, joints)

    ctrl.leg_torques = recording
    MultiRateRunner(world, ctrl).run(ctrl.config.stand_time + seconds)
    return states


def agreement(states, params: np.ndarray, dyn) -> tuple[float, float, float]:
    """``(max |dM|, max |dn|, max base-motion terms)`` over ``states`` (``record_states``' layout):
    the legs' blocks of ``dyn``'s (``ControllerDynamics``) ``M`` (kg m^2) and ``n`` (N m) with the base
    at rest against the hand-written kernels, then how far ``n`` moves with the base's own velocity (N m)."""
    legs = dyn.leg_v.reshape(4, 3)
    M, n = np.zeros((4, 3, 3)), np.zeros((4, 3))
    zero = np.zeros(3)
    dM = dn = neglected = 0.0
    for p, R, v, w, ql, dql, qa, dqa in states:
        hand_tick(params, ql, dql, np.ascontiguousarray(R.T @ GRAVITY_WORLD), M, n)
        dyn.update(p, R, zero, zero, ql, dql, qa, dqa)
        for leg in range(4):
            dM = max(dM, float(np.abs(dyn.M[np.ix_(legs[leg], legs[leg])] - M[leg]).max()))
            dn = max(dn, float(np.abs(dyn.n[legs[leg]] - n[leg]).max()))
        dyn.update(p, R, v, w, ql, dql, qa, dqa)
        neglected = max(neglected, float(np.abs(dyn.n[legs.ravel()] - n.ravel()).max()))
    return dM, dn, neglected


def run(args: argparse.Namespace) -> dict:
    from quadtrack.arm.dynamics_model import ControllerDynamics
    from quadtrack.locomotion.leg_model import make_leg_models
    from quadtrack.robot.description import RobotDescription

    desc = RobotDescription()
    states = record_states(args.vx, args.record_seconds)
    params = np.ascontiguousarray([leg.params for leg in make_leg_models(desc.leg_chains)])
    dyn = ControllerDynamics(desc)
    dM, dn, neglected = agreement(states, params, dyn)
    M, n = np.zeros((4, 3, 3)), np.zeros((4, 3))
    g_body = [np.ascontiguousarray(s[1].T @ GRAVITY_WORLD) for s in states]
    clock = time.perf_counter_ns
    hand, mj = [], []
    for r in range(args.repeat + 1):  # the first pass untimed: caches, branch predictors
        for s, g in zip(states, g_body, strict=True):
            # tick by tick, the two models back to back: a load change on a shared machine hits
            # both, and the median over ticks leaves out the ticks a preemption fell on
            t0 = clock()
            hand_tick(params, s[4], s[5], g, M, n)
            t1 = clock()
            dyn.update(*s)
            t2 = clock()
            if r:
                hand.append(t1 - t0)
                mj.append(t2 - t1)
    hand_us, mj_us = 1e-3 * float(np.median(hand)), 1e-3 * float(np.median(mj))
    faster = "hand-written legs" if hand_us <= mj_us else "MuJoCo on the controller's model"
    return {
        "states": len(states),
        "hand_written_us_per_tick": round(hand_us, 3),
        "hand_written_us_p90": round(1e-3 * float(np.percentile(hand, 90)), 3),
        "mujoco_us_per_tick": round(mj_us, 3),
        "mujoco_us_p90": round(1e-3 * float(np.percentile(mj, 90)), 3),
        "mujoco_over_hand_written": round(mj_us / hand_us, 1),
        "max_abs_diff_M_kg_m2": float(f"{dM:.3g}"),
        "max_abs_diff_n_Nm": float(f"{dn:.3g}"),
        "base_motion_terms_left_out_max_Nm": float(f"{neglected:.3g}"),
        "mujoco_nv": int(dyn.model.nv),
        "faster": faster,
    }
