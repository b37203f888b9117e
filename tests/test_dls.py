import math

import numpy as np
import pinocchio as pin
import pytest

from hretr_bench import Robot, Status, Target, paper, solve
from hretr_bench.core import Aim, task, task_work
from hretr_bench.problem import Problem
from hretr_bench.solvers.dls import dls_reference, dls_solve_problem
from hretr_bench.targets import nearby_starts, random_targets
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


# ---------------------------------------------------------------------- the compiled loop
def test_the_kernels_fk_and_jacobian_are_pinocchios(any_robot):
    r = any_robot
    rng = np.random.default_rng(3)
    for q in rng.uniform(-0.6, 0.6, (5, r.nq)):
        n_t = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
        p_t = np.array([0.2, 0.1, 0.9])
        work = task_work(True, r.nq)
        pos, ang = task(q, Aim(p_t, n_t, True, 0.2), r.arrays, work)
        e, J, T = work
        pin.computeJointJacobians(r.model, r.data, q)
        M = pin.updateFramePlacement(r.model, r.data, r.end_frame_id)
        Jp = pin.getFrameJacobian(r.model, r.data, r.end_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(e[:3], p_t - M.translation, atol=1e-14)
        np.testing.assert_allclose(J[:3], Jp[:3], atol=1e-14)
        np.testing.assert_allclose(J[3:], 0.2 * T @ Jp[3:], atol=1e-14)
        np.testing.assert_allclose(T @ M.rotation[:, 2], 0.0, atol=1e-15)
        assert pos == pytest.approx(np.linalg.norm(p_t - M.translation), abs=1e-14)
        assert ang == pytest.approx(math.acos(M.rotation[:, 2] @ n_t), abs=1e-7)


@pytest.mark.parametrize("constraints", [True, False])
def test_the_compiled_loop_equals_the_reference(any_robot, constraints):
    q_true, P, N = random_targets(any_robot, 40, 9)
    starts = nearby_starts(any_robot, q_true, 10)
    cases = [(P[i], N[i], None) for i in range(20)]
    cases += [(P[i], N[i], starts[i]) for i in range(20, 30)]
    cases += [(P[i], None, None) for i in range(30, 36)]  # position only
    cases += [([3.0, 0.0, 0.5], [1.0, 0.0, 0.0], None), ([1e6, 0, 0], None, None)]  # missed
    statuses = set()
    for p, n, q0 in cases:
        problem = Problem.make(any_robot, (p, n), 1e-7, 300, q0, constraints, None)
        a, b = dls_solve_problem(problem), dls_reference(problem)
        assert a.status == b.status and a.iterations == b.iterations
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
        np.testing.assert_allclose(a.history, b.history, atol=1e-10)  # round-off, amplified
        statuses.add(a.status)
    assert Status.CONVERGED in statuses and len(statuses) >= 2
