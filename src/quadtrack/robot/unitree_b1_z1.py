"""The second built-in robot: a Unitree B1-class quadruped with a Unitree Z1-class 6-DOF arm.

Every number below is a published parameter of the two robots or is derived from them here; nothing
is fitted to a scenario.

Sources:

* B1 trunk, legs and joint limits: Unitree's own robot description, ``unitree_ros``
  ``robots/b1_description/xacro/const.xacro`` (github.com/unitreerobotics/unitree_ros): trunk
  29.45 kg with principal moments (0.183, 0.756, 0.784) kg m^2 (products of inertia below 3 % of the
  moments are dropped) and a 0.647 x 0.30 x 0.15 m box; hip 2.15 kg, thigh 4.3 kg, calf 1.05 kg plus
  the 0.05 kg foot, each with its published CoM and the diagonal of its inertia; hips at
  (+-0.3455, +-0.072) m, thigh joint 0.12675 m outboard, thigh and calf 0.35 m, foot sphere 0.04 m;
  limits hip +-0.75, thigh [-1.0, 3.5], calf [-2.6, -0.6] rad; peak torques 91.0, 93.3, 140 N m.
  The file gives the rotors' inertia but not the gear ratio, so the reflected armatures, damping and
  dry friction are the default robot's.
* Z1 kinematics and masses: Unitree's Z1 description (``unitree_ros`` ``z1_description``) as
  converted by MuJoCo Menagerie (``unitree_z1/z1.xml``, github.com/google-deepmind/mujoco_menagerie):
  joint 1 (z) 0.0585 m above the base, joint 2 (y) 0.045 m above joint 1, joint 3 (y) 0.35 m behind
  joint 2, joint 4 (y) at (0.218, 0, 0.057) m from joint 3, joint 5 (z) 0.07 m ahead of joint 4,
  joint 6 (x) 0.0492 m ahead of joint 5; limits +-2.618, [0, 2.967], [-2.880, 0], +-1.518, +-1.344,
  +-2.793 rad; link masses 0.673, 1.191, 0.839, 0.564, 0.389, 0.289 kg on a 0.472 kg base; joint
  damping 1-2 N m s/rad and friction 1-2 N m; actuator force ranges 30 N m (60 N m for joint 2).

The Z1's zero pose is its folded rest: upper arm back along the trunk, forearm forward over it.
"""

from __future__ import annotations

import math

from quadtrack.robot.description import (
    ArmDescription,
    ArmInertialDescription,
    BaseDescription,
    CameraDescription,
    DHLink,
    JointActuation,
    LegDescription,
    LinkInertial,
    RobotDescription,
)

#: Z1 joint positions (m) in the previous joint's frame at q = 0 and the joint axes, (Menagerie).
Z1_JOINT_OFFSETS = ((0.0, 0.0, 0.0585), (0.0, 0.0, 0.045), (-0.35, 0.0, 0.0), (0.218, 0.0, 0.057),
                    (0.07, 0.0, 0.0), (0.0492, 0.0, 0.0))
Z1_JOINT_AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                 (1.0, 0.0, 0.0))
Z1_LIMITS = ((-2.61799, 2.61799), (0.0, 2.96706), (-2.87979, 0.0), (-1.51844, 1.51844), (-1.3439, 1.3439),
             (-2.79253, 2.79253))
#: End effector E (between the fingertips of the project's gripper) beyond joint 6 along its axis (m):
#: Z1's 0.051 m flange, then the palm and its depth (``GripperDescription``: 0.05 + 0.045 m).
Z1_TOOL_LENGTH = 0.051 + 0.05 + 0.045


def z1_links(tool_length: float = Z1_TOOL_LENGTH) -> tuple[DHLink, ...]:
    """The Z1 as a classical DH table (``Rz(theta) Tz(d) Tx(a) Rx(alpha)``, ``theta = q + offset``)
    with the Z1's own joint variables and zeros.

    Frame 0 is the arm base (Z1 ``link00``).  Joints 2-4 are parallel (y), so links 2 and 3 are their
    common normals: 0.35 m back, then ``hypot(0.218, 0.057)`` m up and forward at ``beta =
    atan2(0.057, 0.218)``; link 4 is the 0.07 m normal from joint 4's y to joint 5's z; joints 5 and 6
    intersect (a zero-length link with a quarter twist); E lies ``0.0492 + tool_length`` m along
    joint 6's axis.
    """
    pi = math.pi
    beta = math.atan2(0.057, 0.218)
    lim = Z1_LIMITS
    return (
        DHLink(alpha=-pi / 2, a=0.0, d=0.0585 + 0.045, lower=lim[0][0], upper=lim[0][1]),
        DHLink(alpha=0.0, a=0.35, d=0.0, theta_offset=pi, lower=lim[1][0], upper=lim[1][1]),
        DHLink(alpha=0.0, a=math.hypot(0.218, 0.057), d=0.0, theta_offset=pi - beta, lower=lim[2][0],
               upper=lim[2][1]),
        DHLink(alpha=pi / 2, a=0.07, d=0.0, theta_offset=beta, lower=lim[3][0], upper=lim[3][1]),
        DHLink(alpha=pi / 2, a=0.0, d=0.0, theta_offset=pi / 2, lower=lim[4][0], upper=lim[4][1]),
        DHLink(alpha=0.0, a=0.0, d=0.0492 + tool_length, theta_offset=0.0, lower=lim[5][0], upper=lim[5][1]),
    )


