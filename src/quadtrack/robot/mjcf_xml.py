"""The former f-string MJCF builder, kept only until ``tests/test_mjspec_equivalence.py`` has shown
that ``robot.mjcf`` (MjSpec) compiles to the same model; then it is deleted.

MJCF of the quadruped manipulator, generated from the :class:`RobotDescription`.

Nothing here is a third-party model file: every body, joint and inertia is written from the
description, so a change of parameters there is a change of the simulated robot.

Names in the model (used by :mod:`quadtrack.sim.mujoco_world`):

* body ``base`` with free joint ``base_free``, site ``imu``, cameras ``onboard`` and ``third_person``;
* legs in :data:`LEG_NAMES` order, bodies ``{leg}_hip|_thigh|_calf``, joints ``{leg}_hip_joint``,
  ``{leg}_thigh_joint``, ``{leg}_calf_joint``, foot geoms ``{leg}_foot``;
* arm bodies ``arm_base``, ``arm_link1..6``, joints ``arm_joint1..6``, body ``gripper`` (DH frame E)
  with site ``end_effector`` and finger slide joints ``gripper_left``/``gripper_right``;
* actuators: 12 leg motors, 6 arm motors (torque, N m), 2 finger position servos (m);
* sensors: ``imu_gyro``, ``imu_acc``, ``imu_quat`` and ``{joint}_pos``/``{joint}_vel`` per joint.

Arm bodies follow the DH chain so that the simulator's joint angle *is* the controller's q: body
``arm_link{i}`` has its origin at DH frame i-1 rotated by ``Rz(theta_offset_i)``, its hinge about
local z with direction ``sign_i``, and the fixed part ``Tz(d) Tx(a) Rx(alpha)`` leads to the next body.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from quadtrack.geometry import camera_rotation_in_body, euler_zyx_to_matrix, matrix_to_quat, rot_x, rot_z
from quadtrack.robot.camera_frames import mujoco_camera_attributes, mujoco_from_opencv
from quadtrack.robot.description import LEG_NAMES, LEG_SIDES, LinkInertial, RobotDescription
from quadtrack.robot.mass_properties import arm_link_inertials, cylinder_inertia, gripper_inertial
from quadtrack.sim.scene import DEFAULT_TARGET_START
from quadtrack.sim.world_config import WorldConfig

#: Collision bits: robot geoms touch the ground and the graspable object but not each other.
ROBOT_CONTACT = 'contype="1" conaffinity="0"'
FINGER_CONTACT = 'contype="3" conaffinity="2"'
#: Arm and gripper geoms are in this visual group, so a camera can be rendered without them (ablation).
ARM_GROUP = 2

LEG_JOINTS = ("hip", "thigh", "calf")


def leg_joint_names() -> list[str]:
    """The 12 leg joint names in :data:`LEG_NAMES` order, (hip, thigh, calf) per leg."""
    return [f"{leg}_{j}_joint" for leg in LEG_NAMES for j in LEG_JOINTS]


def arm_joint_names(dof: int = 6) -> list[str]:
    return [f"arm_joint{i + 1}" for i in range(dof)]


def fmt(values: Iterable[float]) -> str:
    """Space-separated numbers with enough digits for 1e-9 m agreement."""
    return " ".join(f"{float(v):.12g}" for v in values)


def quat_attr(R: np.ndarray) -> str:
    return f'quat="{fmt(matrix_to_quat(R))}"'


def _inertial(mass: float, com: Iterable[float], inertia: np.ndarray) -> str:
    inertia = np.asarray(inertia, dtype=float)
    if inertia.ndim == 1:
        return f'<inertial pos="{fmt(com)}" mass="{mass:.12g}" diaginertia="{fmt(inertia)}"/>'
    I = inertia
    full = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return f'<inertial pos="{fmt(com)}" mass="{mass:.12g}" fullinertia="{fmt(full)}"/>'


def _joint(name: str, kind: str, axis: Iterable[float], act, limited: bool = True) -> str:
    rng = f'range="{act.lower:.12g} {act.upper:.12g}"' if limited else 'limited="false"'
    return (f'<joint name="{name}" type="{kind}" axis="{fmt(axis)}" {rng} damping="{act.damping:.6g}" '
            f'frictionloss="{act.frictionloss:.6g}" armature="{act.armature:.6g}"/>')


@dataclass
class MjcfParts:
    """Pieces of an MJCF document that the world assembles.

    Attributes:
        worldbody: XML inside ``<worldbody>``.  actuator, sensor, asset, equality: likewise.
        assets: file name -> bytes for textures referenced by ``asset``.
    """

    worldbody: list[str] = field(default_factory=list)
    actuator: list[str] = field(default_factory=list)
    sensor: list[str] = field(default_factory=list)
    asset: list[str] = field(default_factory=list)
    equality: list[str] = field(default_factory=list)
    assets: dict[str, bytes] = field(default_factory=dict)

    def extend(self, other: MjcfParts) -> None:
        for name in ("worldbody", "actuator", "sensor", "asset", "equality"):
            getattr(self, name).extend(getattr(other, name))
        self.assets.update(other.assets)


def _mirror(link: LinkInertial, sx: float, sy: float,
            flip_x: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    # Published CoMs are for the front-right leg (sy = -1); other legs mirror y, and the hip's
    # inboard motor housing also mirrors x for the rear legs.
    cx, cy, cz = link.com
    return ((sx * cx if flip_x else cx), -sy * cy, cz), link.inertia


def _leg_xml(desc: RobotDescription, k: int) -> str:
    leg, name = desc.leg, LEG_NAMES[k]
    sx, sy = LEG_SIDES[k]
    hip_com, hip_I = _mirror(leg.hip, sx, sy, flip_x=True)
    th_com, th_I = _mirror(leg.thigh, sx, sy, flip_x=False)
    ca_com, ca_I = _mirror(leg.calf, sx, sy, flip_x=False)
    r = leg.foot_radius
    return f"""
