"""The servo side of the controller stack, built in one place for every world.

``build_controller`` makes the visual servo (virtual camera, observer, reference law) from the
robot description; ``build_supervisor`` puts the behaviours around it when the run asks for them.
The kinematic world, the full-dynamics run and the tests all build the servo through these two, so
a change of the stack reaches every world at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quadtrack.experiments.run.config import RunConfig
from quadtrack.robot.arm_kinematics import ArmKinematics
from quadtrack.robot.description import RobotDescription
from quadtrack.servo.behaviours import Supervisor
from quadtrack.servo.ibvs_controller import IbvsController
from quadtrack.servo.virtual_camera import VirtualCamera, VirtualPointsConfig
from quadtrack.sim.target_scene import servo_feature_offsets
from quadtrack.vision.camera import PinholeCamera


def build_controller(robot: RobotDescription, config: RunConfig) -> IbvsController:
    """The servo from the robot description; the observer choice of the run wins over ``ibvs``.

    The virtual points take the layout the target's board is drawn from (``config.sim``'s
    ``feature_side`` / ``feature_drop``; the board's corners for the bounding-box detector), so
    ``e = 0`` at the grasp pose whatever the board (``sim.target_scene.servo_feature_offsets``)."""
    ibvs = dataclasses.replace(config.ibvs, observer=config.observer)
    layout = servo_feature_offsets(config.sim, config.detector)
    points = VirtualPointsConfig(offsets=tuple(tuple(map(float, p)) for p in layout))
    virtual = VirtualCamera(ArmKinematics(robot.arm), robot.camera, points)
    return IbvsController(PinholeCamera(robot.camera), virtual, np.asarray(robot.arm.ready_pose), ibvs)


def build_supervisor(config: RunConfig, robot: RobotDescription, servo: IbvsController) -> Supervisor | None:
    """The behaviours around the servo, or None for the paper's law alone (``behaviours: paper``)."""
    if config.behaviours != "full":
        return None
    return Supervisor(servo, config.behaviour, robot.nominal_height)
