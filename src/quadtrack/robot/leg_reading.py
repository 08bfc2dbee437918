"""The four legs of a compiled MuJoCo model as :class:`~quadtrack.robot.leg_chain.LegChain`.

Each leg is read on its own, at the reference configuration (``qpos0``, base at the origin), in the
base body frame B: the three hinges' anchors and axes (``xanchor``, ``xaxis``), the foot sphere's
centre and radius, each link's mass, CoM and full inertia (the bodies its joint moves rigidly) and
the joints' actuation.  What is checked is only what the chain needs: three hinges in a serial chain
(each joint's body hanging from the previous one's through fixed bodies), a sphere foot on the
last link, and a standing pose reachable within the joint ranges.

A foot is named by a geom (a sphere), a site (the sphere collision geom of its body nearest to it)
or a body (its sphere collision geom; Menagerie's A1 feet are unnamed geoms in the calf bodies).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.robot.leg_chain import LegChain
from quadtrack.robot.leg_chain_kernels import chain_points

#: The knee directions a mapping may name, and what each means: the knee point ahead of (forward)
#: or behind (backward) the middle of the thigh-joint-to-foot line in the standing pose.
KNEE_DIRECTIONS = ("forward", "backward")


def _mujoco():
    import mujoco

    return mujoco


def _sphere_geoms(model, body: int) -> list[int]:
    mj = _mujoco()
    return [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == body
            and int(model.geom_type[g]) == mj.mjtGeom.mjGEOM_SPHERE
            and (int(model.geom_contype[g]) or int(model.geom_conaffinity[g]))]


def foot_geom(model, data, name: str, role: str) -> int:
    """The foot sphere geom id named by ``name``: a geom, a site or a body (module docstring)."""
    mj = _mujoco()
    g = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, name)
    if g >= 0:
        kind = mj.mjtGeom(int(model.geom_type[g])).name.removeprefix("mjGEOM_").lower()
        require(int(model.geom_type[g]) == mj.mjtGeom.mjGEOM_SPHERE, ModelError, f"{role}: geom {name!r} is a {kind}; "
                "allowed: a sphere (or name the body or a site whose body has a sphere collision geom)")
        return int(g)
    s = mj.mj_name2id(model, mj.mjtObj.mjOBJ_SITE, name)
    b = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, name)
    require(s >= 0 or b >= 0, ModelError, f"{role}: the model has no geom, site or body {name!r}")
    body = int(model.site_bodyid[s]) if s >= 0 else int(b)
    spheres = _sphere_geoms(model, body)
    require(bool(spheres), ModelError, f"{role}: body {model.body(body).name!r} has no sphere collision geom "
            f"(found {len(spheres)}); allowed: a body with one, or a sphere geom's name")
    if s >= 0:
        return min(spheres, key=lambda g: float(np.linalg.norm(data.geom_xpos[g] - data.site_xpos[s])))
    require(len(spheres) == 1, ModelError, f"{role}: body {name!r} has {len(spheres)} sphere collision geoms; "
            "allowed: one (or name the geom or a site)")
    return spheres[0]


def read_legs(ref, joints: list[list[int]], feet: list[str], groups: dict[str, list[int]],
              actuation: Callable[[int, int, int], object], knees=None) -> tuple[LegChain, ...]:
    """The four legs (``LEG_NAMES`` order) of the model behind ``ref``.

    Args:
        ref: the reference pose reader of ``model_reading`` (``point``, ``vector``, ``inertia``).
        joints: per leg, the hip, thigh and knee joint ids.  feet: per leg, the foot's name.
        groups: rigid body groups, ``"{leg}:{i}"`` the bodies joint ``i`` of ``leg`` moves.
        actuation: ``(leg, link, joint id) -> JointActuation``.
        knees: per leg ``"forward"``, ``"backward"``, a bend sign (+-1.0, ``LegChain.bend``) or None
            (from the knee joint's range).
    """
    from quadtrack.robot.description import LEG_NAMES, LEG_SIDES

    model, data = ref.model, ref.data
    knees = knees or (None,) * 4
    out = []
    for k, leg in enumerate(LEG_NAMES):
        j = joints[k]
        for i in (1, 2):
            _hangs_from(model, j[i], j[i - 1], f"leg {leg}")
        foot = foot_geom(model, data, feet[k], f"legs.{leg}.foot")
        require(int(model.geom_bodyid[foot]) in groups[f"{leg}:2"], ModelError,
                f"legs.{leg}.foot: {feet[k]!r} is not on the knee joint's link (it is on body "
                f"{model.body(int(model.geom_bodyid[foot])).name!r})")
        anchors = tuple(_t(ref.point(data.xanchor[i])) for i in j)
        sx, sy = LEG_SIDES[k]
        require(anchors[0][0] * sx > 0 and anchors[0][1] * sy > 0, ModelError,
                f"legs.{leg}: the hip joint at {np.round(anchors[0], 4).tolist()} m in the body frame is not on the "
                f"{'front' if sx > 0 else 'rear'} {'left' if sy > 0 else 'right'} (x {'>' if sx > 0 else '<'} 0, "
                f"y {'>' if sy > 0 else '<'} 0); allowed: legs in the order FR, FL, RR, RL")
        axes = tuple(_t(_unit(ref.vector(data.xaxis[i]))) for i in j)
        masses, coms, inertias = [], [], []
        for i in range(3):
            mass, com, inertia = ref.inertia(groups[f"{leg}:{i}"])
            masses.append(float(mass))
            coms.append(_t(com))
            inertias.append((float(inertia[0, 0]), float(inertia[1, 1]), float(inertia[2, 2]), float(inertia[0, 1]),
                             float(inertia[0, 2]), float(inertia[1, 2])))
        acts = tuple(actuation(k, i, j[i]) for i in range(3))
        fields = dict(name=leg, anchors=anchors, axes=axes, foot=_t(ref.point(data.geom_xpos[foot])),
                      foot_radius=float(model.geom_size[foot, 0]), masses=tuple(masses), coms=tuple(coms),
                      inertias=tuple(inertias), joints=acts)
        out.append(LegChain(**fields, bend=knee_bend(fields, knees[k], leg)))
    return tuple(out)


def knee_bend(fields: dict, knee: str | float | None, leg: str) -> float:
    """The knee angle's sign in the standing pose: the given ``knee`` direction's, else the sign
    of the knee joint's range (which must then exclude 0).  ``fields``: ``LegChain``'s but ``bend``."""
    lo, hi = fields["joints"][2].lower, fields["joints"][2].upper
    if isinstance(knee, float):
        return knee  # a bend sign given as such (a description's own legs read back from its model)
    if knee is None:
        require(lo >= 0.0 or hi <= 0.0, ModelError,
                f"legs.{leg}.knee: the knee joint's range [{lo:.4g}, {hi:.4g}] rad bends both ways; allowed: give "
                f"knee: {' or '.join(KNEE_DIRECTIONS)}")
        return 1.0 if lo >= 0.0 else -1.0
    require(knee in KNEE_DIRECTIONS, ModelError,
            f"legs.{leg}.knee: {knee!r}; allowed: {', '.join(KNEE_DIRECTIONS)}")
    for bend in (1.0, -1.0):
        chain = LegChain(**fields, bend=bend)
        q = chain.first_guess()
        _, o1, o2, p = chain_points(chain.params(), float(q[0]), float(q[1]), float(q[2]))
        ahead = o2[0] - 0.5 * (o1[0] + p[0])
        if (ahead > 0) == (knee == "forward"):
            return bend
    raise ModelError(f"legs.{leg}.knee: neither bending direction puts the knee {knee}")


def knee_direction(chain: LegChain, height: float) -> str:
    """``"forward"`` or ``"backward"`` (:data:`KNEE_DIRECTIONS`): where ``chain``'s knee stands in its
    standing pose at ``height`` (m), relative to the middle of the thigh-joint-to-foot line."""
    q = chain.standing_pose(height)
    _, o1, o2, p = chain_points(chain.params(), *q)
    return "forward" if o2[0] - 0.5 * (o1[0] + p[0]) > 0 else "backward"


def _hangs_from(model, joint: int, parent_joint: int, role: str) -> None:
    """Joint ``joint``'s body must hang from ``parent_joint``'s through bodies without joints."""
    target = int(model.jnt_bodyid[parent_joint])
    a = int(model.body_parentid[int(model.jnt_bodyid[joint])])
    while a != target:
        require(a != 0 and int(model.body_jntnum[a]) == 0, ModelError,
                f"{role}: joint {model.joint(joint).name!r} does not hang from {model.joint(parent_joint).name!r} "
                "through fixed bodies only; allowed: hip, thigh and knee joints in one serial chain")
        a = int(model.body_parentid[a])


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _t(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
