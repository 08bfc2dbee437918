"""The controller's description of a robot, read from its compiled MuJoCo model.

Every controller model (leg kinematics and dynamics, the single-rigid-body model, the arm chain,
the camera, the joint and torque limits) is built from a :class:`RobotDescription`;
:func:`read_description` fills one from a compiled ``MjModel`` and the names of its parts, so a
user's MJCF and the built-in robot's own model give their controller models the same way.

What is read, all at the model's reference configuration (``qpos0``, base at the origin):

* legs: four general three-hinge chains (``robot.leg_reading``): joint anchors and axes, the foot
  sphere (named by geom, site or body), link masses, CoMs and full inertias, joint ranges, damping,
  friction, armature and torque limits, each leg its own;
* arm: the serial chain from the arm base S to the end effector (each joint's placement, axis and
  pivot), joint limits, torque limits;
* mass: the trunk (every body fixed to the base), each arm link (the bodies its joint moves
  rigidly, fingers at their reference position) and the total (:class:`MassModel`);
* camera: pose on the base and intrinsics (from ``sensorsize``/``focalpixel``/``principalpixel``,
  else ``fovy`` and ``resolution``);
* gripper: its joints' closed and open values, its travel and servo gains (``robot.gripper``).

The ready and folded arm poses, the nominal height and the parts a model cannot carry come from a
template description (the mapping file's values, or the built-in robot's own).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from quadtrack.errors import ModelError, require
from quadtrack.geometry import camera_rotation_in_body, matrix_to_euler_zyx, matrix_to_quat
from quadtrack.robot.camera_frames import R_OPENCV_MUJOCO
from quadtrack.robot.description import (
    LEG_NAMES,
    ArmDescription,
    ArmInertialDescription,
    BaseDescription,
    BodyInertia,
    CameraDescription,
    ChainJoint,
    JointActuation,
    MassModel,
    RobotDescription,
    SerialChain,
)
from quadtrack.robot.leg_reading import read_legs

#: The camera's orientation must be the controller's camera model's to this (unit vectors' components).
LEG_TOLERANCE = 1e-6

_LEG_LINKS = ("hip", "thigh", "calf")


def _mujoco():
    from quadtrack.mujoco_runtime import import_mujoco

    return import_mujoco()


def element_id(model, kind: str, name: str, role: str) -> int:
    """The id of the ``kind`` ("body", "joint", "geom", "site", "camera", "actuator") named ``name``,
    or a one-line ModelError naming ``role`` and the missing element."""
    mj = _mujoco()
    obj = getattr(mj.mjtObj, f"mjOBJ_{kind.upper()}")
    i = mj.mj_name2id(model, obj, name) if isinstance(name, str) else -1
    require(i >= 0, ModelError, f"{role}: the model has no {kind} {name!r}")
    return int(i)


class _Reference:
    """Poses at the reference configuration, relative to the base body frame B."""

    def __init__(self, model, base_body: str):
        mj = _mujoco()
        self.model = model
        self.base = element_id(model, "body", base_body, "base body")
        jnt = int(model.body_jntadr[self.base])
        require(int(model.body_jntnum[self.base]) >= 1 and int(model.jnt_type[jnt]) == mj.mjtJoint.mjJNT_FREE,
                ModelError, f"base body {base_body!r} must have a free joint")
        data = mj.MjData(model)
        data.qpos[:] = model.qpos0
        adr = int(model.jnt_qposadr[jnt])
        data.qpos[adr:adr + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        mj.mj_kinematics(model, data)
        mj.mj_camlight(model, data)  # camera poses are not part of mj_kinematics
        self.data = data
        R_W_B = data.xmat[self.base].reshape(3, 3)
        self._R, self._p = R_W_B, data.xpos[self.base].copy()

    def point(self, p_W) -> np.ndarray:
        return self._R.T @ (np.asarray(p_W) - self._p)

    def vector(self, v_W) -> np.ndarray:
        return self._R.T @ np.asarray(v_W)

    def rotation(self, R_W_X) -> np.ndarray:
        return self._R.T @ np.asarray(R_W_X).reshape(3, 3)

    def body(self, b: int) -> np.ndarray:
        """``T_B_b`` (4, 4) of body b's frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation(self.data.xmat[b])
        T[:3, 3] = self.point(self.data.xpos[b])
        return T

    def inertia(self, bodies: list[int]) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass (kg), CoM (3,) and inertia about it (3, 3), in B, of the rigid group ``bodies``."""
        m = self.model
        mass, moment = 0.0, np.zeros(3)
        parts = []
        for b in bodies:
            mb = float(m.body_mass[b])
            R = self.rotation(self.data.ximat[b])
            c = self.point(self.data.xipos[b])
            parts.append((mb, c, R @ np.diag(m.body_inertia[b]) @ R.T))
            mass += mb
            moment += mb * c
        com = moment / mass if mass > 0 else np.zeros(3)
        inertia = np.zeros((3, 3))
        for mb, c, I in parts:
            r = c - com
            inertia += I + mb * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
        return mass, com, inertia


def _in_frame(T: np.ndarray, mass: float, com_B: np.ndarray, inertia_B: np.ndarray) -> BodyInertia:
    """A group's mass properties (given in B) in the frame ``T`` = ``T_B_F``."""
    R, p = T[:3, :3], T[:3, 3]
    com = R.T @ (com_B - p)
    I = R.T @ inertia_B @ R
    I = 0.5 * (I + I.T)
    return BodyInertia(mass=mass, com=tuple(float(v) for v in com),
                       inertia=(float(I[0, 0]), float(I[1, 1]), float(I[2, 2]), float(I[0, 1]), float(I[0, 2]),
                                float(I[1, 2])))