<body name="{name}_hip" pos="{fmt(leg.hip_position(k))}">
  {_inertial(leg.hip.mass, hip_com, hip_I)}
  {_joint(f"{name}_hip_joint", "hinge", (1, 0, 0), leg.hip_joint)}
  <geom name="{name}_hip_geom" type="cylinder" size="0.045 0.04" quat="0.7071068 0 0.7071068 0"
        rgba="0.25 0.25 0.28 1" {ROBOT_CONTACT}/>
  <body name="{name}_thigh" pos="0 {sy * leg.thigh_offset:.12g} 0">
    {_inertial(leg.thigh.mass, th_com, th_I)}
    {_joint(f"{name}_thigh_joint", "hinge", (0, 1, 0), leg.thigh_joint)}
    <geom name="{name}_thigh_geom" type="capsule" fromto="0 0 0 0 0 {-leg.thigh_length:.12g}" size="0.022"
          rgba="0.85 0.65 0.1 1" {ROBOT_CONTACT}/>
    <body name="{name}_calf" pos="0 0 {-leg.thigh_length:.12g}">
      {_inertial(leg.calf.mass, ca_com, ca_I)}
      {_joint(f"{name}_calf_joint", "hinge", (0, 1, 0), leg.calf_joint)}
      <geom name="{name}_calf_geom" type="capsule" fromto="0 0 0 0 0 {-(leg.calf_length - r):.12g}"
            size="0.015" rgba="0.2 0.2 0.22 1" {ROBOT_CONTACT}/>
      <geom name="{name}_foot" type="sphere" pos="0 0 {-leg.calf_length:.12g}" size="{r:.12g}"
            rgba="0.1 0.1 0.1 1" {ROBOT_CONTACT} condim="3"/>
      <site name="{name}_foot_site" pos="0 0 {-leg.calf_length:.12g}" size="0.005"/>
    </body>
  </body>
