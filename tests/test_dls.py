import math

import numpy as np
import pytest

from hretr_bench import Robot, Status, Target, paper, solve
from tests.helpers import random_feasible_q

TABLE3 = Target(paper.TABLE3_TARGET_M, paper.TABLE3_NORMAL)


@pytest.mark.parametrize("cap", [3, 7, 15])
def test_every_iterate_keeps_the_limits(any_robot, cap):
    # the projection keeps each module admissible: a capped run ends admissible too
    res = solve(any_robot, TABLE3, solver="dls", tol=1e-12, max_iter=cap)
    assert res.iterations == cap and res.status is Status.MAX_ITERATIONS
    assert any_robot.check(res.q).ok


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


def test_longer_trunk():
    r = Robot.uniform(12)
    q = random_feasible_q(r, np.random.default_rng(12), 1)[0]
    points, normal = r.forward(q)
    res = solve(r, Target(points[-1], normal), solver="dls", tol=1e-6, max_iter=1000)
    assert res.converged and r.check(res.q).ok


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"damping": 0.0}, "damping"),
        ({"max_step_rad": math.nan}, "max_step"),
    ],
)
def test_bad_settings_raise(robot, kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve(robot, TABLE3, solver="dls", **kwargs)
