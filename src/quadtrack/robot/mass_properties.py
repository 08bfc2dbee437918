"""Mass properties derived from the :class:`RobotDescription` (nothing here is typed twice).

* :func:`arm_link_inertials` — CoM and inertia of each arm link in its DH frame, what the model
  builder writes into the MuJoCo model.
* :func:`composite_inertia` — the whole robot as one rigid body (mass, CoM, inertia about the CoM)
  at a given arm pose with the legs at the standing pose ignored as point-free (the paper's SRB
  model: "the inertia of the system is the quadruped base's inertia adding the manipulator
  nominal inertia", section Locomotion).  For a description read from a compiled model (the
  controller's, ``robot.model_reading``) its parts are that model's bodies (``desc.mass_model``:
  trunk and arm links, moved along the arm's chain); for a builder's description, the cylinders
  and boxes above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadtrack.geometry import rot_z
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import BodyInertia, RobotDescription


@dataclass(frozen=True)
class RigidInertia:
    """Mass properties of a rigid body expressed in some frame F.

    Attributes:
        mass: (kg).
        com: centre of mass in F (m), (3,).
        inertia: inertia tensor about the CoM in F axes (kg m^2), (3, 3).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Principal moments (3,) (kg m^2) of a solid cylinder with its axis along local z."""
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return np.array([transverse, transverse, 0.5 * mass * radius**2])


def _segment_inertia(mass: float, radius: float, p0: np.ndarray, p1: np.ndarray) -> RigidInertia:
    """A uniform cylinder from p0 to p1 (m, (3,)) as a :class:`RigidInertia` in their frame; a
    zero-length segment (a wrist whose axes cross) is a solid ball of that radius, ``I = 2/5 m r^2``."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    if length <= 1e-9:
        return RigidInertia(mass, 0.5 * (p0 + p1), np.eye(3) * 0.4 * mass * radius**2)
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    inertia = R @ np.diag(cylinder_inertia(mass, radius, length)) @ R.T
    return RigidInertia(mass, 0.5 * (p0 + p1), inertia)


def arm_link_inertials(desc: RobotDescription) -> list[RigidInertia]:
    """Mass properties of arm links 1..dof, each in its own DH frame i.

    Link i is a cylinder from the origin of DH frame i-1 to the origin of frame i; the last link
    also carries nothing of the gripper (see :func:`gripper_inertial`).
    """
    out = []
    for link, mass, radius in zip(desc.arm.links, desc.arm_inertial.link_masses, desc.arm_inertial.link_radii,
                                  strict=True):
        # The segment is fixed in frame i whatever q: the joint turns frame i-1 about z_{i-1}, and
        # frame i-1's origin is at -R^T p in frame i for the fixed part Tz(d) Tx(a) Rx(alpha) = (R, p).
        R, p = link.fixed_part()
        p_prev_in_i = -R.T @ p
        out.append(_segment_inertia(mass, radius, p_prev_in_i, np.zeros(3)))
    return out


def gripper_inertial(desc: RobotDescription) -> RigidInertia:
    """Palm and closed fingers lumped as one box-like body in the end-effector frame E (DH frame dof)."""
    g = desc.gripper
    sx, sy, sz = g.palm_size
    com = np.array([0.0, 0.0, -g.palm_depth - 0.5 * sz])
    # The palm box dominates; the light fingers sit near its axis.
    m = g.mass
    inertia = np.diag([m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12])
    return RigidInertia(m, com, inertia)


def _combine(parts: list[RigidInertia]) -> RigidInertia:
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * p.com for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        r = p.com - com
        inertia += p.inertia + p.mass * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return RigidInertia(mass, com, inertia)