def _hinge(model, joint: str, role: str) -> int:
    mj = _mujoco()
    j = element_id(model, "joint", joint, role)
    require(int(model.jnt_type[j]) == mj.mjtJoint.mjJNT_HINGE, ModelError,
            f"{role}: joint {joint!r} must be a hinge")
    require(abs(float(model.qpos0[model.jnt_qposadr[j]])) < 1e-12, ModelError,
            f"{role}: joint {joint!r} has a nonzero reference (ref); the controller's angle is MuJoCo's qpos")
    require(int(model.body_jntnum[model.jnt_bodyid[j]]) == 1, ModelError,
            f"{role}: joint {joint!r} must be the only joint of its body")
    return j


def _groups(model, base: int, owners: dict[int, str]) -> dict[str, list[int]]:
    """Bodies of the base's subtree by the nearest ancestor-or-self body in ``owners`` (body id ->
    group name), the others in ``"trunk"``."""
    out: dict[str, list[int]] = {"trunk": []}
    for b in range(model.nbody):
        a, group = b, None
        while True:
            if a in owners:
                group = owners[a]
                break
            if a == base or a == 0:
                break
            a = int(model.body_parentid[a])
        if a != base and group is None:
            continue  # not part of the robot
        out.setdefault(group or "trunk", []).append(b)
    return out


def torque_limit(model, joint_id: int, role: str, given: float | None = None) -> float:
    """Peak torque (N m) of hinge ``joint_id``: ``given`` when the mapping names one, else the
    smallest of its actuators' limits (``ctrlrange`` times the gear of a torque motor, or
    ``forcerange``) and the joint's ``actuatorfrcrange``."""
    if given is not None:
        return float(given)
    mj = _mujoco()
    limits = []
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != mj.mjtTrn.mjTRN_JOINT or int(model.actuator_trnid[a, 0]) != joint_id:
            continue
        gear = abs(float(model.actuator_gear[a, 0]))
        if bool(model.actuator_forcelimited[a]):
            limits.append(float(np.max(np.abs(model.actuator_forcerange[a]))))
        elif (bool(model.actuator_ctrllimited[a]) and int(model.actuator_biastype[a]) == mj.mjtBias.mjBIAS_NONE
              and int(model.actuator_gaintype[a]) == mj.mjtGain.mjGAIN_FIXED):
            limits.append(float(np.max(np.abs(model.actuator_ctrlrange[a]))) * gear
                          * abs(float(model.actuator_gainprm[a, 0])))
    if bool(model.jnt_actfrclimited[joint_id]):
        limits.append(float(np.max(np.abs(model.jnt_actfrcrange[joint_id]))))
    require(bool(limits), ModelError, f"{role}: no torque limit (no torque motor with a ctrlrange or forcerange, "
            "no actuatorfrcrange); give torque_limits in the mapping file")
    return min(limits)


