"""A user's own MJCF as a robot quadtrack runs: the mapping file behind ``--robot FILE.yaml``.

The mapping file (YAML) names, in the user's MJCF, the parts the controller and the world need::

    mjcf: my_robot.xml                # relative to this file
    summary: my quadruped with my arm # one line for listings (optional)
    nominal_height: 0.40              # standing height of the base body's origin (m); optional (robot.scaling)
    base: {body: trunk, imu_site: imu}            # the free body; imu_site optional (added at its origin)
    legs:                                         # FR, FL, RR, RL: hip abduction, thigh, calf joints and foot
      FR: {hip: FR_hip_joint, thigh: FR_thigh_joint, calf: FR_calf_joint, foot: FR_foot}   # foot: geom, site or body
      RR: {..., knee: forward}                    # only where the knee's range bends both ways
      FL: {...}
      RR: {...}
      RL: {...}
      torque_limits: [35.3, 35.3, 44.4]           # (hip, thigh, calf) N m, optional: else the model's actuators'
    arm:
      base_body: arm_base                         # the arm's base frame S
      joints: [joint1, joint2, joint3, joint4, joint5, joint6]
      end_effector_site: tool                     # or end_effector_body: hand (a site is added at its origin)
      ready_pose: [...]                           # rad, optional: the pose the arm holds while not servoing;
                                                  # else solved (robot.ready_pose: tool ahead, in the camera's view)
      folded_pose: [...]                          # rad, optional (default the ready pose)
      torque_limits: [...]                        # N m, optional: else the model's actuators'
    gripper: {joints: [left_finger, right_finger], actuators: [left_servo, right_servo]}   # actuators optional
    # or one joint, hinge or slide, with its ends (else the range rule of robot.gripper):
    #   gripper: {joints: [jointGripper], open: [-1.5], closed: [0.0]}
    camera:
      name: head_camera                           # an MJCF camera fixed to the base
      intrinsics: {width: 640, height: 480, fx: 462.14, fy: 462.14, cx: 320.0, cy: 240.0}  # optional
      third_person: chase                         # optional: a camera for videos (one is added)
    controller:                                   # optional: the robot's own controller values, over the
      locomotion: {swing_height: 0.06}            # ones derived by robot.scaling (sections: locomotion,
                                                  # ibvs, behaviour, arm, grasp_config; a run's config wins)

Every controller model comes from the compiled MJCF (``robot.model_reading``): masses, inertias,
CoMs, joint and torque limits, leg geometry and the arm's serial chain.  What the world needs and
the MJCF lacks is added with ``mujoco.MjSpec``: torque motors on the leg and arm joints and position
servos on the fingers (replacing the model's own actuators on those joints), the IMU sensors, joint
sensors, the end-effector and IMU sites, the camera's intrinsics, a third-person camera.  The arm's
and gripper's visible geoms are put in visual group ``RobotNames.arm_geom_group`` (the onboard
view's arm ablation).  Validation is pydantic's strict mode (no type coercion, no unknown keys);
a missing element or a robot the controller cannot model is a one-line error naming it.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from quadtrack.errors import ConfigError, ModelError, require
from quadtrack.robot.description import LEG_NAMES, RobotDescription
from quadtrack.robot.model import LEG_JOINTS, RobotModel, RobotNames

#: Prefix of every element the mapping adds to a user's model (so no name collides with theirs).
PREFIX = "quadtrack_"

_Name = Annotated[str, Field(min_length=1)]
_Number = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


class LegMap(_Strict):
    """One leg: its hip abduction, thigh and calf (knee) hinges, its foot (a sphere geom on the calf,
    a site next to one, or the calf body with one) and, when the knee's range bends both ways, the
    way it bends standing (``forward``: the knee ahead of the thigh-to-foot line, ANYmal's rear legs)."""

    hip: _Name
    thigh: _Name
    calf: _Name
    foot: _Name
    knee: Literal["forward", "backward"] | None = None


class LegsMap(_Strict):
    FR: LegMap
    FL: LegMap
    RR: LegMap
    RL: LegMap
    torque_limits: tuple[_Number, _Number, _Number] | None = None


class ArmMap(_Strict):
    base_body: _Name
    joints: Annotated[tuple[_Name, ...], Field(min_length=1)]
    end_effector_site: _Name | None = None
    end_effector_body: _Name | None = None
    ready_pose: tuple[_Number, ...] | None = None
    folded_pose: tuple[_Number, ...] | None = None
    torque_limits: tuple[_Number, ...] | None = None

    @model_validator(mode="after")
    def _check(self) -> ArmMap:
        if (self.end_effector_site is None) == (self.end_effector_body is None):
            raise ValueError("give exactly one of end_effector_site and end_effector_body")
        for name in ("ready_pose", "folded_pose", "torque_limits"):
            value = getattr(self, name)
            if value is not None and len(value) != len(self.joints):
                raise ValueError(f"{name} has {len(value)} values; the arm has {len(self.joints)} joints")
        return self


class GripperMap(_Strict):
    """One or two finger joints (hinge or slide); ``open`` / ``closed``: their values (m or rad) at
    the two ends, else the range rule of ``robot.gripper``; ``actuators``: the model's own gripper
    actuators whose gains the world's servos take (else those it finds on the gripper joints);
    ``keyframe``: a keyframe of the MJCF whose finger values the run starts from."""

    joints: Annotated[tuple[_Name, ...], Field(min_length=1, max_length=2)]
    open: tuple[_Number, ...] | None = None
    closed: tuple[_Number, ...] | None = None
    actuators: Annotated[tuple[_Name, ...], Field(min_length=1)] | None = None
    keyframe: _Name | None = None

    @model_validator(mode="after")
    def _check(self) -> GripperMap:
        if (self.open is None) != (self.closed is None):
            raise ValueError("give both open and closed (one value per joint), or neither")
        for name in ("open", "closed"):
            value = getattr(self, name)
            if value is not None and len(value) != len(self.joints):
                raise ValueError(f"{name} has {len(value)} values; the gripper has {len(self.joints)} joints")
        return self


class Intrinsics(_Strict):
    width: Annotated[int, Field(gt=0, le=8192)]
    height: Annotated[int, Field(gt=0, le=8192)]
    fx: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    fy: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    cx: _Number
    cy: _Number


class CameraMap(_Strict):
    name: _Name
    intrinsics: Intrinsics | None = None
    third_person: _Name | None = None


class BaseMap(_Strict):
    body: _Name
    imu_site: _Name | None = None


#: Sections of the run configuration a mapping file's ``controller:`` block may set (the robot's own
#: overrides of the derived values, ``experiments.controller_scaling``).
CONTROLLER_SECTIONS = ("locomotion", "ibvs", "behaviour", "arm", "grasp_config")


class RobotMapping(_Strict):
    """The mapping file (see the module docstring)."""

    mjcf: _Name
    summary: str = "a user's MJCF robot"
    nominal_height: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    base: BaseMap
    legs: LegsMap
    arm: ArmMap
    gripper: GripperMap
    camera: CameraMap
    controller: dict[str, dict[str, Any]] | None = None

    @model_validator(mode="after")
    def _one_role_per_joint(self) -> RobotMapping:
        for key in self.controller or {}:
            if key not in CONTROLLER_SECTIONS:
                raise ValueError(f"controller.{key}: unknown section; allowed: {', '.join(CONTROLLER_SECTIONS)}")
        seen: dict[str, str] = {}
        for field, joint in _joint_roles(self):
            if joint in seen:
                raise ValueError(f"{field}: joint {joint!r} is already {seen[joint]}; allowed: each joint in one "
                                 "role (one leg joint, one arm joint or one gripper joint)")
            seen[joint] = field
        return self


def _joint_roles(mapping: RobotMapping) -> list[tuple[str, str]]:
    """(field, joint name) of every joint the mapping names, legs first."""
    out = [(f"legs.{leg}.{j}", getattr(getattr(mapping.legs, leg), j)) for leg in LEG_NAMES for j in LEG_JOINTS]
    out += [(f"arm.joints[{i}]", n) for i, n in enumerate(mapping.arm.joints)]
    out += [(f"gripper.joints[{i}]", n) for i, n in enumerate(mapping.gripper.joints)]
    return out


def read_mapping(path: str | Path) -> RobotMapping:
    """The validated mapping file at ``path`` (one-line ConfigError otherwise)."""
    from quadtrack.validation import format_validation_error, read_data_file

    data = read_data_file(path, "robot file")
    if not isinstance(data, dict):
        raise ConfigError(f"robot file {path} must be a mapping of fields (mjcf, base, legs, arm, gripper, camera, "
                          f"nominal_height), got {type(data).__name__}")
    try:  # through JSON, as the run configuration: strict types, and JSON arrays for the tuples
        return RobotMapping.model_validate_json(json.dumps(data))
    except ValidationError as exc:
        message = format_validation_error(exc, "", RobotMapping).removeprefix(": ")  # a whole-file check has no field
        raise ConfigError(f"robot file {path}: {message}") from None


def robot_names(mapping: RobotMapping) -> RobotNames:
    """The names the world uses: the user's for what the MJCF has, ``quadtrack_...`` for what is added."""
    legs = [getattr(mapping.legs, leg) for leg in LEG_NAMES]
    leg_joints = tuple(getattr(leg, j) for leg in legs for j in LEG_JOINTS)
    joints = (*leg_joints, *mapping.arm.joints, *mapping.gripper.joints)
    return RobotNames(
        base_body=mapping.base.body, imu_site=mapping.base.imu_site or f"{PREFIX}imu",
        gyro_sensor=f"{PREFIX}imu_gyro", accelerometer_sensor=f"{PREFIX}imu_acc",
        orientation_sensor=f"{PREFIX}imu_quat",
        onboard_camera=mapping.camera.name, third_person_camera=mapping.camera.third_person or f"{PREFIX}third_person",
        leg_joints=leg_joints, leg_motors=tuple(f"{PREFIX}{j}_motor" for j in leg_joints),
        foot_geoms=tuple(leg.foot for leg in legs), arm_base_body=mapping.arm.base_body,
        arm_joints=mapping.arm.joints, arm_motors=tuple(f"{PREFIX}{j}_motor" for j in mapping.arm.joints),
        end_effector_site=mapping.arm.end_effector_site or f"{PREFIX}end_effector",
        gripper_joints=mapping.gripper.joints,
        gripper_servos=tuple(f"{PREFIX}{j}_servo" for j in mapping.gripper.joints),
        position_sensors=tuple(f"{PREFIX}{j}_pos" for j in joints),
        velocity_sensors=tuple(f"{PREFIX}{j}_vel" for j in joints))


def _find(spec, kind: str, name: str, field: str):
    element = getattr(spec, kind)(name)
    require(element is not None, ModelError, f"{field}: the model has no {kind} {name!r}")
    return element


def _subtree(body) -> list:
    out, stack = [], [body]
    while stack:
        b = stack.pop()
        out.append(b)
        stack.extend(b.bodies)
    return out


def user_spec(mjcf: Path, mapping: RobotMapping, names: RobotNames, desc: RobotDescription | None = None,
              gripper_tendons: frozenset[str] = frozenset()):
    """The user's MJCF as a ``mujoco.MjSpec`` with the sites and cameras the world needs; with
    ``desc``, also the world's actuators (replacing the model's own on the mapped joints and on
    ``gripper_tendons``, the tendons made of gripper joints alone) and sensors, with ``desc``'s
    torque limits and gripper."""
    from quadtrack.mujoco_runtime import import_mujoco

    mujoco = import_mujoco()
    from quadtrack.robot.camera_frames import PIXEL_PITCH, mujoco_principal_offset
    from quadtrack.robot.description import CameraDescription
    from quadtrack.robot.foot_naming import name_feet
    from quadtrack.robot.mjcf import add_actuators_and_sensors, add_third_person_camera

    try:
        spec = mujoco.MjSpec.from_file(str(mjcf))
    except ValueError as exc:
        raise ModelError(f"mjcf: MuJoCo cannot load {mjcf}: {' '.join(str(exc).split())}") from None
    base = _find(spec, "body", mapping.base.body, "base.body")
    name_feet(spec, _feet(mapping), PREFIX)
    if mapping.base.imu_site is None:
        base.add_site(name=names.imu_site, size=(0.01, 0.01, 0.01))
    if mapping.arm.end_effector_body is not None:
        _find(spec, "body", mapping.arm.end_effector_body, "arm.end_effector_body").add_site(
            name=names.end_effector_site, size=(0.008, 0.008, 0.008))
    camera = _find(spec, "camera", mapping.camera.name, "camera.name")
    if mapping.camera.intrinsics is not None:
        cam = CameraDescription(**mapping.camera.intrinsics.model_dump())
        camera.resolution = (cam.width, cam.height)
        camera.sensor_size = (cam.width * PIXEL_PITCH, cam.height * PIXEL_PITCH)
        camera.focal_pixel = (cam.fx, cam.fy)
        camera.principal_pixel = mujoco_principal_offset(cam)
    if mapping.camera.third_person is None:
        add_third_person_camera(mujoco, base, names.third_person_camera)
    arm_body = _find(spec, "joint", mapping.arm.joints[0], "arm.joints[0]").parent
    for body in _subtree(arm_body):
        for geom in body.geoms:
            if geom.group <= 2:  # visible by default: what the onboard camera's arm ablation hides
                geom.group = names.arm_geom_group
    if desc is not None:
        mapped = set(names.joints)
        tendon = mujoco.mjtTrn.mjTRN_TENDON
        for actuator in list(spec.actuators):
            on_tendon = actuator.trntype == tendon and actuator.target in gripper_tendons
            if on_tendon or (actuator.trntype != tendon and actuator.target in mapped):
                spec.delete(actuator)
        add_actuators_and_sensors(spec, desc, names)
    return spec


def _feet(mapping: RobotMapping) -> dict[str, str]:
    return {leg: getattr(mapping.legs, leg).foot for leg in LEG_NAMES}


def _compile(spec, where: str):
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"{where}: MuJoCo cannot compile the model: {' '.join(str(exc).split())}") from None


