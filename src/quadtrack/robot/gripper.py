"""Any gripper: one or two finger joints, hinge or slide, opening in either direction.

The controller commands an *opening* ``w`` (m, 0 closes the gripper; ``GraspController``), the
world reads one back.  A gripper maps it to joint targets through its *opening fraction*
``s = clip(w / w_max, 0, 1)``::

    q_i(s) = q_i^closed + s (q_i^open - q_i^closed)          i = 1 .. n_joints (m or rad)

and reads the opening of joint values ``q`` as ``w = w_max Σ_i σ_i (q_i - q_i^closed) / Σ_i |q_i^open -
q_i^closed|`` with ``σ_i = sign(q_i^open - q_i^closed)``, so both directions of travel work.

Where ``q^open`` and ``q^closed`` come from: the mapping file's ``gripper: {open: [...], closed:
[...]}`` when given, else **the range rule**: each joint's *closed* value is the end of its range
nearer zero (MuJoCo models put a gripper's zero at the closed fingers: the built-in slides
``[0, w/2]``, the Franka hand's ``[0, 0.04]``, WX250s' ``[0.015, 0.037]`` and ``[-0.037, -0.015]``,
Z1's hinge ``[-1.52, 0]``), the *open* value the other end.

``w_max`` (m) is the travel of the end-effector point: for a slide joint ``|q^open - q^closed|``, for a
hinge ``r |q^open - q^closed|`` with ``r`` the distance from the end-effector site to the hinge's
axis.  For the built-in two-slide gripper that is its ``max_opening``.

Couplings: a joint equality between two gripper joints (``q_1 = p_0 + p_1 q_2 + ...``) must hold at
both ends, or the gripper is refused; the world then servos every joint to its target, which the
equality keeps.  The model's own actuators on the gripper joints, and on tendons made of gripper
joints only (the Franka hand's ``split``), are removed and replaced by one position servo per joint
(``robot.mjcf.add_actuators_and_sensors``), so no actuator fights another; the servo's gain and
force limit are the model's own where its actuator is a position servo on the joint itself
(``kp = gear^2 * gain``), else the description's (N/m, N) taken at the end-effector point: on a
hinge at lever ``r`` that is ``kp r^2`` (N m/rad) and ``F r`` (N m), the same stiffness and force
at the fingertips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ModelError, require

#: Equalities and ranges hold to this (m or rad).
GRIPPER_TOLERANCE = 1e-6


#: N: the most a gripper's servo squeezes with at the end-effector point (the built-in gripper's
#: servo limit); a model actuator that could give more is limited to it (``model_reading``)
MAX_GRIP_FORCE = 20.0


def _mujoco():
    from quadtrack.mujoco_runtime import import_mujoco

    return import_mujoco()


@dataclass(frozen=True)
class GripperLaw:
    """The joint values of a gripper's ends and its opening (see the module docstring).

    Attributes:
        closed, open: joint values (m or rad) of the closed and open gripper, (n,).
        max_opening: ``w_max`` (m).
        levers: per joint, the end-effector point's travel per unit of joint motion: 1 for a slide,
            ``r`` (m/rad) for a hinge, (n,); empty: all 1.
    """

    closed: tuple[float, ...]
    open: tuple[float, ...]
    max_opening: float
    levers: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        require(len(self.closed) == len(self.open) >= 1, ModelError,
                f"gripper: closed has {len(self.closed)} values and open {len(self.open)}; give one per joint")
        require(self.max_opening > 0 and math.isfinite(self.max_opening), ModelError,
                f"gripper: the opening travel is {self.max_opening} m; allowed: > 0 (open and closed must differ)")
        # the opening's constants, once: it is read with every encoder reading (500 Hz)
        c, o = np.asarray(self.closed, float), np.asarray(self.open, float)
        object.__setattr__(self, "_closed", c)
        object.__setattr__(self, "_direction", np.sign(o - c))
        object.__setattr__(self, "_travel", np.sum(np.abs(o - c)))

    def fraction(self, opening: float) -> float:
        """``s`` (-) of a commanded opening (m)."""
        return float(np.clip(opening / self.max_opening, 0.0, 1.0))

    def targets(self, opening: float) -> np.ndarray:
        """``q(s)`` (n,) for a commanded opening (m)."""
        c, o = np.asarray(self.closed, float), np.asarray(self.open, float)
        return c + self.fraction(opening) * (o - c)

    def opening(self, q) -> float:
        """The opening (m) of joint values ``q`` (n,)."""
        return float(self.max_opening * np.dot(self._direction, np.asarray(q, float) - self._closed) / self._travel)

    def ranges(self) -> list[tuple[float, float]]:
        """Each joint's ``(low, high)`` between its two ends (a servo's control range)."""
        return [(min(c, o), max(c, o)) for c, o in zip(self.closed, self.open, strict=True)]


def range_rule(lower: float, upper: float) -> tuple[float, float]:
    """``(closed, open)`` of a joint with range ``[lower, upper]``: closed is the end nearer zero."""
    return (lower, upper) if abs(lower) <= abs(upper) else (upper, lower)


def read_law(model, joint_ids: list[int], ee_site: int, closed=None, open_=None) -> GripperLaw:
    """The gripper law of the compiled ``model``'s joints ``joint_ids`` (the mapping's ``open`` and
    ``closed`` if given, else the range rule), its travel at the end-effector site at ``qpos0``, its
    couplings checked.  Raises a one-line ModelError naming the field and the value found."""
    mj = _mujoco()
    names = [model.joint(j).name for j in joint_ids]
    kinds = []
    for j, n in zip(joint_ids, names, strict=True):
        t = int(model.jnt_type[j])
        require(t in (mj.mjtJoint.mjJNT_HINGE, mj.mjtJoint.mjJNT_SLIDE), ModelError,
                f"gripper.joints: joint {n!r} is a {mj.mjtJoint(t).name[6:].lower()} joint; allowed: hinge or slide")
        kinds.append("hinge" if t == mj.mjtJoint.mjJNT_HINGE else "slide")
    if closed is None or open_ is None:
        require(closed is None and open_ is None, ModelError, "gripper: give both open and closed, or neither")
        ends = []
        for j, n in zip(joint_ids, names, strict=True):
            require(bool(model.jnt_limited[j]), ModelError,
                    f"gripper.joints: joint {n!r} has no range; give gripper.open and gripper.closed")
            ends.append(range_rule(*(float(v) for v in model.jnt_range[j])))
        closed, open_ = tuple(e[0] for e in ends), tuple(e[1] for e in ends)
    closed, open_ = tuple(float(v) for v in closed), tuple(float(v) for v in open_)
    for field, values in (("closed", closed), ("open", open_)):
        require(len(values) == len(joint_ids), ModelError,
                f"gripper.{field} has {len(values)} values; the gripper has {len(joint_ids)} joints")
        for j, n, v in zip(joint_ids, names, values, strict=True):
            if bool(model.jnt_limited[j]):
                lo, hi = (float(x) for x in model.jnt_range[j])
                require(lo - GRIPPER_TOLERANCE <= v <= hi + GRIPPER_TOLERANCE, ModelError,
                        f"gripper.{field}: {v:g} for joint {n!r} lies outside its range [{lo:g}, {hi:g}]")
    data = mj.MjData(model)
    mj.mj_kinematics(model, data)
    p_E = data.site_xpos[ee_site]
    levers = []
    for j, kind in zip(joint_ids, kinds, strict=True):
        if kind == "slide":
            levers.append(1.0)
        else:
            a, d = data.xaxis[j], p_E - data.xanchor[j]
            levers.append(float(np.linalg.norm(d - np.dot(d, a) * a)))
            require(levers[-1] > 1e-4, ModelError, f"gripper.joints: the end effector lies on hinge "
                    f"{model.joint(j).name!r}'s axis ({levers[-1]:.2g} m from it); allowed: > 0.0001 m")
    travel = sum(r * abs(o - c) for r, c, o in zip(levers, closed, open_, strict=True))
    _check_equalities(model, joint_ids, names, closed, open_)
    return GripperLaw(closed, open_, travel, tuple(levers))


def _check_equalities(model, joint_ids, names, closed, open_) -> None:
    """Every joint equality between two gripper joints holds at both ends."""
    mj = _mujoco()
    index = {j: i for i, j in enumerate(joint_ids)}
    for e in range(model.neq):
        if int(model.eq_type[e]) != mj.mjtEq.mjEQ_JOINT:
            continue
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if j1 not in index or j2 not in index:
            continue
        p = model.eq_data[e, :5]
        for field, q in (("closed", closed), ("open", open_)):
            q1, q2 = q[index[j1]], q[index[j2]]
            q2r, q1r = q2 - float(model.qpos0[model.jnt_qposadr[j2]]), q1 - float(model.qpos0[model.jnt_qposadr[j1]])
            want = float(sum(p[k] * q2r ** k for k in range(5)))
            require(abs(q1r - want) <= GRIPPER_TOLERANCE, ModelError,
                    f"gripper.{field}: {names[index[j1]]!r} = {q1:g} but the model's equality couples it to "
                    f"{want:g} from {names[index[j2]]!r} = {q2:g}; allowed: values that keep the equality")


def driving_actuators(model, joint_ids: list[int]) -> list[int]:
    """The model's actuators that move only gripper joints: on one of them, or on a fixed tendon made
    of them alone (what the world replaces by its own servos)."""
    mj = _mujoco()
    joints = set(joint_ids)
    out = []
    for a in range(model.nu):
        trn, target = int(model.actuator_trntype[a]), int(model.actuator_trnid[a, 0])
        if trn == mj.mjtTrn.mjTRN_JOINT and target in joints:
            out.append(a)
        elif trn == mj.mjtTrn.mjTRN_TENDON and _tendon_joints(model, target) <= joints:
            out.append(a)
    return out


def _tendon_joints(model, t: int) -> set[int]:
    mj = _mujoco()
    adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
    out = set()
    for w in range(adr, adr + num):
        if int(model.wrap_type[w]) != mj.mjtWrap.mjWRAP_JOINT:
            return {-1}  # a spatial tendon: not only gripper joints
        out.add(int(model.wrap_objid[w]))
    return out


def servo_gains(model, actuators: list[int], joint_ids: list[int]) -> dict[str, float]:
    """``kp`` (N/m or N m/rad) and ``force_limit`` (N or N m) of the first of ``actuators`` that is a
    position servo on a gripper joint itself (``gain * ctrl - kp_a L - kv L'`` with ``L = gear q``:
    joint stiffness ``gear^2 kp_a``); empty when none is."""
    mj = _mujoco()
    for a in actuators:
        if int(model.actuator_trntype[a]) != mj.mjtTrn.mjTRN_JOINT or int(model.actuator_trnid[a, 0]) not in joint_ids:
            continue
        if int(model.actuator_biastype[a]) != mj.mjtBias.mjBIAS_AFFINE:
            continue
        kp, gear = -float(model.actuator_biasprm[a, 1]), abs(float(model.actuator_gear[a, 0]))
        if kp <= 0 or abs(float(model.actuator_gainprm[a, 0]) - kp) > 1e-9 * kp:
            continue  # not a position servo (its control is not its set point)
        out = {"kp": gear * gear * kp}
        if bool(model.actuator_forcelimited[a]):
            out["force_limit"] = gear * float(np.max(np.abs(model.actuator_forcerange[a])))
        return out
    return {}


def keyframe_values(model, joint_ids: list[int], keyframe: str) -> tuple[float, ...]:
    """The joints' values (m or rad) in the model's keyframe ``keyframe``, each inside its range."""
    mj = _mujoco()
    k = mj.mj_name2id(model, mj.mjtObj.mjOBJ_KEY, keyframe)
    keys = [model.key(i).name for i in range(model.nkey)]
    require(k >= 0, ModelError, f"gripper.keyframe: the model has no keyframe {keyframe!r}; allowed: "
            f"{', '.join(keys) if keys else 'none (the model has no keyframes)'}")
    out = []
    for j in joint_ids:
        v = float(model.key_qpos[k, model.jnt_qposadr[j]])
        if bool(model.jnt_limited[j]):
            lo, hi = (float(x) for x in model.jnt_range[j])
            require(lo - GRIPPER_TOLERANCE <= v <= hi + GRIPPER_TOLERANCE, ModelError,
                    f"gripper.keyframe: {keyframe!r} puts joint {model.joint(j).name!r} at {v:g}, outside its range "
                    f"[{lo:g}, {hi:g}]")
        out.append(v)
    return tuple(out)