def _actuation(model, j: int, role: str, given: float | None) -> JointActuation:
    require(bool(model.jnt_limited[j]), ModelError,
            f"{role}: the joint has no range (not limited); allowed: a limited hinge (give it a range in the MJCF)")
    lo, hi = (float(v) for v in model.jnt_range[j])
    dof = int(model.jnt_dofadr[j])
    return JointActuation(lower=lo, upper=hi, torque_limit=torque_limit(model, j, role, given),
                          damping=float(model.dof_damping[dof]), frictionloss=float(model.dof_frictionloss[dof]),
                          armature=float(model.dof_armature[dof]))


def _camera(ref: _Reference, name: str, owner_group: list[int], intrinsics: dict[str, Any] | None,
            template: CameraDescription) -> CameraDescription:
    model, data = ref.model, ref.data
    c = element_id(model, "camera", name, "camera")
    require(int(model.cam_bodyid[c]) in owner_group, ModelError,
            f"camera {name!r} must be fixed to the base body (it is on body "
            f"{model.body(int(model.cam_bodyid[c])).name!r}, which moves)")
    R_B_C = ref.rotation(data.cam_xmat[c]) @ R_OPENCV_MUJOCO
    pitch = math.atan2(-R_B_C[2, 2], R_B_C[0, 2])
    require(np.allclose(R_B_C, camera_rotation_in_body(pitch), atol=LEG_TOLERANCE), ModelError,
            f"camera {name!r}: the controller's camera looks along body +x tilted about body y only (no roll or yaw); "
            f"this one's optical axis is {np.round(R_B_C[:, 2], 6).tolist()} in the body frame")
    if intrinsics is None:
        intrinsics = _model_intrinsics(model, c, name)
    fields = {f.name: getattr(template, f.name) for f in dataclasses.fields(CameraDescription)}
    fields.update(intrinsics)
    fields.update(mount_position=tuple(float(v) for v in ref.point(data.cam_xpos[c])), pitch_down=float(pitch))
    return CameraDescription(**fields)


def _model_intrinsics(model, c: int, name: str) -> dict[str, Any]:
    """Pinhole intrinsics (px) of MuJoCo camera c, in OpenCV's pixel convention (pixel centres at
    integers: MuJoCo's principal point offset p puts ``cx = W/2 - 1/2 - p_x``, see ``camera_frames``)."""
    W, H = (int(v) for v in model.cam_resolution[c])
    require(W > 1 and H > 1, ModelError, f"camera {name!r} has no resolution; give camera.intrinsics (width, height, "
            "fx, fy, cx, cy) in the mapping file")
    sensor = np.asarray(model.cam_sensorsize[c], dtype=float)
    if np.all(sensor > 0):
        f = np.asarray(model.cam_intrinsic[c], dtype=float)
        fx, fy = f[0] / sensor[0] * W, f[1] / sensor[1] * H
        px, py = f[2] / sensor[0] * W, f[3] / sensor[1] * H
    else:
        fy = 0.5 * H / math.tan(math.radians(float(model.cam_fovy[c])) / 2)
        fx, px, py = fy, 0.0, 0.0
    return {"width": W, "height": H, "fx": float(fx), "fy": float(fy), "cx": 0.5 * W - 0.5 - float(px),
            "cy": 0.5 * H - 0.5 - float(py)}