@functools.cache
def _load(path: str, stamp: tuple[int, ...]) -> RobotModel:
    del stamp  # part of the cache key only: an edited file is read again
    from quadtrack.robot.model_reading import read_description

    mapping = read_mapping(path)
    mjcf = (Path(path).parent / mapping.mjcf).resolve()
    require(mjcf.is_file(), ConfigError, f"robot file {path}: mjcf: {mjcf} is not a file; give the MJCF's path "
            "relative to the robot file")
    names = robot_names(mapping)
    intrinsics = None if mapping.camera.intrinsics is None else mapping.camera.intrinsics.model_dump()
    try:
        import dataclasses

        from quadtrack.robot.foot_naming import name_feet

        spec = user_spec(mjcf, mapping, names)
        # the feet by their geoms' names (user_spec named the unnamed ones: this finds them again)
        names = dataclasses.replace(names, foot_geoms=name_feet(spec, _feet(mapping), PREFIX))
        model = _compile(spec, "mjcf")
        g = mapping.gripper
        ready = mapping.arm.ready_pose or (0.0,) * len(mapping.arm.joints)  # solved below when not given
        desc = read_description(model, names, RobotDescription(), ready_pose=ready,
                                folded_pose=mapping.arm.folded_pose or ready,
                                nominal_height=mapping.nominal_height, derive_height=True,
                                camera_intrinsics=intrinsics,
                                leg_torque_limits=mapping.legs.torque_limits,
                                arm_torque_limits=mapping.arm.torque_limits,
                                knees=tuple(getattr(mapping.legs, leg).knee for leg in LEG_NAMES),
                                gripper={"closed": g.closed, "open": g.open, "actuators": g.actuators,
                                         "keyframe": g.keyframe})
        if mapping.arm.ready_pose is None:
            desc = _with_ready_pose(desc, mapping.arm.folded_pose)
        desc = dataclasses.replace(desc, name=path)  # the robot is what --robot names: this file
        build = functools.partial(_build, mjcf, mapping, names, _gripper_tendons(model, names))
        robot = RobotModel(name=path, summary=mapping.summary, description=desc, names=names, build_spec=build,
                           sources=str(mjcf), controller=mapping.controller or {})
        _compile(robot.spec(), "mjcf")
    except ModelError as exc:
        raise ModelError(f"robot file {path}: {exc}") from None
    return robot