</body>"""


def _dh_fixed(link) -> np.ndarray:
    """``Tz(d) Tx(a) Rx(alpha)`` (4, 4): the part of a DH link after its joint rotation."""
    T = np.eye(4)
    T[:3, :3] = rot_x(link.alpha)
    T[:3, 3] = (link.a, 0.0, link.d)
    return T


def _arm_xml(desc: RobotDescription) -> tuple[str, list[str]]:
    ai, links = desc.arm_inertial, desc.arm.links
    roll, pitch, yaw = desc.arm.mount_rpy
    R_B_S = euler_zyx_to_matrix(yaw, pitch, roll)
    base_I = cylinder_inertia(ai.base_mass, ai.base_radius, ai.base_height)
    head = (f'<body name="arm_base" pos="{fmt(desc.arm.mount_position)}" {quat_attr(R_B_S)}>\n'
            f'  {_inertial(ai.base_mass, (0, 0, -0.5 * ai.base_height), base_I)}\n'
            f'  <geom name="arm_base_geom" type="cylinder" '
            f'size="{ai.base_radius:.6g} {0.5 * ai.base_height:.6g}" '
            f'pos="0 0 {-0.5 * ai.base_height:.6g}" rgba="0.15 0.15 0.15 1" {ROBOT_CONTACT}/>\n')
    parts, closes = [head], ["</body>"]
    inertials = arm_link_inertials(desc)
    names = arm_joint_names(len(links))
    prev_fixed = np.eye(4)  # fixed transform from the previous body to DH frame i-1
    for i, link in enumerate(links):
        T_body = prev_fixed.copy()
        T_body[:3, :3] = T_body[:3, :3] @ rot_z(link.theta_offset)
        fixed = _dh_fixed(link)  # body frame -> DH frame i
        # Link inertia is given in DH frame i; the body frame differs by the fixed part.
        R_f, p_f = fixed[:3, :3], fixed[:3, 3]
        com = p_f + R_f @ inertials[i].com
        inertia = R_f @ inertials[i].inertia @ R_f.T
        act = _ArmJoint(link, ai, i)
        tip = p_f
        if i == len(links) - 1:
            # The last link's DH segment ends at E, between the fingertips: its shell stops at the palm.
            g = desc.gripper
            tip = p_f - (g.palm_depth + g.palm_size[2]) * R_f[:, 2]
        parts.append(
            f'<body name="arm_link{i + 1}" pos="{fmt(T_body[:3, 3])}" {quat_attr(T_body[:3, :3])}>\n'
            f'  {_inertial(inertials[i].mass, com, inertia)}\n'
            f'  {_joint(names[i], "hinge", (0, 0, link.sign), act, limited=link.lower is not None)}\n'
            f'  <geom name="arm_link{i + 1}_geom" type="capsule" fromto="0 0 0 {fmt(tip)}" '
            f'size="{ai.link_radii[i]:.6g}" rgba="0.12 0.12 0.14 1" {ROBOT_CONTACT} group="{ARM_GROUP}"/>\n')
        closes.append("</body>")
        prev_fixed = fixed
    parts.append(_gripper_xml(desc, prev_fixed))
    return "".join(parts) + "".join(reversed(closes)), names


@dataclass(frozen=True)
class _ArmJoint:
    """Adapter giving one arm joint the fields :func:`_joint` reads."""

    link: object
    ai: object
    i: int

    @property
    def lower(self) -> float:
        return self.link.lower if self.link.lower is not None else -np.inf

    @property
    def upper(self) -> float:
        return self.link.upper if self.link.upper is not None else np.inf

    @property
    def damping(self) -> float:
        return self.ai.damping[self.i]

    @property
    def frictionloss(self) -> float:
        return self.ai.frictionloss[self.i]

    @property
    def armature(self) -> float:
        return self.ai.armature[self.i]


def _gripper_xml(desc: RobotDescription, T_last_E: np.ndarray) -> str:
    g = desc.gripper
    gi = gripper_inertial(desc)
    palm = gi.mass - 2 * g.finger_mass
    palm_I = np.diag(gi.inertia) * palm / gi.mass
    zc = -g.palm_depth + 0.5 * g.finger_length
    half = (0.5 * g.finger_width, 0.5 * g.finger_thickness, 0.5 * g.finger_length)
    stroke = 0.5 * g.max_opening
    fingers = []
    for side, s in (("left", 1.0), ("right", -1.0)):
        fingers.append(f"""
  <body name="finger_{side}" pos="0 0 {zc:.12g}">
    <inertial pos="0 {s * half[1]:.12g} 0" mass="{g.finger_mass:.12g}"
              diaginertia="{fmt(np.full(3, g.finger_mass * g.finger_length**2 / 12))}"/>
    <joint name="gripper_{side}" type="slide" axis="0 {s:g} 0" range="0 {stroke:.12g}" damping="2"
           armature="0.001"/>
    <geom name="finger_{side}_geom" type="box" pos="0 {s * half[1]:.12g} 0" size="{fmt(half)}"
          rgba="0.6 0.6 0.65 1" {FINGER_CONTACT} friction="1.5 0.02 0.001" condim="4" solref="0.004 1"
          solimp="0.95 0.99 0.001"
          group="{ARM_GROUP}"/>
  </body>""")
    return f"""
