"""The robot alone as a ``mujoco.MjSpec``, built from the :class:`RobotDescription`.

Nothing here is a third-party model file: every body, joint and inertia is written from the
description, so a change of parameters there is a change of the simulated robot.  The world
(``sim.scene``) adds the ground, lights and target to this spec; the controller's own dynamics
model (``arm.dynamics_model``) compiles it as it is.

Names in the model are those of :meth:`RobotNames.builtin` (``robot.model``):

* body ``base`` with free joint ``base_free``, site ``imu``, cameras ``onboard`` and ``third_person``;
* legs in :data:`LEG_NAMES` order, bodies ``{leg}_hip|_thigh|_calf``, joints ``{leg}_hip_joint``,
  ``{leg}_thigh_joint``, ``{leg}_calf_joint``, foot geoms ``{leg}_foot`` and sites ``{leg}_foot_site``;
* arm bodies ``arm_base``, ``arm_link1..6``, joints ``arm_joint1..6``, body ``gripper`` (DH frame E)
  with site ``end_effector`` and finger slide joints ``gripper_left``/``gripper_right``;
* actuators: 12 leg motors, 6 arm motors (torque, N m), 2 finger position servos (m);
* sensors: ``imu_gyro``, ``imu_acc``, ``imu_quat`` and ``{joint}_pos``/``{joint}_vel`` per joint.

Arm bodies follow the DH chain so that the simulator's joint angle *is* the controller's q: body
``arm_link{i}`` has its origin at DH frame i-1 rotated by ``Rz(theta_offset_i)``, its hinge about
local z with direction ``sign_i``, and the fixed part ``Tz(d) Tx(a) Rx(alpha)`` leads to the next body.
"""

from __future__ import annotations

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.geometry import camera_rotation_in_body, matrix_to_quat, rot_z
from quadtrack.robot.camera_frames import PIXEL_PITCH, mujoco_from_opencv, mujoco_principal_offset
from quadtrack.robot.description import LEG_NAMES, LEG_SIDES, JointActuation, LinkInertial, RobotDescription
from quadtrack.robot.leg_chain import mirror_vector
from quadtrack.robot.mass_properties import arm_link_inertials, cylinder_inertia, gripper_inertial
from quadtrack.robot.robot_names import RobotNames

#: Collision bits (contype, conaffinity): robot geoms touch the ground and the graspable object but
#: not each other; the fingers also touch the object's own bit.
ROBOT_CONTACT = (1, 0)
FINGER_CONTACT = (3, 2)


def _mujoco():
    from quadtrack.mujoco_runtime import import_mujoco

    return import_mujoco()


def _inertial(body, mass: float, com, inertia) -> None:
    """An explicit inertial: principal moments (3,) or a full tensor (3, 3) about the CoM (kg m^2)."""
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = np.asarray(com, dtype=float)
    inertia = np.asarray(inertia, dtype=float)
    if inertia.ndim == 1:
        body.inertia = inertia
    else:
        I = inertia
        body.fullinertia = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


def _hinge(mj, body, name: str, axis, lower: float | None, upper: float | None, damping: float,
           frictionloss: float, armature: float, kind=None):
    joint = body.add_joint(name=name, type=mj.mjtJoint.mjJNT_HINGE if kind is None else kind,
                           axis=np.asarray(axis, dtype=float), damping=damping, frictionloss=frictionloss,
                           armature=armature)
    if lower is None:
        joint.limited = mj.mjtLimited.mjLIMITED_FALSE
    else:
        joint.limited = mj.mjtLimited.mjLIMITED_TRUE
        joint.range = (lower, upper)
    return joint


def _leg_joint(mj, body, name: str, axis, act: JointActuation):
    return _hinge(mj, body, name, axis, act.lower, act.upper, act.damping, act.frictionloss, act.armature)


