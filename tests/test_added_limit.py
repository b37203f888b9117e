"""A limit added from user code, as docs/usage.md writes it: a half-space every platform
centre must stay in (a floor, z >= h). Only the package's public names are used.

Once added, Robot.check and the judges report it, dls-qp, sqp and IPOPT keep it, and an
answer of a solver that does not know it (FABRIK, DLS) and breaks it is judged infeasible.
"""

import math

import numpy as np
import pytest

from hretr_bench import Limit, Row, Status, solutions, solve, solve_batch
from hretr_bench.limits import State


class HalfSpace(Limit):
    """Every platform centre P1..Pn on the side of a plane its unit normal points to:
    n . P_k >= offset (a floor z >= h: normal e_z, offset h)."""

    kind, unit = "floor", "m"

    def __init__(self, normal, offset_m, kind="floor"):
        self.normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        self.offset_m, self.kind = float(offset_m), kind

    def shape(self, robot):
        return (robot.n_modules,)  # one margin a moving platform: module k's, P_k

    def values(self, state):
        return state.centres[:, 1:] @ self.normal  # (N, n)

    def bounds(self, state):
        return np.full((len(state), state.robot.n_modules), self.offset_m)

    def margins(self, state):
        return self.values(state) - self.offset_m

    def scales(self, robot):
        return np.full(robot.n_modules, 0.1)  # 10 cm of clearance is a normalised 1

    def rows(self, chain, slack=None):
        t = 0.0 if slack is None else slack  # the margin objective: t scales kept
        n = self.normal
        return [
            Row(n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - 0.1 * t, self.offset_m, math.inf, k)
            for k, p in enumerate(chain.centres[1:])
        ]


TARGET = ([0.4, 0.4, 0.9], [0.0, 0.0, 1.0])  # the paper's Table III target


def curled(robot) -> np.ndarray:
    """Every module bent 40 deg in the x-z plane: the trunk curls below its base."""
    angles = np.radians(40.0) * np.arange(robot.n_modules)  # link k+1 from the vertical
    links = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], axis=1)
    points = np.vstack([np.zeros(3), np.cumsum(0.2 * links, axis=0)])
    return robot.q_from_points(points)


def test_check_and_the_judge_report_the_floor(robot):
    floored = robot.with_limits(HalfSpace([0, 0, 1], 0.1))
    assert [limit.kind for limit in floored.limits][-1] == "floor"
    assert robot.limits == floored.limits[:-1]  # the mechanism's four come first
    q = curled(robot)
    z = robot.points(q)[1:, 2]
    below = {k + 1 for k in range(robot.n_modules) if z[k] < 0.1}
    assert below  # the curl dips under the floor
    report = floored.check(q)
    floor = [v for v in report.violations if v.kind == "floor"]
    assert {v.module for v in floor} == below and all(v.leg is None for v in floor)
    worst = min(floor, key=lambda v: v.margin)
    assert worst.margin == pytest.approx(z.min() - 0.1) and worst.limit == 0.1
    assert "floor" in report.summary() and "m breaks limit 0.1 m" in report.summary()
    np.testing.assert_allclose(report.values["floor"], z)
    assert report.worst_margin == pytest.approx(min(robot.check(q).worst_margin, z.min() - 0.1))
    # the vectorised margins, and a straight trunk far above it
    np.testing.assert_allclose(floored.worst_margins(q[None]), [report.worst_margin])
    assert floored.check(robot.q_home()).ok


def test_an_answer_that_breaks_it_is_infeasible_and_the_optimisers_keep_it(robot):
    """A plane through P1 tilted over the chord to the target, 0.15 m below it: the paper's
    iteration bows the trunk past it (it does not know it), the optimisers do not."""
    p1, tip = robot.p1_m, np.asarray(TARGET[0])
    side = np.cross(tip - p1, [0.0, 0.0, 1.0])
    normal = np.cross(tip - p1, side)
    normal /= np.linalg.norm(normal)
    plane = HalfSpace(normal, float(normal @ p1) - 0.15, kind="slope")
    tilted = robot.with_limits(plane)
    for name in ("fabrik", "dls", "fabrik-plus"):
        alone = solve(robot, TARGET, solver=name, tol=1e-4)
        judged = solve(tilted, TARGET, solver=name, tol=1e-4)
        assert alone.converged and judged.reached
        np.testing.assert_array_equal(judged.q, alone.q)  # the solver does not see it
        assert judged.status is Status.INFEASIBLE
        assert {v.kind for v in judged.constraints.violations} == {"slope"}
    for name in ("dls-qp", "sqp", "ipopt"):
        res = solve(tilted, TARGET, solver=name, tol=1e-4)
        assert res.converged, (name, res.status)
        assert tilted.check(res.q).ok and res.worst_margin >= 0.0
        assert plane.margins(State(tilted, res.q)).min() >= 0.0
    batch = solve_batch(tilted, np.array([TARGET[0]]), np.array([TARGET[1]]), tol=1e-4)
    assert batch.status.tolist() == ["infeasible"]  # FABRIK's batch, judged by the list


def test_the_margin_objective_and_the_ranks_count_it(robot):
    floored = robot.with_limits(HalfSpace([0, 0, 1], 0.1))
    res = solve(floored, TARGET, solver="ipopt", tol=1e-6, objective="margin")
    assert res.converged and floored.check(res.q).ok
    found = solutions(floored, TARGET, k=2, solver="fabrik", starts=4, tol=1e-4)
    assert len(found) > 0 and all(floored.check(r.q).ok for r in found)


def test_a_bad_limit_is_refused_by_name(robot):
    with pytest.raises(ValueError, match="not a hretr_bench.Limit"):
        robot.with_limits("floor")
    with pytest.raises(ValueError, match="already held"):
        robot.with_limits(HalfSpace([0, 0, 1], 0.1), HalfSpace([0, 0, 1], 0.2))
    with pytest.raises(ValueError, match="already held"):
        robot.with_limits(HalfSpace([0, 0, 1], 0.1, kind="leg_length"))

    class Wrong(HalfSpace):
        def margins(self, state):
            return np.zeros(3)

    with pytest.raises(ValueError, match="limit 'floor': margins have shape"):
        robot.with_limits(Wrong([0, 0, 1], 0.1)).check(robot.q_home())