<body name="gripper" pos="{fmt(T_last_E[:3, 3])}" {quat_attr(T_last_E[:3, :3])}>
  <inertial pos="{fmt(gi.com)}" mass="{palm:.12g}" diaginertia="{fmt(palm_I)}"/>
  <site name="end_effector" pos="0 0 0" size="0.008" rgba="1 0 0 1"/>
  <geom name="palm_geom" type="box" pos="{fmt(gi.com)}" size="{fmt(0.5 * np.asarray(g.palm_size))}"
        rgba="0.2 0.2 0.22 1" {ROBOT_CONTACT} group="{ARM_GROUP}"/>{"".join(fingers)}
</body>"""


def look_at(eye: np.ndarray, target: np.ndarray,
            up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``R`` (3, 3) of a MuJoCo camera at ``eye`` looking at ``target`` (its -z towards the target)."""
    back = eye - target
    back = back / np.linalg.norm(back)
    right = np.cross(np.asarray(up, dtype=float), back)
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(back, right), back])


def _base_xml(desc: RobotDescription, legs: str, arm: str) -> str:
    b, cam = desc.base, desc.camera
    R_B_M = mujoco_from_opencv(camera_rotation_in_body(cam.pitch_down))
    eye = np.array([-0.6, -1.9, 0.55])
    R_tp = look_at(eye, np.array([0.75, 0.0, -0.1]))
    return f"""
<body name="base" pos="0 0 {desc.nominal_height:.12g}">
  <freejoint name="base_free"/>
  {_inertial(b.mass, b.com, np.asarray(b.inertia))}
  <geom name="base_geom" type="box" size="{fmt(0.5 * np.asarray(b.size))}" rgba="0.85 0.65 0.1 1"
        {ROBOT_CONTACT}/>
  <geom name="camera_housing" type="box" pos="{fmt(np.asarray(cam.mount_position) - (0.012, 0, 0))}"
        size="0.0125 0.045 0.0125" rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>
  <site name="imu" pos="0 0 0" size="0.01"/>
  <camera name="onboard" pos="{fmt(cam.mount_position)}" {quat_attr(R_B_M)}
          {mujoco_camera_attributes(cam)}/>
  <camera name="third_person" mode="track" pos="{fmt(eye)}" {quat_attr(R_tp)} fovy="50"/>
  {legs}
  {arm}
</body>"""


def robot_parts(desc: RobotDescription) -> MjcfParts:
    """The robot's bodies, actuators and sensors as MJCF fragments."""
    legs = "".join(_leg_xml(desc, k) for k in range(len(LEG_NAMES)))
    arm, arm_names = _arm_xml(desc)
    parts = MjcfParts(worldbody=[_base_xml(desc, legs, arm)])
    leg = desc.leg
    limits = [leg.hip_joint.torque_limit, leg.thigh_joint.torque_limit, leg.calf_joint.torque_limit] * 4
    for name, lim in zip(leg_joint_names(), limits, strict=True):
        parts.actuator.append(f'<motor name="{name.removesuffix("_joint")}_motor" joint="{name}" '
                              f'ctrlrange="{-lim:.6g} {lim:.6g}" ctrllimited="true"/>')
    for name, lim in zip(arm_names, desc.arm_inertial.torque_limits, strict=True):
        parts.actuator.append(f'<motor name="{name}_motor" joint="{name}" ctrlrange="{-lim:.6g} {lim:.6g}" '
                              'ctrllimited="true"/>')
    g = desc.gripper
    for side in ("left", "right"):
        parts.actuator.append(
            f'<position name="gripper_{side}_servo" joint="gripper_{side}" kp="{g.kp:.6g}" '
            f'ctrlrange="0 {0.5 * g.max_opening:.6g}" forcerange="{-g.force_limit:.6g} {g.force_limit:.6g}" '
            'forcelimited="true"/>')
    parts.sensor += ['<gyro name="imu_gyro" site="imu"/>', '<accelerometer name="imu_acc" site="imu"/>',
                     '<framequat name="imu_quat" objtype="site" objname="imu"/>']
    for name in [*leg_joint_names(), *arm_names, "gripper_left", "gripper_right"]:
        parts.sensor.append(f'<jointpos name="{name}_pos" joint="{name}"/>')
        parts.sensor.append(f'<jointvel name="{name}_vel" joint="{name}"/>')
    return parts


