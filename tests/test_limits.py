"""The compiled limit tests agree with the shared evaluator."""

import numpy as np
import pytest

from hretr_bench import Robot
from hretr_bench.constraints import worst_margins_local
from hretr_bench.solvers.limits import module_admissible, project_modules
from hretr_bench.targets import random_configurations


@pytest.mark.parametrize("robot_name", ["paper", "uniform"])
def test_admissible_is_worst_margin_nonnegative(robot_name, rng):
    robot = Robot.paper() if robot_name == "paper" else Robot.uniform(2)
    params = robot.params
    for k, module in enumerate(robot.modules):
        phi = rng.uniform(-0.8, 0.8, size=(4000, 2))
        margins = worst_margins_local(module, phi[:, 0], phi[:, 1])
        compiled = np.array([module_admissible(k, a, b, params) for a, b in phi])
        clear = np.abs(margins) > 1e-9  # round-off may decide the boundary either way
        np.testing.assert_array_equal(compiled[clear], margins[clear] >= 0.0)
        assert 0.05 < compiled.mean() < 0.95  # both answers are exercised


def test_projection_lands_on_the_boundary_along_the_step(robot):
    params = robot.params
    q_old = random_configurations(robot, 40, seed=5)
    steps = np.random.default_rng(6).normal(scale=0.4, size=q_old.shape)
    rounds = 4
    moved = 0
    for old, step in zip(q_old, steps, strict=True):
        new = old + step
        out = np.empty_like(new)
        project_modules(new, old, params, rounds, out)
        assert robot.check(out).ok
        for k, module in enumerate(robot.modules):
            s = slice(2 * k, 2 * k + 2)
            if worst_margins_local(module, new[s][:1], new[s][1:])[0] >= 0.0:
                np.testing.assert_array_equal(out[s], new[s])  # admissible: untouched
                continue
            moved += 1
            # on the segment from the old angles, and just short of an inadmissible point
            t = (out[s] - old[s]) / (new[s] - old[s])
            assert t[0] == pytest.approx(t[1], abs=1e-12) and 0.0 <= t[0] < 1.0
            beyond = old[s] + (t[0] + 32.0**-rounds) * (new[s] - old[s])
            assert worst_margins_local(module, beyond[:1], beyond[1:])[0] < 0.0
    assert moved > 20
