import numpy as np
import pytest

from quadtrack.robot.description import RobotDescription


@pytest.fixture
def robot() -> RobotDescription:
    return RobotDescription()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
