import numpy as np
import pytest

from hretr_bench import Robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221)
