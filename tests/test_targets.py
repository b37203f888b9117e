import math

import numpy as np

from hretr_bench import Robot
from hretr_bench.targets import (
    circle_path,
    nearby_starts,
    random_configurations_by_module,
    random_targets,
)


def test_random_targets_are_reachable_and_seeded(robot):
    q1, p1, n1 = random_targets(robot, 20, seed=1)
    q2, p2, _ = random_targets(robot, 20, seed=1)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(q1, random_targets(robot, 20, seed=2)[0])
    for q, p, n in zip(q1, p1, n1, strict=True):
        assert robot.check(q).ok
        points, normal = robot.forward(q)
        np.testing.assert_allclose(points[-1], p, atol=1e-15)
        np.testing.assert_allclose(normal, n, atol=1e-15)
        assert np.linalg.norm(p - robot.p1_m) <= robot.reach_m


def test_nearby_starts_stay_near(robot):
    q, _, _ = random_targets(robot, 5, seed=3)
    starts = nearby_starts(robot, q, seed=4, spread_rad=0.05)
    assert np.max(np.abs(starts - q)) <= 0.05 and not np.array_equal(starts, q)


def test_circle_path():
    p, n = circle_path(60, 0.5, 0.9, math.radians(30))
    assert p.shape == n.shape == (60, 3)
    np.testing.assert_allclose(np.linalg.norm(p[:, :2], axis=1), 0.5)
    np.testing.assert_allclose(p[:, 2], 0.9)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # tilted radially outward by 30 deg
    radial = p[:, :2] / 0.5
    np.testing.assert_allclose(np.sum(n[:, :2] * radial, axis=1), 0.5)
    np.testing.assert_allclose(n[:, 2], math.cos(math.radians(30)))
    _, n1 = circle_path()
    np.testing.assert_allclose(n1, [[0, 0, 1]] * 60, atol=1e-16)


def test_module_by_module_draws_are_admissible_for_long_trunks():
    r = Robot.uniform(48)
    Q = random_configurations_by_module(r, 10, seed=1)
    assert Q.shape == (10, 96)
    assert all(r.check(q).ok for q in Q)
    np.testing.assert_array_equal(Q, random_configurations_by_module(r, 10, seed=1))
    assert np.max(np.abs(Q)) <= 0.8 * r.theta_max_rad[0]
