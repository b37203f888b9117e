import numpy as np
import pytest

from hretr_bench import Robot
from hretr_bench.targets import random_configurations


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221)


def random_feasible_q(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """Seeded random joint angles that pass ``check``, (count, 2n)."""
    return random_configurations(robot, count, seed=int(rng.integers(2**31)))
