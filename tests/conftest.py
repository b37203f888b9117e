import numpy as np
import pytest

from hretr_bench import Robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot.paper()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221)


def random_feasible_q(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """Seeded random joint angles that pass ``check``, (count, 2n)."""
    out = []
    while len(out) < count:
        q = rng.uniform(-0.8, 0.8, robot.nq) * robot.theta_max_rad.repeat(2)
        if robot.check(q).ok:
            out.append(q)
    return np.array(out)