def _geom(mj, body, name: str, kind: str, size, rgba, contact=ROBOT_CONTACT, **attrs):
    geom = body.add_geom(name=name, type=getattr(mj.mjtGeom, f"mjGEOM_{kind.upper()}"), rgba=rgba, **attrs)
    s = np.zeros(3)
    s[:len(size)] = size
    geom.size = s
    geom.contype, geom.conaffinity = contact
    return geom


def _mirror(link: LinkInertial, sx: float, sy: float, flip_x: bool) -> np.ndarray:
    # Published CoMs are for the front-right leg (sy = -1); other legs mirror y, and the hip's
    # inboard motor housing also mirrors x for the rear legs (the leg chains' own rule).
    return mirror_vector(link.com, sx, sy, flip_x)


def _add_leg(mj, base, desc: RobotDescription, names: RobotNames, k: int) -> None:
    leg, name = desc.leg, LEG_NAMES[k]
    hip_joint, thigh_joint, calf_joint = names.leg_joints[3 * k:3 * k + 3]
    sx, sy = LEG_SIDES[k]
    r = leg.foot_radius
    hip = base.add_body(name=f"{name}_hip", pos=leg.hip_position(k))
    _inertial(hip, leg.hip.mass, _mirror(leg.hip, sx, sy, flip_x=True), leg.hip.inertia)
    _leg_joint(mj, hip, hip_joint, (1, 0, 0), leg.hip_joint)
    _geom(mj, hip, f"{name}_hip_geom", "cylinder", (0.045, 0.04), (0.25, 0.25, 0.28, 1),
          quat=(0.7071068, 0, 0.7071068, 0))
    thigh = hip.add_body(name=f"{name}_thigh", pos=(0, sy * leg.thigh_offset, 0))
    _inertial(thigh, leg.thigh.mass, _mirror(leg.thigh, sx, sy, flip_x=False), leg.thigh.inertia)
    _leg_joint(mj, thigh, thigh_joint, (0, 1, 0), leg.thigh_joint)
    _geom(mj, thigh, f"{name}_thigh_geom", "capsule", (0.022,), (0.85, 0.65, 0.1, 1),
          fromto=(0, 0, 0, 0, 0, -leg.thigh_length))
    calf = thigh.add_body(name=f"{name}_calf", pos=(0, 0, -leg.thigh_length))
    _inertial(calf, leg.calf.mass, _mirror(leg.calf, sx, sy, flip_x=False), leg.calf.inertia)
    _leg_joint(mj, calf, calf_joint, (0, 1, 0), leg.calf_joint)
    _geom(mj, calf, f"{name}_calf_geom", "capsule", (0.015,), (0.2, 0.2, 0.22, 1),
          fromto=(0, 0, 0, 0, 0, -(leg.calf_length - r)))
    _geom(mj, calf, names.foot_geoms[k], "sphere", (r,), (0.1, 0.1, 0.1, 1), pos=(0, 0, -leg.calf_length), condim=3)
    calf.add_site(name=f"{name}_foot_site", pos=(0, 0, -leg.calf_length), size=(0.005, 0.005, 0.005))


