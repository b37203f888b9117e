"""The entry points every solver is reached through: one target, or many.

Both follow one pipeline: validate into a problem (:mod:`hretr_bench.problem`), call the
registered solver through its interface (:mod:`hretr_bench.solvers`), and judge the answer
with the shared model (:mod:`hretr_bench.result`).
"""

from __future__ import annotations

import time

from hretr_bench import solvers
from hretr_bench.problem import (
    DEFAULT_MAX_ITER,
    DEFAULT_TOL_M,
    BatchProblem,
    Problem,
    available_cores,
)
from hretr_bench.result import BatchResult, Result, judge, judge_batch
from hretr_bench.validation import as_count


def solve(
    robot,
    target,
    solver: str = "fabrik",
    tol: float = DEFAULT_TOL_M,
    max_iter: int = DEFAULT_MAX_ITER,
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
        solver: Registry name (``hretr_bench.solvers.available()``).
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
    out = function.solve(problem, **options)
    elapsed = time.perf_counter() - start
    return judge(problem, out, solver=solver, time_s=elapsed)


def solve_batch(
    robot,
    positions,
    normals=None,
    tol: float = DEFAULT_TOL_M,
    max_iter: int = DEFAULT_MAX_ITER,
    q0=None,
    constraints: bool = True,
    normal_tol: float | None = None,
    chain: bool = False,
    solver: str = "fabrik",
    workers: int | None = None,
    **options,
) -> BatchResult:
    """Solve N targets; judged like :func:`solve`, target by target, vectorised.

    FABRIK runs them all in one call of its compiled kernel; a solver without a batch
    function solves them one by one through the same interface.

    Args:
        robot: The robot.
        positions: Target positions [m], (N, 3).
        normals: Target normals, (N, 3) (normalised here), or None for position only.
        tol: Position tolerance [m]. max_iter: Iteration cap per target.
        q0: Start configuration(s): (2n,) for all, or (N, 2n); straight if None.
        constraints: Enforce the mechanical limits.
        normal_tol: Normal tolerance [rad]; ``tol / d_n`` if None.
        chain: Solve the targets as a path: each after the first starts from the previous
            answer (the first from ``q0``), as the paper's trajectories do.
        solver: Registry name.
        workers: Threads for FABRIK's compiled kernel (default: every core this process
            may use); the answers do not depend on it. A path (``chain``) runs on one, and
            solvers without a batch kernel solve one target at a time.
        **options: The solver's settings (for FABRIK, :class:`~hretr_bench.solvers.fabrik.
            FabrikSettings` fields; ``refine`` is not compiled and is refused here).
    """
    function = solvers.get(solver)
    batch = BatchProblem.make(
        robot, positions, normals, tol, max_iter, q0, constraints, normal_tol, chain
    )
    start = time.perf_counter()
    out = function.solve_batch(batch, workers=workers, **options)
    elapsed = time.perf_counter() - start
    threads = available_cores() if workers is None else as_count("workers", workers)
    return judge_batch(batch, out, solver=solver, time_s=elapsed, workers=threads)
