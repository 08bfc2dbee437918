"""One leg as a general three-hinge chain: what the controller knows of a leg.

A :class:`LegChain` is read from the compiled model (``robot.leg_reading``) or built from the
builder's Aliengo-class :class:`~quadtrack.robot.description.LegDescription`
(:meth:`LegChain.from_leg_description`).  It holds, in the body frame B at the reference
configuration (every leg joint at 0): the hip abduction, thigh and knee joints' anchors and unit
axes, the foot sphere's centre and radius, each link's mass, CoM and full inertia about the CoM,
and the joints' actuation.  Any offsets (x, y, z), any axis directions, knees bending either way and
legs that are not mirror images are all the same to it; its formulas are
``robot.leg_chain_kernels``'.

The standing pose is solved here (:meth:`LegChain.standing_pose`): the foot sphere on flat ground
``height`` m below the body origin, right below the thigh joint in x and where the straight leg
puts it in y, by damped Newton steps from a knee angle of the leg's bending sign ``bend``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.robot import leg_chain_kernels as K
from quadtrack.robot.leg_joints import LEG_NAMES, LEG_SIDES, JointActuation

Vec3 = tuple[float, float, float]

#: The standing pose's foot is placed to this (m); the solver's step limit (rad) and iterations.
IK_TOLERANCE, _IK_STEP, _IK_ITERATIONS = 1e-9, 0.3, 200
#: The first guess's knee angle magnitude (rad): a bent leg, away from the straight singularity.
_KNEE_GUESS = 1.6


@dataclass(frozen=True)
class LegChain:
    """A three-hinge leg (module docstring), every vector in B at the reference configuration.

    Attributes:
        name: the leg (``LEG_NAMES``), for messages.
        anchors: hip, thigh and knee joint anchors (m), three 3-tuples.
        axes: their unit axes, three 3-tuples.
        foot: foot sphere centre (m).  foot_radius: (m).
        masses: link masses (kg), (hip link, thigh, calf).
        coms: link CoMs (m), three 3-tuples.
        inertias: link inertias about their CoMs (kg m^2), three (xx, yy, zz, xy, xz, yz).
        joints: the three joints' actuation (``JointActuation``).
        bend: sign of the knee angle in the standing pose (+1 or -1): which way the knee bends.
    """

    name: str
    anchors: tuple[Vec3, Vec3, Vec3]
    axes: tuple[Vec3, Vec3, Vec3]
    foot: Vec3
    foot_radius: float
    masses: tuple[float, float, float]
    coms: tuple[Vec3, Vec3, Vec3]
    inertias: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    joints: tuple[JointActuation, JointActuation, JointActuation]
    bend: float

    def __post_init__(self) -> None:
        for j, a in enumerate(self.axes):
            require(abs(math.sqrt(sum(v * v for v in a)) - 1.0) < 1e-9, ModelError,
                    f"leg {self.name}: joint {j} axis {a} is not a unit vector")
        require(self.foot_radius > 0, ModelError, f"leg {self.name}: foot radius {self.foot_radius} m must be > 0")
        require(self.bend in (1.0, -1.0), ModelError, f"leg {self.name}: bend must be +1 or -1, got {self.bend}")

    @classmethod
    def from_leg_description(cls, leg, index: int) -> LegChain:
        """Leg ``index`` of the builder's Aliengo-class ``leg`` (``LegDescription``; the geometry
        ``robot.mjcf`` builds): front-right values mirrored in y for the left legs and in x for the
        rear hips' CoMs, link frames parallel to B at the reference configuration."""
        links = [(link.mass, link.com, (*link.inertia, 0.0, 0.0, 0.0)) for link in (leg.hip, leg.thigh, leg.calf)]
        fields = mirrored_leg_fields(index, (leg.hip_x, -leg.hip_y, 0.0),
                                     ((0.0, -leg.thigh_offset, 0.0), (0.0, 0.0, -leg.thigh_length),
                                      (0.0, 0.0, -leg.calf_length)), leg.foot_radius, links,
                                     (leg.hip_joint, leg.thigh_joint, leg.calf_joint), (True, False, False))
        return cls(**fields, bend=-1.0)

    @property
    def mass(self) -> float:
        """The leg's mass (kg)."""
        return float(sum(self.masses))

    @property
    def torque_limits(self) -> np.ndarray:
        """Peak torques (N m), (3,)."""
        return np.array([j.torque_limit for j in self.joints])

    @property
    def shoulder(self) -> np.ndarray:
        """Where the standing pose puts the foot in x and y (m), (3,) with the thigh joint's z: the
        leg's nominal foothold above the ground (Raibert's hip point)."""
        return np.array([self.anchors[1][0], self.foot[1], self.anchors[1][2]])

    def params(self) -> np.ndarray:
        """The parameter row of ``leg_chain_kernels`` (layout ``N_PARAMS``)."""
        prm = np.zeros(K.N_PARAMS)
        prm[K.ANCHOR:K.ANCHOR + 9] = np.ravel(self.anchors)
        prm[K.AXIS:K.AXIS + 9] = np.ravel(self.axes)
        prm[K.FOOT:K.FOOT + 3] = self.foot
        prm[K.MASS:K.MASS + 3] = self.masses
        prm[K.COM:K.COM + 9] = np.ravel(self.coms)
        prm[K.INERTIA:K.INERTIA + 18] = np.ravel(self.inertias)
        prm[K.ARMATURE:K.ARMATURE + 3] = [j.armature for j in self.joints]
        prm[K.LIMITS:K.LIMITS + 3] = self.torque_limits
        prm[K.AXIS_CODE:K.AXIS_CODE + 3] = [K.axis_code(a) for a in self.axes]
        prm[K.DAMPING:K.DAMPING + 3] = [j.damping for j in self.joints]
        prm[K.CONSTANT:K.CONSTANT + 21] = K.constant_terms(prm)
        return prm

    def forward(self, q) -> np.ndarray:
        """Foot centre in B (m), (3,) at joint angles ``q`` (rad), (3,)."""
        p, _ = K.foot_kinematics(self.params(), float(q[0]), float(q[1]), float(q[2]))
        return np.array(p)

    def first_guess(self) -> np.ndarray:
        """Joint angles (3,) the IK starts from: knee bent by ``_KNEE_GUESS`` the ``bend`` way,
        the thigh back by half of it (so that thigh and calf make an isosceles triangle)."""
        a1, a2 = np.asarray(self.axes[1]), np.asarray(self.axes[2])
        knee = self.bend * _KNEE_GUESS
        return np.array([0.0, -0.5 * knee * float(np.sign(a1 @ a2) or 1.0), knee])

    def inverse(self, p, q_guess=None, iterations: int = _IK_ITERATIONS) -> np.ndarray:
        """Joint angles (3,) placing the foot centre at ``p`` (B, m), by damped Newton steps from
        ``q_guess`` (default :meth:`first_guess`); the closest point when ``p`` is out of reach."""
        prm = self.params()
        p = np.asarray(p, float)
        q = self.first_guess() if q_guess is None else np.array(q_guess, float)
        for _ in range(iterations):
            f, J = K.foot_kinematics(prm, float(q[0]), float(q[1]), float(q[2]))
            e = p - np.array(f)
            if np.linalg.norm(e) < 0.1 * IK_TOLERANCE:
                break
            J = np.array(J).reshape(3, 3)
            step = np.linalg.solve(J.T @ J + 1e-8 * np.eye(3), J.T @ e)
            q = q + step * min(1.0, _IK_STEP / max(float(np.abs(step).max()), 1e-300))
        return q

    def standing_pose(self, height: float) -> tuple[float, float, float]:
        """Joint angles (hip, thigh, knee) (rad) with the foot sphere on flat ground ``height`` m
        below the body origin, below the thigh joint in x, at the straight leg's y.

        Raises ModelError when the leg cannot reach it or only outside its joint ranges.
        """
        target = np.array([self.anchors[1][0], self.foot[1], -(height - self.foot_radius)])
        q = self.inverse(target)
        miss = float(np.linalg.norm(self.forward(q) - target))
        require(miss < 1e-6, ModelError,
                f"leg {self.name}: standing height {height} m is out of the leg's reach (the foot stays {miss:.4f} m "
                f"from {np.round(target, 4).tolist()} in the body frame); allowed: a height the bent leg reaches")
        for j, act in enumerate(self.joints):  # a turn more or less where that is what the range allows
            for turn in (0.0, -2 * math.pi, 2 * math.pi):
                if act.lower - 1e-9 <= q[j] + turn <= act.upper + 1e-9:
                    q[j] += turn
                    break
            require(act.lower - 1e-9 <= q[j] <= act.upper + 1e-9, ModelError,
                    f"leg {self.name}: the standing pose at {height} m puts joint {j} at {q[j]:.4f} rad, outside its "
                    f"range [{act.lower:.4f}, {act.upper:.4f}]; allowed: a height (or knee direction) within range")
        return (float(q[0]), float(q[1]), float(q[2]))