def _with_ready_pose(desc: RobotDescription, folded: tuple[float, ...] | None) -> RobotDescription:
    """``desc`` with the ready pose of ``robot.ready_pose``'s rule (and as the folded pose unless given)."""
    import dataclasses

    from quadtrack.robot.ready_pose import solve_ready_pose

    q, _ = solve_ready_pose(desc.arm, desc.camera)
    arm = dataclasses.replace(desc.arm, ready_pose=q, folded_pose=folded or q)
    return dataclasses.replace(desc, arm=arm)


def _gripper_tendons(model, names: RobotNames) -> frozenset[str]:
    """Names of the tendons that the model's gripper actuators pull (made of gripper joints alone)."""
    from quadtrack.mujoco_runtime import import_mujoco
    from quadtrack.robot.gripper import driving_actuators

    mujoco = import_mujoco()

    joints = [model.joint(n).id for n in names.gripper_joints]
    return frozenset(model.tendon(int(model.actuator_trnid[a, 0])).name for a in driving_actuators(model, joints)
                     if int(model.actuator_trntype[a]) == mujoco.mjtTrn.mjTRN_TENDON)


def _build(mjcf: Path, mapping: RobotMapping, names: RobotNames, gripper_tendons: frozenset[str],
           desc: RobotDescription):
    return user_spec(mjcf, mapping, names, desc, gripper_tendons)


