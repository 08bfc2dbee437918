"""A built-in Go2-class robot: a Unitree Go2-class quadruped with a Unitree Z1-class 6-DOF arm.

Its legs are general chains (``robot.leg_chain``), not the builder's Aliengo-class leg: the Go2's
foot sphere sits 2 mm behind its calf's axis and its link inertias have products of inertia, so CI
covers a leg the old mirror-image model refused.  Every number is a published parameter of the two
robots or derived from them here; nothing is fitted to a scenario.

Sources:

* Go2 trunk, legs and joint limits: Unitree's ``go2_description`` (github.com/unitreerobotics/
  unitree_ros) as converted by MuJoCo Menagerie (``unitree_go2/go2.xml``,
  github.com/google-deepmind/mujoco_menagerie), read for its numbers: trunk 6.921 kg, CoM
  (0.021112, 0, -0.005366) m, moments (0.02448, 0.098077, 0.107) kg m^2 (products below 1.5 % of
  them dropped), collision box 0.3762 x 0.0935 x 0.114 m; hips at (+-0.1934, +-0.0465, 0) m, thigh
  joint 0.0955 m outboard, knee 0.213 m below it, foot sphere (r 0.022 m) 0.213 m below the knee and
  0.002 m behind; hip 0.678 kg, thigh 1.152 kg, calf with foot 0.241352 kg, each with its published
  CoM and full inertia; limits hip +-1.0472, thigh [-1.5708, 3.4907] (front) and [-0.5236, 4.5379]
  (rear), knee [-2.7227, -0.83776] rad; peak torques 23.7, 23.7, 45.43 N m; armature 0.01 kg m^2,
  dry friction 0.2 N m.  The Menagerie model's 2 N m s/rad joint damping belongs to its position
  servos; the torque-controlled joints here keep the default robot's 0.1.
* Z1: ``robot.unitree_b1_z1`` (the same arm as the B1's).
"""

from __future__ import annotations

from quadtrack.robot.description import (
    LEG_SIDES,
    ArmDescription,
    BaseDescription,
    CameraDescription,
    JointActuation,
    RobotDescription,
)
from quadtrack.robot.leg_chain import LegChain, mirrored_leg_fields
from quadtrack.robot.unitree_b1_z1 import Z1_FOLDED_POSE, z1_inertial, z1_links

#: Front-right leg, body frame at the reference configuration (m): hip anchor, thigh anchor offset
#: from it, knee offset from the thigh anchor, foot offset from the knee, foot radius.
GO2_HIP = (0.1934, -0.0465, 0.0)
GO2_THIGH_OFFSET = (0.0, -0.0955, 0.0)
GO2_KNEE_OFFSET = (0.0, 0.0, -0.213)
GO2_FOOT_OFFSET = (-0.002, 0.0, -0.213)
GO2_FOOT_RADIUS = 0.022
#: Front-right links: mass (kg), CoM offset from the link's joint anchor (m), inertia about the CoM
#: (xx, yy, zz, xy, xz, yz) (kg m^2).
GO2_LINKS = (
    (0.678, (-0.0054, -0.00194, -0.000105), (0.00048, 0.000884, 0.000596, 3.01e-06, 1.11e-06, 1.42e-06)),
    (1.152, (-0.00374, 0.0223, -0.0327), (0.00584, 0.0058, 0.00103, -8.72e-05, -0.000289, -0.000808)),
    (0.241352, (0.006296, 0.000622, -0.141417), (0.00146354, 0.00148999, 5.327e-05, -2.2e-07, 5.97e-06,
                                                 -1.225e-05)),
)
GO2_TORQUES = (23.7, 23.7, 45.43)
GO2_HIP_RANGE, GO2_KNEE_RANGE = (-1.0472, 1.0472), (-2.7227, -0.83776)
GO2_THIGH_RANGE = {"front": (-1.5708, 3.4907), "rear": (-0.5236, 4.5379)}


def go2_leg(k: int) -> LegChain:
    """Leg ``k`` (``LEG_NAMES``) of the Go2: the hips mirror in x front to rear (their motor
    housings), thigh and calf do not (the same parts front and rear); left mirrors right in y."""
    thigh = GO2_THIGH_RANGE["front" if LEG_SIDES[k][0] > 0 else "rear"]
    joints = tuple(JointActuation(lo, hi, tau, damping=0.1, frictionloss=0.2, armature=0.01)
                   for (lo, hi), tau in zip((GO2_HIP_RANGE, thigh, GO2_KNEE_RANGE), GO2_TORQUES, strict=True))
    fields = mirrored_leg_fields(k, GO2_HIP, (GO2_THIGH_OFFSET, GO2_KNEE_OFFSET, GO2_FOOT_OFFSET), GO2_FOOT_RADIUS,
                                 GO2_LINKS, joints, (True, False, False))
    return LegChain(**fields, bend=-1.0)


#: Z1 ready pose on the Go2 (rad): E 0.60 m ahead of the arm base and 0.183 m above it (at the
#: default robot's ready grasp height above the ground, 0.57 m), gripper forward and 0.5 rad down
#: with the fingers closing sideways, as on the B1 (damped least-squares IK; every joint keeps 0.9
#: rad of its range; ``tests/test_unitree_go2_z1.py`` checks it).
GO2_Z1_READY_POSE = (0.0, 2.0652, -1.3424, -0.2228, 0.0, -1.5708)


def go2_z1_description() -> RobotDescription:
    """The Go2-class quadruped with the Z1-class arm, the project's gripper and camera.

    Placement (not published for this pairing; chosen from the trunk's published size):

    * the arm base on the trunk's top face (0.057 m above the body origin), 0.10 m ahead of the
      origin as on the default robot;
    * the camera on the trunk's front top edge (0.19, 0, 0.057) m, looking 0.2 rad up: the Go2
      stands 0.33 m tall and the scenarios' targets start at the default robot's grasp height
      (0.57 m), which a level camera this low sees only from afar;
    * nominal height 0.33 m: the legs bent to 0.72 of their length (the default robot: 0.75).
    """
    return RobotDescription(
        name="go2-z1",
        arm=ArmDescription(links=z1_links(), mount_position=(0.10, 0.0, 0.057), mount_rpy=(0.0, 0.0, 0.0),
                           ready_pose=GO2_Z1_READY_POSE, folded_pose=Z1_FOLDED_POSE),
        camera=CameraDescription(mount_position=(0.19, 0.0, 0.057), pitch_down=-0.2),
        nominal_height=0.33,
        base=BaseDescription(mass=6.921, inertia=(0.02448, 0.098077, 0.107), com=(0.021112, 0.0, -0.005366),
                             size=(0.3762, 0.0935, 0.114)),
        legs=tuple(go2_leg(k) for k in range(4)),
        arm_inertial=z1_inertial(),
    )