def mirror_vector(v, sx: float, sy: float, flip_x: bool) -> np.ndarray:
    """A front-right leg's vector (m) for the leg of side signs ``(sx, sy)`` (``LEG_SIDES``): y
    mirrored for the left legs, x for the rear ones where ``flip_x`` (the published quadrupeds give
    the front-right leg; which links also mirror front to rear is each robot's own)."""
    v = np.asarray(v, float)
    return np.array([sx * v[0] if flip_x else v[0], -sy * v[1], v[2]])


def mirror_inertia(inertia, sx: float, sy: float, flip_x: bool) -> tuple[float, ...]:
    """``(xx, yy, zz, xy, xz, yz)`` (kg m^2) under :func:`mirror_vector`'s reflections: reflecting
    one axis flips the sign of the products that contain it once."""
    fx, fy = (sx if flip_x else 1.0), -sy
    xx, yy, zz, xy, xz, yz = inertia
    return (xx, yy, zz, fx * fy * xy, fx * xz, fy * yz)


def mirrored_leg_fields(k: int, hip, offsets, foot_radius: float, links, joints, flips) -> dict:
    """:class:`LegChain`'s fields (all but ``bend``) of leg ``k`` (``LEG_NAMES``) from a published
    front-right leg: the hip anchor (3,) (m, body frame), ``offsets`` = (thigh anchor from the hip,
    knee from the thigh, foot from the knee) (m), ``links`` = three ``(mass kg, CoM from the link's
    anchor (3,) m, inertia about the CoM (xx, yy, zz, xy, xz, yz) kg m^2)``, the leg's ``joints``
    (three ``JointActuation``), and ``flips``: per link (hip, thigh, calf) whether it also mirrors in
    x front to rear (:func:`mirror_vector`); the hip's anchor and each offset mirror as the link that
    holds them."""
    sx, sy = LEG_SIDES[k]
    o0 = mirror_vector(hip, sx, sy, flips[0])
    o1 = o0 + mirror_vector(offsets[0], sx, sy, flips[1])
    o2 = o1 + mirror_vector(offsets[1], sx, sy, flips[2])
    foot = o2 + mirror_vector(offsets[2], sx, sy, flips[2])
    anchors = (o0, o1, o2)
    return dict(name=LEG_NAMES[k], anchors=tuple(_t(o) for o in anchors),
                axes=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)), foot=_t(foot),
                foot_radius=float(foot_radius), masses=tuple(m for m, _, _ in links),
                coms=tuple(_t(anchors[i] + mirror_vector(com, sx, sy, flips[i]))
                           for i, (_, com, _) in enumerate(links)),
                inertias=tuple(mirror_inertia(inertia, sx, sy, flips[i]) for i, (_, _, inertia) in enumerate(links)),
                joints=tuple(joints))


def _t(v) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))