def _rz4(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rot_z(angle)
    return T


def arm_inertia_in_body(desc: RobotDescription, q: np.ndarray | None = None) -> RigidInertia:
    """The arm (base ring, links, gripper) as one rigid body in the body frame B at joint angles q.

    Args:
        q: arm joint angles (rad), (dof,); default the ready pose.
    """
    kin = ArmKinematics(desc.arm)
    q = np.asarray(desc.arm.ready_pose if q is None else q, dtype=float)
    if desc.mass_model is not None:
        return _arm_from_mass_model(desc, kin, q)
    # DH frame i is joint i+1's chain frame turned back by its offset (chain_from_dh); DH frame n is E
    chain_frames = kin.frames(q)
    frames = [chain_frames[i] @ _rz4(-link.theta_offset) for i, link in enumerate(desc.arm.links)]
    frames.append(chain_frames[-1])
    R_B_S = desc.arm.mount_rotation()
    t_B_S = np.asarray(desc.arm.mount_position, dtype=float)
    ai = desc.arm_inertial
    base = RigidInertia(ai.base_mass, np.array([0.0, 0.0, -0.5 * ai.base_height]),
                        np.diag(cylinder_inertia(ai.base_mass, ai.base_radius, ai.base_height)))
    parts = [(frames[0], base)]
    parts += [(frames[i + 1], li) for i, li in enumerate(arm_link_inertials(desc))]
    parts.append((frames[-1], gripper_inertial(desc)))
    in_body = []
    for T_S_i, part in parts:
        R = R_B_S @ T_S_i[:3, :3]
        p = t_B_S + R_B_S @ T_S_i[:3, 3]
        in_body.append(RigidInertia(part.mass, p + R @ part.com, R @ part.inertia @ R.T))
    return _combine(in_body)


def body_inertia(part: BodyInertia) -> RigidInertia:
    """A :class:`BodyInertia` (tuples) as a :class:`RigidInertia` (arrays)."""
    xx, yy, zz, xy, xz, yz = part.inertia
    return RigidInertia(part.mass, np.asarray(part.com, dtype=float),
                        np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))


def _arm_from_mass_model(desc: RobotDescription, kin: ArmKinematics, q: np.ndarray) -> RigidInertia:
    """The arm's links of ``desc.mass_model`` at q as one rigid body in B."""
    parts = []
    for T_S_i, link in zip(kin.link_frames(q), desc.mass_model.arm_links, strict=True):
        part = body_inertia(link)
        R = kin.R_B_S @ T_S_i[:3, :3]
        p = kin.t_B_S + kin.R_B_S @ T_S_i[:3, 3]
        parts.append(RigidInertia(part.mass, p + R @ part.com, R @ part.inertia @ R.T))
    return _combine(parts)


def arm_inertia_about_base_com(desc: RobotDescription, q_arm: np.ndarray | None = None) -> np.ndarray:
    """The arm's nominal inertia (3, 3) (kg m^2) about the trunk CoM, in body axes, at q_arm
    (default the ready pose): its own inertia plus the parallel-axis term of its mass.

    Trunk inertia plus this is the inertia of trunk and arm about the trunk CoM (the paper's
    "quadruped base's inertia adding the manipulator nominal inertia").
    """
    arm = arm_inertia_in_body(desc, q_arm)
    r = arm.com - np.asarray(desc.base.com, dtype=float)
    return arm.inertia + arm.mass * (np.dot(r, r) * np.eye(3) - np.outer(r, r))


def composite_inertia(desc: RobotDescription, q_arm: np.ndarray | None = None) -> RigidInertia:
    """Trunk plus arm (at q_arm, default the ready pose) as one rigid body in the body frame B.

    This is the single-rigid-body model of the MPC: ``mass`` is :attr:`RobotDescription.total_mass`
    (legs included as mass, since their weight is carried by the GRFs), ``com`` the CoM of trunk and
    arm in B (m), ``inertia`` the trunk inertia plus the arm's nominal inertia about that CoM
    (kg m^2), (3, 3).  The legs' inertia is neglected, as in the paper (about 20 % of the mass).
    """
    b = desc.base
    if desc.mass_model is not None:
        trunk = body_inertia(desc.mass_model.trunk)
    else:
        trunk = RigidInertia(b.mass, np.asarray(b.com, dtype=float), np.diag(b.inertia))
    body = _combine([trunk, arm_inertia_in_body(desc, q_arm)])
    return RigidInertia(desc.total_mass, body.com, body.inertia)