def read_description(model, names, template: RobotDescription | None = None, *,
                     ready_pose: tuple[float, ...] | None = None, folded_pose: tuple[float, ...] | None = None,
                     nominal_height: float | None = None, camera_intrinsics: dict[str, Any] | None = None,
                     leg_torque_limits: tuple[float, float, float] | None = None,
                     arm_torque_limits: tuple[float, ...] | None = None,
                     knees: tuple[str | None, ...] | None = None,
                     gripper: dict[str, Any] | None = None, derive_height: bool = False) -> RobotDescription:
    """The controller's description of the robot in the compiled ``model``.

    Args:
        names: the robot's element names (``robot.model.RobotNames``: ``base_body``, ``leg_joints``,
            ``foot_geoms``, ``arm_base_body``, ``arm_joints``, ``end_effector_site``,
            ``gripper_joints``, ``gripper_servos``, ``onboard_camera``).
        template: ready/folded arm poses, nominal height and what a model does not carry (the
            builder's sizes).
        ready_pose, folded_pose: arm joint angles (rad), (dof,), instead of the template's (which
            must then have the model's number of arm joints).
        nominal_height: standing height (m) instead of the template's.
        derive_height: without ``nominal_height``, the standing height of the scaling rule
            (``robot.standing_height.derived_standing_height`` of the legs read) instead of the template's.
        camera_intrinsics: ``width, height, fx, fy, cx, cy`` to use instead of the model camera's.
        leg_torque_limits: (hip, thigh, calf) (N m) instead of the model's actuators'.
        arm_torque_limits: (dof,) (N m) instead of the model's actuators'.
        knees: per leg ``"forward"``, ``"backward"`` or None: the knee's bending direction in the
            standing pose (None: from the knee joint's range, ``robot.leg_reading``).
        gripper: what the mapping gives of the gripper (``robot.gripper``): ``closed`` and ``open``
            (the finger joints' values, instead of the range rule), ``actuators`` (the model's own
            gripper actuators whose gains the servos take).

    Raises:
        ModelError: a named element is missing, or the robot is not one the controller models.
    """
    template = template or RobotDescription()
    ready = tuple(template.arm.ready_pose if ready_pose is None else ready_pose)
    folded = tuple(template.arm.folded_pose if folded_pose is None else folded_pose)
    height = template.nominal_height if nominal_height is None else float(nominal_height)
    ref = _Reference(model, names.base_body)
    leg_j, arm_j = _joints(model, names, len(ready), len(folded))
    owners = {int(model.jnt_bodyid[j]): f"{LEG_NAMES[k]}:{i}" for k in range(4) for i, j in enumerate(leg_j[k])}
    owners.update({int(model.jnt_bodyid[j]): f"arm:{i}" for i, j in enumerate(arm_j)})
    groups = _groups(model, ref.base, owners)

    # legs: four general three-hinge chains (robot.leg_reading)
    def actuation(k: int, i: int, j: int) -> JointActuation:
        return _actuation(model, j, f"leg {LEG_NAMES[k]} {_LEG_LINKS[i]} joint",
                          None if leg_torque_limits is None else leg_torque_limits[i])

    if knees is None and template.legs is not None:  # a description's own model: its knees bend its way
        knees = tuple(chain.bend for chain in template.legs)
    chains = read_legs(ref, leg_j, list(names.foot_geoms), groups, actuation, knees)
    if nominal_height is None and derive_height:
        from quadtrack.robot.standing_height import derived_standing_height

        height = derived_standing_height(chains)
    # the builder's leg stays the template's (the read chains are what the controller uses); its
    # actuation is the front-right leg's, as the world's motors are
    leg = dataclasses.replace(template.leg, hip_joint=chains[0].joints[0], thigh_joint=chains[0].joints[1],
                              calf_joint=chains[0].joints[2])

    chain, T_B_S, inertials, ee = _arm_chain(model, ref, names, arm_j, groups)
    yaw, pitch, roll = matrix_to_euler_zyx(T_B_S[:3, :3])
    arm = ArmDescription(links=(), chain=chain, mount_position=tuple(float(v) for v in T_B_S[:3, 3]),
                         mount_rpy=(float(roll), float(pitch), float(yaw)), ready_pose=ready, folded_pose=folded)

    # mass
    trunk = _in_frame(np.eye(4), *ref.inertia(groups["trunk"]))
    mass_model = MassModel(trunk=trunk, arm_links=tuple(inertials),
                           total_mass=float(model.body_subtreemass[ref.base]))
    t = trunk.inertia
    base_desc = BaseDescription(mass=trunk.mass, inertia=(t[0], t[1], t[2]), com=trunk.com, size=template.base.size)
    arm_inertial = _arm_inertial(model, names, template.arm_inertial, arm_j, inertials, arm_torque_limits)
    gripper_desc = _gripper(model, names, template, ee, gripper or {})
    camera = _camera(ref, names.onboard_camera, groups["trunk"], camera_intrinsics, template.camera)
    return RobotDescription(name=template.name, arm=arm, camera=camera, nominal_height=height, base=base_desc, leg=leg,
                            arm_inertial=arm_inertial, gripper=gripper_desc, mass_model=mass_model, legs=chains)