def load_robot_file(path: str | Path) -> RobotModel:
    """The robot of mapping file ``path`` (see the module docstring).

    Raises:
        ConfigError: the file is unreadable or malformed.
        ModelError: it names an element the MJCF lacks, or the robot is not one the controller models.
    """
    p = Path(path)
    require(p.is_file(), ConfigError, f"robot file {path} does not exist or is not a file")
    stamp = [p.stat().st_mtime_ns]
    try:
        mjcf = p.parent / str(read_mapping(p).mjcf)
        if mjcf.is_file():
            stamp.append(mjcf.stat().st_mtime_ns)
    except ConfigError:
        pass  # _load reports it
    return _load(str(path), tuple(stamp))


def mapping_dict(robot: RobotModel, mjcf_name: str) -> dict[str, Any]:
    """The mapping file (plain data) of ``robot`` with its MJCF written as ``mjcf_name`` next to it."""
    d, n = robot.description, robot.names
    legs: dict[str, Any] = {leg: {"hip": n.leg_joints[3 * k], "thigh": n.leg_joints[3 * k + 1],
                                  "calf": n.leg_joints[3 * k + 2], "foot": n.foot_geoms[k]}
                            for k, leg in enumerate(LEG_NAMES)}
    from quadtrack.robot.leg_reading import knee_direction

    for leg, chain in zip(LEG_NAMES, d.leg_chains, strict=True):
        if chain.joints[2].lower < 0.0 < chain.joints[2].upper:  # a range that bends both ways: say which
            legs[leg]["knee"] = knee_direction(chain, d.nominal_height)
    cam = d.camera
    return {
        "mjcf": mjcf_name, "summary": robot.summary, "nominal_height": d.nominal_height,
        "base": {"body": n.base_body, "imu_site": n.imu_site},
        "legs": legs,
        "arm": {"base_body": n.arm_base_body, "joints": list(n.arm_joints), "end_effector_site": n.end_effector_site,
                "ready_pose": list(d.arm.ready_pose), "folded_pose": list(d.arm.folded_pose)},
        "gripper": {"joints": list(n.gripper_joints), "actuators": list(n.gripper_servos),
                    "closed": list(d.gripper.closed), "open": list(d.gripper.open)},
        "camera": {"name": n.onboard_camera, "third_person": n.third_person_camera,
                   "intrinsics": {"width": cam.width, "height": cam.height, "fx": cam.fx, "fy": cam.fy, "cx": cam.cx,
                                  "cy": cam.cy}},
    }