def _add_chain_leg(mj, base, chain, names: RobotNames, k: int) -> None:
    """Leg ``k`` from its general chain (``RobotDescription.legs``): link bodies parallel to the
    base at the reference configuration, each at its joint's anchor, with the chain's axes, CoMs and
    full inertias; a capsule from each joint to the next and the foot sphere."""
    name = LEG_NAMES[k]
    o = [np.asarray(a, float) for a in chain.anchors]
    foot = np.asarray(chain.foot, float)
    parent, origin = base, np.zeros(3)
    ends = (o[1], o[2], foot)
    colours = ((0.25, 0.25, 0.28, 1), (0.85, 0.65, 0.1, 1), (0.2, 0.2, 0.22, 1))
    for i, link in enumerate(("hip", "thigh", "calf")):
        body = parent.add_body(name=f"{name}_{link}", pos=o[i] - origin)
        inertia = chain.inertias[i]
        _inertial(body, chain.masses[i], np.asarray(chain.coms[i]) - o[i],
                  np.array([[inertia[0], inertia[3], inertia[4]], [inertia[3], inertia[1], inertia[5]],
                            [inertia[4], inertia[5], inertia[2]]]))
        _leg_joint(mj, body, names.leg_joints[3 * k + i], chain.axes[i], chain.joints[i])
        end = ends[i] - o[i]
        if i == 2:  # the calf's capsule stops where the foot sphere starts
            end = end * max(0.0, 1.0 - chain.foot_radius / max(float(np.linalg.norm(end)), 1e-9))
        if float(np.linalg.norm(end)) > 1e-6:
            _geom(mj, body, f"{name}_{link}_geom", "capsule", ((0.03, 0.022, 0.015)[i],), colours[i],
                  fromto=(0, 0, 0, *end))
        parent, origin = body, o[i]
    r = chain.foot_radius
    _geom(mj, parent, names.foot_geoms[k], "sphere", (r,), (0.1, 0.1, 0.1, 1), pos=foot - o[2], condim=3)
    parent.add_site(name=f"{name}_foot_site", pos=foot - o[2], size=(0.005, 0.005, 0.005))


def _dh_fixed(link) -> np.ndarray:
    """``Tz(d) Tx(a) Rx(alpha)`` (4, 4): the part of a DH link after its joint rotation."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = link.fixed_part()
    return T


def _add_arm(mj, base, desc: RobotDescription, names: RobotNames) -> None:
    ai, links, group = desc.arm_inertial, desc.arm.links, names.arm_geom_group
    body = base.add_body(name=names.arm_base_body, pos=desc.arm.mount_position,
                         quat=matrix_to_quat(desc.arm.mount_rotation()))
    _inertial(body, ai.base_mass, (0, 0, -0.5 * ai.base_height),
              cylinder_inertia(ai.base_mass, ai.base_radius, ai.base_height))
    _geom(mj, body, "arm_base_geom", "cylinder", (ai.base_radius, 0.5 * ai.base_height), (0.15, 0.15, 0.15, 1),
          pos=(0, 0, -0.5 * ai.base_height))
    inertials = arm_link_inertials(desc)
    prev_fixed = np.eye(4)  # fixed transform from the previous body to DH frame i-1
    for i, link in enumerate(links):
        R_body = prev_fixed[:3, :3] @ rot_z(link.theta_offset)
        fixed = _dh_fixed(link)  # body frame -> DH frame i
        # Link inertia is given in DH frame i; the body frame differs by the fixed part.
        R_f, p_f = fixed[:3, :3], fixed[:3, 3]
        tip = p_f
        if i == len(links) - 1:
            # The last link's DH segment ends at E, between the fingertips: its shell stops at the palm.
            g = desc.gripper
            tip = p_f - (g.palm_depth + g.palm_size[2]) * R_f[:, 2]
        body = body.add_body(name=f"arm_link{i + 1}", pos=prev_fixed[:3, 3], quat=matrix_to_quat(R_body))
        _inertial(body, inertials[i].mass, p_f + R_f @ inertials[i].com, R_f @ inertials[i].inertia @ R_f.T)
        _hinge(mj, body, names.arm_joints[i], (0, 0, link.sign), link.lower, link.upper, ai.damping[i],
               ai.frictionloss[i], ai.armature[i])
        if np.linalg.norm(tip) > 1e-9:
            _geom(mj, body, f"arm_link{i + 1}_geom", "capsule", (ai.link_radii[i],), (0.12, 0.12, 0.14, 1),
                  fromto=(0, 0, 0, *tip), group=group)
        else:  # a wrist whose next axis crosses this one: a ball, as its mass (mass_properties)
            _geom(mj, body, f"arm_link{i + 1}_geom", "sphere", (ai.link_radii[i],), (0.12, 0.12, 0.14, 1),
                  group=group)
        prev_fixed = fixed
    _add_gripper(mj, body, desc, prev_fixed, names)


def _add_gripper(mj, last, desc: RobotDescription, T_last_E: np.ndarray, names: RobotNames) -> None:
    g, group = desc.gripper, names.arm_geom_group
    gi = gripper_inertial(desc)
    palm = gi.mass - 2 * g.finger_mass
    body = last.add_body(name="gripper", pos=T_last_E[:3, 3], quat=matrix_to_quat(T_last_E[:3, :3]))
    _inertial(body, palm, gi.com, np.diag(gi.inertia) * palm / gi.mass)
    body.add_site(name=names.end_effector_site, size=(0.008, 0.005, 0.005), rgba=(1, 0, 0, 1))
    _geom(mj, body, "palm_geom", "box", 0.5 * np.asarray(g.palm_size), (0.2, 0.2, 0.22, 1), pos=gi.com, group=group)
    half = (0.5 * g.finger_width, 0.5 * g.finger_thickness, 0.5 * g.finger_length)
    for side, s, joint in (("left", 1.0, names.gripper_joints[0]), ("right", -1.0, names.gripper_joints[1])):
        finger = body.add_body(name=f"finger_{side}", pos=(0, 0, -g.palm_depth + 0.5 * g.finger_length))
        _inertial(finger, g.finger_mass, (0, s * half[1], 0), np.full(3, g.finger_mass * g.finger_length**2 / 12))
        _hinge(mj, finger, joint, (0, s, 0), 0.0, 0.5 * g.max_opening, 2.0, 0.0, 0.001,
               kind=mj.mjtJoint.mjJNT_SLIDE)
        _geom(mj, finger, f"finger_{side}_geom", "box", half, (0.6, 0.6, 0.65, 1), FINGER_CONTACT,
              pos=(0, s * half[1], 0), friction=(1.5, 0.02, 0.001), condim=4, solref=(0.004, 1),
              solimp=(0.95, 0.99, 0.001, 0.5, 2), group=group)


def look_at(eye: np.ndarray, target: np.ndarray,
            up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``R`` (3, 3) of a MuJoCo camera at ``eye`` looking at ``target`` (its -z towards the target)."""
    back = eye - target
    back = back / np.linalg.norm(back)
    right = np.cross(np.asarray(up, dtype=float), back)
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(back, right), back])


