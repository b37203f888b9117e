import numpy as np
import pytest

from hretr_bench import Robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221)


@pytest.fixture(scope="session")
def paper_frames_robot() -> Robot:
    """The paper's robot with the paper's own leg frames (Table III's)."""
    return Robot.paper(leg_frames="paper")


@pytest.fixture(params=["chain", "paper"], ids=["chain-frames", "paper-frames"])
def any_robot(request, robot, paper_frames_robot) -> Robot:
    """The paper's robot under each leg-frame model, for tests that compare
    implementations: both must hold under both."""
    return robot if request.param == "chain" else paper_frames_robot