def _joints(model, names, n_ready: int, n_folded: int) -> tuple[list[list[int]], list[int]]:
    """The leg joints' ids (4 legs x (hip, thigh, calf)) and the arm's (dof), checked: 12 different
    leg hinges, and as many arm joints as the ready and folded poses have angles."""
    require(len(names.leg_joints) == 12 and len(names.foot_geoms) == 4, ModelError,
            "legs: 4 legs of 3 joints (hip, thigh, calf) and a foot each are needed")
    repeated = sorted({n for n in names.leg_joints if list(names.leg_joints).count(n) > 1})
    require(not repeated, ModelError, f"legs: joint {repeated[0] if repeated else ''!r} is given to more than one "
            "leg joint; allowed: 12 different joints")
    leg_j = [[_hinge(model, names.leg_joints[3 * k + i], f"leg {LEG_NAMES[k]} {_LEG_LINKS[i]} joint")
              for i in range(3)] for k in range(4)]
    arm_j = [_hinge(model, n, f"arm joint {i + 1}") for i, n in enumerate(names.arm_joints)]
    require(len(arm_j) == n_ready == n_folded, ModelError,
            f"arm: the model's arm has {len(arm_j)} joints; the ready and folded poses have {n_ready} and "
            f"{n_folded}")
    return leg_j, arm_j


def _arm_chain(model, ref, names, arm_j: list[int], groups):
    """The arm as a serial chain from its base body S to the end-effector site, with ``T_B_S``
    (4, 4), each link's inertia in its joint's frame and the site's id."""
    s_body = element_id(model, "body", names.arm_base_body, "arm base body")
    T_B_S = ref.body(s_body)
    prev_body, T_prev = s_body, T_B_S
    joints, inertials = [], []
    for i, j in enumerate(arm_j):
        b = int(model.jnt_bodyid[j])
        a = int(model.body_parentid[b])
        while a != prev_body:
            require(a != 0 and int(model.body_jntnum[a]) == 0, ModelError,
                    f"arm joint {i + 1} {names.arm_joints[i]!r}: its body does not hang from "
                    f"{model.body(prev_body).name!r} through fixed bodies only")
            a = int(model.body_parentid[a])
        T_b = ref.body(b)
        F = np.linalg.solve(T_prev, T_b)
        limited = bool(model.jnt_limited[j])
        joints.append(ChainJoint(pos=tuple(float(v) for v in F[:3, 3]),
                                 quat=tuple(float(v) for v in matrix_to_quat(F[:3, :3])),
                                 axis=tuple(float(v) for v in model.jnt_axis[j]),
                                 pivot=tuple(float(v) for v in model.jnt_pos[j]),
                                 lower=float(model.jnt_range[j, 0]) if limited else None,
                                 upper=float(model.jnt_range[j, 1]) if limited else None))
        inertials.append(_in_frame(T_b, *ref.inertia(groups[f"arm:{i}"])))
        prev_body, T_prev = b, T_b
    ee = element_id(model, "site", names.end_effector_site, "end effector site")
    require(int(model.site_bodyid[ee]) in groups[f"arm:{len(arm_j) - 1}"], ModelError,
            f"end effector site {names.end_effector_site!r} must be fixed to the last arm joint's body")
    T_E = np.eye(4)
    T_E[:3, :3] = ref.rotation(ref.data.site_xmat[ee])
    T_E[:3, 3] = ref.point(ref.data.site_xpos[ee])
    F_E = np.linalg.solve(T_prev, T_E)
    chain = SerialChain(tuple(joints), ee_pos=tuple(float(v) for v in F_E[:3, 3]),
                        ee_quat=tuple(float(v) for v in matrix_to_quat(F_E[:3, :3])))
    return chain, T_B_S, inertials, ee


def _arm_inertial(model, names, ti, arm_j: list[int], inertials, arm_torque_limits):
    """The arm's masses, torque limits and passive joint terms from the model (``ti``, the
    template's, gives what a model does not carry: the base's size, the links' radii)."""
    dof = len(arm_j)
    same = len(ti.link_masses) == dof
    peaks = tuple(torque_limit(model, j, f"arm joint {i + 1} {names.arm_joints[i]!r}",
                               None if arm_torque_limits is None else arm_torque_limits[i])
                  for i, j in enumerate(arm_j))
    dofs = [int(model.jnt_dofadr[j]) for j in arm_j]
    return ArmInertialDescription(
        base_mass=ti.base_mass, base_radius=ti.base_radius, base_height=ti.base_height,
        link_masses=tuple(li.mass for li in inertials), link_radii=ti.link_radii if same else (0.03,) * dof,
        torque_limits=peaks,
        nominal_torques=tuple(min(n, p) for n, p in zip(ti.nominal_torques, peaks, strict=True)) if same else peaks,
        damping=tuple(float(model.dof_damping[d]) for d in dofs),
        frictionloss=tuple(float(model.dof_frictionloss[d]) for d in dofs),
        armature=tuple(float(model.dof_armature[d]) for d in dofs))