def add_onboard_camera(body, desc: RobotDescription, name: str) -> None:
    """The onboard camera on ``body`` (the base) with the pinhole intrinsics of ``desc.camera``.

    MuJoCo derives the projection from the sensor size and the focal length in pixels when they
    are given (``fovy`` is then ignored), which also allows ``fx != fy``; the principal point is
    placed by ``camera_frames.mujoco_principal_offset``.
    """
    cam = desc.camera
    body.add_camera(name=name, pos=cam.mount_position,
                    quat=matrix_to_quat(mujoco_from_opencv(camera_rotation_in_body(cam.pitch_down))),
                    resolution=(cam.width, cam.height),
                    sensor_size=(cam.width * PIXEL_PITCH, cam.height * PIXEL_PITCH),
                    focal_pixel=(cam.fx, cam.fy), principal_pixel=mujoco_principal_offset(cam))


def add_third_person_camera(mj, body, name: str) -> None:
    """A camera that follows ``body`` (the base) from behind and to the right, for videos."""
    eye = np.array([-0.6, -1.9, 0.55])
    body.add_camera(name=name, mode=mj.mjtCamLight.mjCAMLIGHT_TRACK, pos=eye,
                    quat=matrix_to_quat(look_at(eye, np.array([0.75, 0.0, -0.1]))), fovy=50.0)


