import math

import numpy as np
import pytest

from hretr_bench import Robot, Status, Target, paper, solve
from tests.helpers import random_feasible_q

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


@pytest.mark.parametrize("eps", [1e-4, 1e-6])
def test_table3_target(robot, eps):
    res = solve(robot, TABLE3, solver="dls", tol=eps, max_iter=1000)
    assert res.status is Status.CONVERGED
    assert res.position_error_m <= eps and robot.check(res.q).ok
    assert res.normal_error_rad <= eps / 0.2
    assert len(res.history) == res.iterations and res.history[-1] <= eps


def test_random_targets_success_rate(robot):
    rng = np.random.default_rng(5)
    qs = random_feasible_q(robot, rng, 100)
    ok = 0
    for q in qs:
        points, normal = robot.forward(q)
        res = solve(robot, Target(points[-1], normal), solver="dls", tol=1e-6, max_iter=500)
        ok += res.converged
        if res.converged:
            assert robot.check(res.q).ok
    assert ok >= 90, f"{ok}/100"


def test_every_iterate_keeps_the_limits(robot):
    # the projection keeps each module admissible: a capped run ends admissible too
    res = solve(robot, TABLE3, solver="dls", tol=1e-12, max_iter=7)
    assert res.iterations == 7 and res.status is Status.MAX_ITERATIONS
    assert robot.check(res.q).ok


def test_unconstrained_reaches_the_target_past_the_limits(robot):
    # turning the normal upside down needs more bend than the legs allow
    res = solve(
        robot,
        Target([0.5, 0.0, 0.6], [0, 0, -1]),
        solver="dls",
        tol=1e-8,
        constraints=False,
        max_iter=500,
    )
    assert res.converged and not res.constraints_ok  # flagged, not hidden
    kept = solve(robot, Target([0.5, 0.0, 0.6], [0, 0, -1]), solver="dls", tol=1e-8, max_iter=500)
    assert kept.constraints_ok and not kept.converged


@pytest.mark.parametrize("position", [[0.0, 0.0, 1.3], [1.5, 0.0, 0.2]])
def test_unreachable_is_not_success(robot, position):
    res = solve(robot, Target(position), solver="dls", tol=1e-6)
    assert res.status is Status.UNREACHABLE and np.all(np.isfinite(res.q))


def test_longer_trunk():
    r = Robot.uniform(12)
    q = random_feasible_q(r, np.random.default_rng(12), 1)[0]
    points, normal = r.forward(q)
    res = solve(r, Target(points[-1], normal), solver="dls", tol=1e-6, max_iter=1000)
    assert res.converged and r.check(res.q).ok


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tol": -1.0}, "tol"),
        ({"max_iter": 0}, "max_iter"),
        ({"lambda_": 1.0}, "unknown option"),
        ({"damping": 0.0}, "damping"),
        ({"max_step_rad": math.nan}, "max_step"),
    ],
)
def test_bad_settings_raise(robot, kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve(robot, TABLE3, solver="dls", **kwargs)
