"""A built-in knees-forward robot: an ANYmal-C-class quadruped with the Kinova Gen2-class 6-DOF arm.

Its legs are general chains (``robot.leg_chain``) of the ANYmal topology the old leg model refused:
the thigh joint (HFE) sits 0.06 m ahead of (behind, on the hind legs) and 0.084 m outboard of the
hip abduction (HAA), the knee (KFE) another 0.1 m outboard, the foot 0.088 m ahead of the knee at
the reference configuration, and the legs stand in ANYmal's "X": front knees bending backward, hind
knees forward.  Every number is a published parameter or derived from them here; nothing is fitted
to a scenario.

Sources:

* ANYmal C: ANYbotics' ``anymal_c_simple_description`` (github.com/ANYbotics/anymal_c_simple_description,
  BSD-3) as converted by MuJoCo Menagerie (``anybotics_anymal_c/anymal_c.xml``,
  github.com/google-deepmind/mujoco_menagerie), read for its numbers: trunk 19.2035 kg, CoM (0.0025,
  0, 0.050207) m, moments (0.217374, 0.639559, 0.624031) kg m^2, main collision box 0.58 x 0.14 x
  0.18 m; HAA at (+-0.2999, +-0.104, 0) m, HFE (+-0.0599, +-0.08381, 0) m from it, KFE (0, +-0.1003,
  -0.285) m from the HFE, foot sphere (r 0.03 m) (+-0.08795, +-0.01305, -0.31547) m from the KFE; hip
  2.781 kg, thigh 3.071 kg, shank with foot 0.58842 kg, each with its CoM and full inertia (the front
  right's, mirrored: the model's hind hips differ from the mirror image by under 0.2 mm and 0.3 %);
  HAA range [-0.49, 0.72] rad (right; the left mirrors it), HFE and KFE +-3 pi (continuous); 80 N m
  per joint; dry friction 0.1 N m.  As for the Go2, the Menagerie model's 1 N m s/rad damping belongs
  to its position servos; here 0.1, and the default robot's 0.01 kg m^2 armature.
* Arm, gripper: the default robot's Kinova Gen2 j2n6s300-class arm (``robot.description``).
"""

from __future__ import annotations

import math

from quadtrack.robot.description import (
    LEG_NAMES,
    LEG_SIDES,
    ArmDescription,
    BaseDescription,
    CameraDescription,
    JointActuation,
    RobotDescription,
)
from quadtrack.robot.leg_chain import LegChain, mirrored_leg_fields
from quadtrack.robot.leg_reading import knee_bend

#: Front-right leg, body frame at the reference configuration (m): HAA anchor, HFE offset from it,
#: KFE offset from the HFE, foot offset from the KFE, foot radius.
ANYMAL_HAA = (0.2999, -0.104, 0.0)
ANYMAL_HFE_OFFSET = (0.0599, -0.08381, 0.0)
ANYMAL_KFE_OFFSET = (0.0, -0.1003, -0.285)
ANYMAL_FOOT_OFFSET = (0.08795, -0.01305, -0.31547)
ANYMAL_FOOT_RADIUS = 0.03
#: Front-right links: mass (kg), CoM offset from the link's joint anchor (m), inertia about the CoM
#: (xx, yy, zz, xy, xz, yz) (kg m^2).
ANYMAL_LINKS = (
    (2.781, (0.056763, -0.017394, -0.000461), (0.00329553, 0.00494012, 0.00583477, -4.503e-05, 0.0001,
                                               -0.00013581)),
    (3.071, (4.6e-05, -0.030815, -0.245696), (0.02990406, 0.02956375, 0.00486109, -4.439e-05, 0.00011479,
                                              -0.00414244)),
    (0.58842, (0.061253, -0.005462, -0.08066), (0.00881038, 0.01016118, 0.00154978, -5.357e-05, 0.00181936,
                                                2.265e-05)),
)
ANYMAL_TORQUE = 80.0
ANYMAL_HAA_RANGE = (-0.49, 0.72)
ANYMAL_CONTINUOUS = (-3 * math.pi, 3 * math.pi)
#: How each leg's knee bends standing (``leg_reading.KNEE_DIRECTIONS``): ANYmal's "X".
ANYMAL_KNEES = {"FR": "backward", "FL": "backward", "RR": "forward", "RL": "forward"}


def anymal_leg(k: int) -> LegChain:
    """Leg ``k`` (``LEG_NAMES``) of the ANYmal C, its knee bending as :data:`ANYMAL_KNEES` says:
    ANYmal's legs mirror in y left to right and in x front to hind, every link."""
    lo, hi = ANYMAL_HAA_RANGE
    haa = (lo, hi) if LEG_SIDES[k][1] < 0 else (-hi, -lo)
    joints = tuple(JointActuation(a, b, ANYMAL_TORQUE, damping=0.1, frictionloss=0.1, armature=0.01)
                   for a, b in (haa, ANYMAL_CONTINUOUS, ANYMAL_CONTINUOUS))
    fields = mirrored_leg_fields(k, ANYMAL_HAA, (ANYMAL_HFE_OFFSET, ANYMAL_KFE_OFFSET, ANYMAL_FOOT_OFFSET),
                                 ANYMAL_FOOT_RADIUS, ANYMAL_LINKS, joints, (True, True, True))
    return LegChain(**fields, bend=knee_bend(fields, ANYMAL_KNEES[LEG_NAMES[k]], LEG_NAMES[k]))


#: Kinova ready pose on the ANYmal (rad): E 0.60 m ahead of the arm base and level with it (at the
#: default robot's ready grasp height above the ground, 0.57 m), in the default robot's ready
#: orientation; the IK solution nearest the default robot's ready pose (damped least squares;
#: ``tests/test_anymal_c_kinova.py`` checks it).
ANYMAL_KINOVA_READY_POSE = (-0.1792, 1.6191, 4.9664, -2.5381, -2.216, 2.3201)


def anymal_c_kinova_description() -> RobotDescription:
    """The ANYmal-C-class quadruped with the default robot's Kinova-class arm, gripper and camera.

    Placement (not published for this pairing; chosen from the trunk's published size):

    * the arm base on the trunk's top face (0.09 m above the body origin), 0.15 m ahead of the origin;
    * the camera on the front face (0.53, 0, 0.0) m, tilted down as the default robot's;
    * nominal height 0.48 m: the legs bent to 0.74 of their length (the default robot: 0.75).
    """
    default = RobotDescription()
    return RobotDescription(
        name="anymal-c-kinova",
        arm=ArmDescription(links=default.arm.links, mount_position=(0.15, 0.0, 0.09), mount_rpy=(0.0, 0.0, 0.0),
                           ready_pose=ANYMAL_KINOVA_READY_POSE, folded_pose=default.arm.folded_pose),
        camera=CameraDescription(mount_position=(0.53, 0.0, 0.0)),
        nominal_height=0.48,
        base=BaseDescription(mass=19.2035, inertia=(0.217374, 0.639559, 0.624031), com=(0.0025, 0.0, 0.050207),
                             size=(0.58, 0.14, 0.18)),
        legs=tuple(anymal_leg(k) for k in range(4)),
    )