def add_actuators_and_sensors(spec, desc: RobotDescription, names: RobotNames) -> None:
    """Motors (torque limits of ``desc``), finger servos, IMU and joint sensors, named by ``names``,
    on a spec whose joints and IMU site exist."""
    mj = _mujoco()
    limits = [j.torque_limit for chain in desc.leg_chains for j in chain.joints]
    motors = zip((*names.leg_motors, *names.arm_motors), (*names.leg_joints, *names.arm_joints),
                 (*limits, *desc.arm_inertial.torque_limits), strict=True)
    for motor, joint, lim in motors:
        spec.add_actuator(name=motor, target=joint, trntype=mj.mjtTrn.mjTRN_JOINT, ctrlrange=(-lim, lim),
                          ctrllimited=mj.mjtLimited.mjLIMITED_TRUE)
    g = desc.gripper
    ranges = g.law.ranges()
    require(len(ranges) == len(names.gripper_joints), ModelError,
            f"gripper: the description has {len(ranges)} finger joint values; the model names "
            f"{len(names.gripper_joints)} gripper joints")
    for servo, joint, ctrl in zip(names.gripper_servos, names.gripper_joints, ranges, strict=True):
        act = spec.add_actuator(name=servo, target=joint, trntype=mj.mjtTrn.mjTRN_JOINT,
                                ctrlrange=ctrl, forcerange=(-g.force_limit, g.force_limit),
                                forcelimited=mj.mjtLimited.mjLIMITED_TRUE)
        act.set_to_position(kp=g.kp)
    site = mj.mjtObj.mjOBJ_SITE
    spec.add_sensor(name=names.gyro_sensor, type=mj.mjtSensor.mjSENS_GYRO, objtype=site, objname=names.imu_site)
    spec.add_sensor(name=names.accelerometer_sensor, type=mj.mjtSensor.mjSENS_ACCELEROMETER, objtype=site,
                    objname=names.imu_site)
    spec.add_sensor(name=names.orientation_sensor, type=mj.mjtSensor.mjSENS_FRAMEQUAT, objtype=site,
                    objname=names.imu_site)
    for joint, pos, vel in zip(names.joints, names.position_sensors, names.velocity_sensors, strict=True):
        spec.add_sensor(name=pos, type=mj.mjtSensor.mjSENS_JOINTPOS, objtype=mj.mjtObj.mjOBJ_JOINT, objname=joint)
        spec.add_sensor(name=vel, type=mj.mjtSensor.mjSENS_JOINTVEL, objtype=mj.mjtObj.mjOBJ_JOINT, objname=joint)


def robot_spec(desc: RobotDescription) -> object:
    """The robot alone (no ground, light or target) as a fresh ``mujoco.MjSpec``, its names those of
    :meth:`RobotNames.builtin`."""
    mj = _mujoco()
    names = RobotNames.builtin(desc.arm.dof)
    spec = mj.MjSpec()
    spec.modelname = "quadtrack"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    b = desc.base
    base = spec.worldbody.add_body(name=names.base_body, pos=(0, 0, desc.nominal_height))
    base.add_freejoint(name="base_free")
    _inertial(base, b.mass, b.com, np.asarray(b.inertia))
    _geom(mj, base, "base_geom", "box", 0.5 * np.asarray(b.size), (0.85, 0.65, 0.1, 1))
    _geom(mj, base, "camera_housing", "box", (0.0125, 0.045, 0.0125), (0.1, 0.1, 0.1, 1), (0, 0),
          pos=np.asarray(desc.camera.mount_position) - (0.012, 0, 0))
    base.add_site(name=names.imu_site, size=(0.01, 0.005, 0.005))
    add_onboard_camera(base, desc, names.onboard_camera)
    add_third_person_camera(mj, base, names.third_person_camera)
    for k in range(len(LEG_NAMES)):
        if desc.legs is not None:  # general legs (a built-in robot of them, or ones read from a model)
            _add_chain_leg(mj, base, desc.legs[k], names, k)
        else:
            _add_leg(mj, base, desc, names, k)
    _add_arm(mj, base, desc, names)
    add_actuators_and_sensors(spec, desc, names)
    return spec