def target_parts(world: WorldConfig, start: np.ndarray):
    """MJCF fragments of the target (mocap ``target``, free body ``target_object`` welded to it).

    Args:
        start: initial grasp point in the world (m), (3,).
    """
    from quadtrack.sim.target_scene import TEXTURE_FILE, board_side, face_png

    start = np.asarray(start, dtype=float)
    B = board_side(world)
    drop = world.feature_drop
    # A plane's texture lies in its local x-y with the normal +z: local x -> T -y (image columns),
    # local y -> T +z (image rows upwards), normal -> T -x (towards the robot).
    R_T_plane = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    q_plane = fmt(matrix_to_quat(R_T_plane))
    pole_top = -drop - 0.5 * B
    pole_len = max(start[2] + pole_top, 0.01)
    parts = MjcfParts()
    parts.assets[TEXTURE_FILE] = face_png(world)
    parts.asset.append(f'<texture name="target_face" type="2d" file="{TEXTURE_FILE}"/>')
    parts.asset.append('<material name="target_face" texture="target_face" texrepeat="1 1" '
                       'texuniform="false"/>')
    if world.target_kind == "markers":
        body_geom = (f'<geom name="target_backing" type="box" pos="0.006 0 {-drop:.9g}" '
                     f'size="0.005 {0.5 * B:.9g} '
                     f'{0.5 * B:.9g}" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>')
        face_half = 0.5 * B
    else:
        face_half = 0.5 * B
        body_geom = (f'<geom name="target_backing" type="box" pos="0.038 0 {-drop:.9g}" '
                     f'size="0.035 {face_half:.9g} '
                     f'{face_half:.9g}" rgba="0.78 0.16 0.12 1" contype="0" conaffinity="0"/>')
    ox, oy, oz = (0.5 * s for s in world.object_size)
    parts.worldbody.append(f"""
<body name="target" mocap="true" pos="{fmt(start)}">
  <geom name="target_face" type="plane" pos="0 0 {-drop:.9g}" quat="{q_plane}"
        size="{face_half:.9g} {face_half:.9g} 0.1"
        material="target_face" contype="0" conaffinity="0"/>
  {body_geom}
  <geom name="target_pole" type="cylinder" pos="0.03 0 {pole_top - 0.5 * pole_len:.9g}"
        size="0.012 {0.5 * pole_len:.9g}"
        rgba="0.5 0.5 0.5 1" contype="0" conaffinity="0"/>
  <site name="grasp_point" pos="0 0 0" size="0.005" rgba="0 1 0 1"/>
</body>
<body name="target_object" pos="{fmt(start)}">
  <freejoint name="target_object_free"/>
  <geom name="target_object_geom" type="box" size="{ox:.9g} {oy:.9g} {oz:.9g}" mass="0.05"
        rgba="0.1 0.55 0.2 1" contype="2" conaffinity="3" friction="1.5 0.02 0.001" condim="4"/>
</body>""")
    parts.equality.append('<weld name="target_hold" body1="target" body2="target_object" solref="0.005 1"/>')
    return parts


def world_xml(desc: RobotDescription, world: WorldConfig,
              target_start: np.ndarray = DEFAULT_TARGET_START) -> tuple[str, dict[str, bytes]]:
    """The MJCF document (str) and its assets (file name -> bytes).

    Args:
        target_start: initial grasp point of the target in the world (m), (3,).
    """
    parts = robot_parts(desc)
    parts.extend(target_parts(world, np.asarray(target_start, dtype=float)))
    w, h = world.third_person_size
    off_w, off_h = max(w, desc.camera.width), max(h, desc.camera.height)
    mu = world.ground_friction
    xml = f"""<mujoco model="quadtrack">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{world.timestep:.9g}" integrator="implicitfast"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.42 0.45 0.48"
             rgb2="0.32 0.35 0.38"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.75 0.9" rgb2="0.9 0.92 0.95"
             width="64" height="64"/>
    {"".join(parts.asset)}
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1" diffuse="0.5 0.5 0.5"
           castshadow="false"/>
    <geom name="ground" type="plane" size="0 0 1" material="grid" priority="1"
          friction="{fmt((mu, 0.005, 0.0001))}" contype="1" conaffinity="1"/>
    {"".join(parts.worldbody)}
  </worldbody>
  <equality>{"".join(parts.equality)}</equality>
  <actuator>{"".join(parts.actuator)}</actuator>
  <sensor>{"".join(parts.sensor)}</sensor>
</mujoco>"""
    return xml, parts.assets



def old_controller_xml(desc):
    parts = robot_parts(desc)
    return (f'<mujoco model="quadtrack_controller"><compiler angle="radian" autolimits="true"/>'
            f'<asset>{"".join(parts.asset)}</asset><worldbody>{"".join(parts.worldbody)}</worldbody>'
            f'</mujoco>')
