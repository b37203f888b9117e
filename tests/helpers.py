"""Helpers shared by the tests (fixtures live in conftest.py)."""

import math

import numpy as np

from hretr_bench import Robot
from hretr_bench.geometry import LEG_ANGLES_RAD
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


def world_frame_legs(robot: Robot, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The legs of q from their endpoints and frames in the world, as Section 3.2.2 writes
    them, an oracle written apart from the library's own (which works in each module's base
    leg frame): lengths (Eq. 5), the U joints' (phi_x, phi_y) of each leg's direction in its
    joint frame B Rz(beta + pi) (Eq. 20-22), and the angle between the leg and its socket
    axis, the moving platform's normal tilted by gamma_0 to its centre (Eq. 24-25)."""
    b, a = robot.leg_endpoints(q)
    B, F = robot.leg_frames_of(q)
    n = robot.n_modules
    lengths, leg_u, spherical = np.empty((n, 3)), np.empty((n, 3, 2)), np.empty((n, 3))
    for k, m in enumerate(robot.modules):
        for i, beta in enumerate(LEG_ANGLES_RAD):
            w = a[k, i] - b[k, i]
            lengths[k, i] = np.linalg.norm(w)
            w = w / lengths[k, i]
            c, s = math.cos(beta + math.pi), math.sin(beta + math.pi)
            joint = B[k] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            x, y, z = joint.T @ w
            leg_u[k, i] = -math.asin(y), math.atan2(x, z)
            g = m.gamma0_rad
            socket = F[k] @ [
                -math.sin(g) * math.cos(beta),
                -math.sin(g) * math.sin(beta),
                math.cos(g),
            ]
            spherical[k, i] = math.acos(min(1.0, float(socket @ w)))
    return lengths, leg_u, spherical
