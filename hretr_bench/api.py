"""The entry point every solver is reached through."""

from __future__ import annotations

import time

import solvers
from hretr_bench.problem import Problem
from hretr_bench.result import Result, judge


def solve(
    robot,
    target,
    solver: str = "fabrik",
    tol: float = 1e-6,
    max_iter: int = 500,
    q0=None,
    constraints: bool = True,
    normal_tol: float | None = None,
    **options,
) -> Result:
    """Solve the inverse displacement of ``robot`` for ``target`` with a registered solver.

    Args:
        robot: A :class:`~hretr_bench.robot.Robot`.
        target: A :class:`~hretr_bench.target.Target`, or a position (3,), or a
            ``(position, normal)`` pair.
        solver: Registry name (``solvers.available()``).
        tol: Position tolerance epsilon [m].
        max_iter: Iteration cap.
        q0: Start configuration [rad], (2n,); the straight configuration if None.
        constraints: Enforce the mechanical limits (and judge the result by them).
        normal_tol: Normal tolerance [rad]; ``tol / d_n`` if None.
        **options: Solver-specific settings; unknown ones raise ``ValueError``.

    Returns:
        The :class:`~hretr_bench.result.Result`, judged by the shared FK and ``robot.check``.
    """
    function = solvers.get(solver)
    problem = Problem.make(robot, target, tol, max_iter, q0, constraints, normal_tol)
    start = time.perf_counter()
    out = function(problem, **options)
    elapsed = time.perf_counter() - start
    return judge(
        robot,
        problem.target,
        out,
        solver=solver,
        tol_m=problem.tol_m,
        normal_tol_rad=problem.normal_tol_rad,
        constraints=problem.constraints,
        time_s=elapsed,
    )