def z1_inertial() -> ArmInertialDescription:
    """The Z1's base and link masses, torque limits and joint parameters (Menagerie ``z1.xml``)."""
    return ArmInertialDescription(
        base_mass=0.472475, base_radius=0.0325, base_height=0.051,
        link_masses=(0.673326, 1.19132, 0.839409, 0.564046, 0.389385, 0.288758),
        link_radii=(0.0325, 0.0325, 0.03, 0.0325, 0.03, 0.025),
        torque_limits=(30.0, 60.0, 30.0, 30.0, 30.0, 30.0),
        nominal_torques=(15.0, 30.0, 15.0, 15.0, 15.0, 15.0),
        damping=(1.0, 2.0, 1.0, 1.0, 1.0, 1.0), frictionloss=(1.0, 2.0, 1.0, 1.0, 1.0, 1.0),
        armature=(0.05, 0.05, 0.05, 0.02, 0.02, 0.02))


def _leg_actuation(lower: float, upper: float, torque: float, like: JointActuation) -> JointActuation:
    """B1's limits and torque with the passive parameters (damping, friction, armature) of ``like``."""
    return JointActuation(lower, upper, torque, damping=like.damping, frictionloss=like.frictionloss,
                          armature=like.armature)


def b1_leg() -> LegDescription:
    """The Unitree B1 leg (``const.xacro``)."""
    default = LegDescription()
    return LegDescription(
        hip_x=0.3455, hip_y=0.072, thigh_offset=0.12675, thigh_length=0.35, calf_length=0.35, foot_radius=0.04,
        hip=LinkInertial(2.15, (-0.020298, 0.009758, 0.000109), (0.00406608, 0.008775259, 0.006060348)),
        thigh=LinkInertial(4.3, (-0.000235, -0.028704, -0.054169), (0.044459086, 0.046023457, 0.008696078)),
        # the 0.05 kg foot lumped into the calf at its end (0.35 m below the knee)
        calf=LinkInertial(1.10, ((1.05 * 0.005237) / 1.10, 0.0, (1.05 * -0.202805 + 0.05 * -0.35) / 1.10),
                          (0.015011003 + 0.05 * 0.147**2, 0.015159462 + 0.05 * 0.147**2, 0.000375749)),
        hip_joint=_leg_actuation(-0.75, 0.75, 91.0035, default.hip_joint),
        thigh_joint=_leg_actuation(-1.0, 3.5, 93.33, default.thigh_joint),
        calf_joint=_leg_actuation(-2.6, -0.6, 140.0, default.calf_joint),
    )


def b1_z1_description() -> RobotDescription:
    """The B1-class quadruped with the Z1-class arm, the project's gripper and camera.

    Placement (not published for this pairing; chosen from the trunk's published size):

    * the arm base sits on the trunk's top face (0.075 m above the body origin), 0.10 m ahead of
      the origin as on the default robot;
    * the camera sits on the centre line 0.39 m ahead of the origin, ahead of the hip motors (whose
      housings reach 0.3855 m) so that they stay out of its view;
    * nominal height 0.48 m: the legs bend to 0.48 / 0.70 of their length (the default robot: 0.80),
      so that the arm base stands 0.555 m above the ground, the height of the default robot's
      (0.49 m) plus the Z1's taller first link, and the camera 0.48 m high, as on the default robot
      a hand's width below the grasp height of the scenarios' targets.
    """
    links = z1_links()
    return RobotDescription(
        name="b1-z1",
        arm=ArmDescription(
            links=links, mount_position=(0.10, 0.0, 0.075), mount_rpy=(0.0, 0.0, 0.0),
            ready_pose=Z1_READY_POSE, folded_pose=Z1_FOLDED_POSE),
        camera=CameraDescription(mount_position=(0.39, 0.0, 0.0)),
        nominal_height=0.48,
        base=BaseDescription(mass=29.45, inertia=(0.183142146, 0.756327752, 0.783777558),
                             com=(0.008987, 0.002243, 0.003013), size=(0.647, 0.30, 0.15)),
        leg=b1_leg(),
        arm_inertial=z1_inertial(),
    )


#: Joint angles (rad) of the Z1's ready pose: E 0.60 m ahead of the arm base and 0.015 m above it
#: (at the default robot's ready height above the ground, 0.57 m), gripper pointing forward and
#: 0.5 rad down with the fingers closing sideways (damped least-squares IK; ``tests/test_robot_catalog.py``
#: checks it).  Level, as the default robot holds it, the Z1 reaches that low only with joint 4 at its
#: limit; pitched down, every joint keeps at least 0.5 rad of its range.
Z1_READY_POSE = (0.0, 2.4017, -1.0790, -0.8227, 0.0, -1.5708)
#: The folded pose: the Z1's own rest, just inside the limits of joints 2 and 3.
Z1_FOLDED_POSE = (0.0, 0.05, -0.05, 0.0, 0.0, 0.0)