def _gripper(model, names, template: RobotDescription, ee_site: int, given: dict[str, Any]):
    """The template's gripper with the model's joint ends, travel and servo gains (``robot.gripper``):
    ``given["closed"]``, ``given["open"]`` as the mapping gives them, else the range rule;
    ``given["actuators"]`` the mapping's names of the model's own gripper actuators (each must exist
    and move gripper joints only), else those the model has on them.  The servo's force limit is
    the smaller of the model actuator's and ``robot.gripper.MAX_GRIP_FORCE`` at the fingers' lever."""
    from quadtrack.robot.gripper import MAX_GRIP_FORCE, driving_actuators, keyframe_values, read_law, servo_gains

    joints = [element_id(model, "joint", n, f"gripper.joints: joint {n!r}") for n in names.gripper_joints]
    law = read_law(model, joints, ee_site, given.get("closed"), given.get("open"))
    driving = driving_actuators(model, joints)
    gripper_actuators = given.get("actuators")
    if gripper_actuators is None:
        actuators = driving
    else:
        actuators = []
        mj = _mujoco()
        allowed = [model.actuator(a).name for a in driving] or ["none: leave gripper.actuators out"]
        for i, n in enumerate(gripper_actuators):
            a = mj.mj_name2id(model, mj.mjtObj.mjOBJ_ACTUATOR, n)
            require(a in driving, ModelError,
                    f"gripper.actuators[{i}]: {n!r} is " + ("not an actuator of the model" if a < 0 else
                                                          "an actuator that does not move the gripper joints alone")
                    + f"; allowed: the model's actuators on the gripper joints or their tendons ({', '.join(allowed)})")
            actuators.append(a)
    r = law.levers[0]  # the end-effector point's travel per unit of the first joint's motion
    # without a model servo, the description's fingertip stiffness at that lever
    gains = servo_gains(model, actuators, joints) or {"kp": template.gripper.kp * r * r}
    # the grip is at most MAX_GRIP_FORCE at the end-effector point, however strong the model's
    # actuator: Menagerie Z1's 30 N m jaw (330 N at the object) pushed object and hand apart
    gains["force_limit"] = min(gains.get("force_limit", math.inf), MAX_GRIP_FORCE * r)
    start = template.gripper.start if given.get("keyframe") is None else \
        keyframe_values(model, joints, given["keyframe"])
    return dataclasses.replace(template.gripper, max_opening=law.max_opening, closed=law.closed, open=law.open,
                               start=start, **gains)


#: Intrinsics read back from a model agree with the description's to this (relative): MuJoCo keeps a
#: camera's sensor size and focal length in single precision.
INTRINSICS_TOLERANCE = 1e-6


@functools.lru_cache(maxsize=16)
def controller_description(robot, desc: RobotDescription | None = None) -> RobotDescription:
    """The description the controller's models are built from: ``robot``'s model (a
    :class:`~quadtrack.robot.model.RobotModel`, its spec compiled from ``desc``, default its own
    description) read back by :func:`read_description`, with ``desc``'s poses and nominal height.

    One path for every robot: a built-in robot's controller models come from its compiled model as a
    user's MJCF's do.  The camera's intrinsics are ``desc``'s where the model's agree with them to
    :data:`INTRINSICS_TOLERANCE` (the model's are single precision), else the model's.
    """
    desc = robot.description if desc is None else desc
    model = robot.spec(desc).compile()
    c = element_id(model, "camera", robot.names.onboard_camera, "camera")
    given = {k: getattr(desc.camera, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}
    found = _model_intrinsics(model, c, robot.names.onboard_camera)
    agree = all(abs(found[k] - v) <= INTRINSICS_TOLERANCE * max(abs(v), 1.0) for k, v in given.items())
    return read_description(model, robot.names, desc, camera_intrinsics=given if agree else found,
                            gripper={"closed": desc.gripper.closed, "open": desc.gripper.open})
