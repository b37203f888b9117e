"""The compiled solvers' limit tests (solvers/admissible.py) agree with the shared evaluator,
under both leg-frame models."""

import numpy as np
import pytest

from hretr_bench import Robot
from hretr_bench.constraints import worst_margins_local
from hretr_bench.solvers.admissible import module_admissible, project_modules
from hretr_bench.targets import random_configurations

EYE = np.eye(3)


def _module_worst(report, k: int) -> float:
    return min(float(np.min(m[k])) for m in report.margins.values())


@pytest.mark.parametrize("robot_name", ["paper", "uniform"])
def test_admissible_is_worst_margin_nonnegative(robot_name, rng):
    robot = Robot.paper() if robot_name == "paper" else Robot.uniform(2)
    params = robot.params
    for k, module in enumerate(robot.modules):
        phi = rng.uniform(-0.8, 0.8, size=(4000, 2))
        margins = worst_margins_local(module, phi[:, 0], phi[:, 1])
        compiled = np.array([module_admissible(k, a, b, params, EYE) for a, b in phi])
        clear = np.abs(margins) > 1e-9  # round-off may decide the boundary either way
        np.testing.assert_array_equal(compiled[clear], margins[clear] >= 0.0)
        assert 0.05 < compiled.mean() < 0.95  # both answers are exercised


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
def test_admissible_agrees_with_check_on_whole_configurations(leg_frames, rng):
    """Module by module, on the base frame the chain below it gives (the paper's leg
    frames read its normal)."""
    robot = Robot.paper(leg_frames=leg_frames)
    params = robot.params
    both = np.zeros((robot.n_modules, 2), dtype=int)
    for _ in range(400):
        q = rng.uniform(-0.6, 0.6, robot.nq)
        report = robot.check(q)
        B, _ = robot.frames(q)
        for k in range(robot.n_modules):
            worst = _module_worst(report, k)
            if abs(worst) < 1e-9:
                continue
            compiled = module_admissible(k, q[2 * k], q[2 * k + 1], params, B[k])
            assert compiled == (worst >= 0.0), (k, q)
            both[k, int(compiled)] += 1
    assert np.all(both > 0)


@pytest.mark.parametrize("leg_frames", ["chain", "paper"])
def test_projection_lands_on_the_boundary_along_the_step(leg_frames):
    robot = Robot.paper(leg_frames=leg_frames)
    params = robot.params
    q_old = random_configurations(robot, 40, seed=5)
    steps = np.random.default_rng(6).normal(scale=0.4, size=q_old.shape)
    rounds = 4
    moved = 0
    for old, step in zip(q_old, steps, strict=True):
        new = old + step
        out = np.empty_like(new)
        project_modules(new, old, robot.arrays, rounds, out)
        assert robot.check(out).ok
        B, _ = robot.frames(out)  # each module judged on the base the projection settled
        for k in range(robot.n_modules):
            s = slice(2 * k, 2 * k + 2)
            if module_admissible(k, new[2 * k], new[2 * k + 1], params, B[k]):
                np.testing.assert_array_equal(out[s], new[s])  # admissible: untouched
                continue
            moved += 1
            # on the segment from its anchor, and just short of an inadmissible point
            anchor = old[s] if module_admissible(k, *old[s], params, B[k]) else np.zeros(2)
            t = (out[s] - anchor) / (new[s] - anchor)
            assert t[0] == pytest.approx(t[1], abs=1e-12) and 0.0 <= t[0] < 1.0
            beyond = anchor + (t[0] + 32.0**-rounds) * (new[s] - anchor)
            assert not module_admissible(k, *beyond, params, B[k])
    assert moved > 20
