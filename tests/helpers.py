"""Helpers shared by the tests (fixtures live in conftest.py)."""

import numpy as np

from hretr_bench import Robot
from hretr_bench.targets import random_configurations


def random_feasible_q(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """Seeded random joint angles that pass ``check``, (count, 2n)."""
    return random_configurations(robot, count, seed=int(rng.integers(2**31)))


# A provenance record for reports made in tests (experiments.reporting.provenance's keys).
INFO = {
    "date": "d",
    "commit": "c",
    "cpu": "cpu",
    "cores": 2,
    "platform": "p",
    "python": "3",
    "packages": {"numpy": "x"},
}
